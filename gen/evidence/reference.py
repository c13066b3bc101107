"""Independent numpy reference of every generated function, written from the formulas.

It shares nothing with the CasADi path but the formulations' numbers (the C API's, from
:mod:`hybridgen.kit.contract`) and the arm-file loader (which gives every
joint, DH or URDF, as a fixed origin, a unit axis and a fixed link transform): its own
joint motions (Rodrigues' formula for every axis), the geometric Jacobian from joint axes, the dynamics by the
recursive Newton-Euler algorithm (world frame), the rotation error through a
unit quaternion, and pseudoinverses from LAPACK's SVD (numpy.linalg.pinv).
"""

from __future__ import annotations

import functools

import numpy as np

from ..arm.armfile import Arm, Frame
from ..kit import contract

ORIGINAL, MIN_NORM, DAMPED = contract.ORIGINAL.value, contract.MIN_NORM.value, contract.DAMPED.value


def _cross(a, b) -> np.ndarray:
    """a x b for 3-vectors (numpy.cross has a large overhead per call on single small vectors)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _homogeneous(rotation: np.ndarray, translation) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = rotation, translation
    return out


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def fixed_transform(frame: Frame) -> np.ndarray:
    roll, pitch, yaw = frame.rpy
    return _homogeneous(_rz(yaw) @ _ry(pitch) @ _rx(roll), frame.xyz)


def dh_transform(convention: str, a, alpha, d, theta) -> np.ndarray:
    """Standard: Rz(theta) Tz(d) Tx(a) Rx(alpha). Modified (Craig): Rx(alpha) Tx(a) Rz(theta) Tz(d)."""
    ca_, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    if convention == "standard":
        return np.array(
            [
                [ct, -st * ca_, st * sa, a * ct],
                [st, ct * ca_, -ct * sa, a * st],
                [0, sa, ca_, d],
                [0, 0, 0, 1],
            ]
        )
    return np.array(
        [[ct, -st, 0, a], [st * ca_, ct * ca_, -sa, -d * sa], [st * sa, ct * sa, ca_, d * ca_], [0, 0, 0, 1]]
    )


def motion(axis, revolute: bool, qi) -> np.ndarray:
    """Rotation by qi about the unit ``axis`` (Rodrigues), or translation by qi along it."""
    if not revolute:
        return _homogeneous(np.eye(3), qi * np.asarray(axis))
    kx, ky, kz = axis
    skew = np.array([[0, -kz, ky], [kz, 0, -kx], [-ky, kx, 0]])
    return _homogeneous(np.eye(3) + np.sin(qi) * skew + (1 - np.cos(qi)) * (skew @ skew), np.zeros(3))


def _chain(arm: Arm, q):
    """World transforms of frame 0 (the base) and of link frames 1..n, and of the joint frames
    (read-only: shared by the calls at the same arm and q, see _chain_at)."""
    q = np.asarray(q, dtype=float)
    return _chain_at(arm, q.tobytes(), q.shape)


@functools.lru_cache(maxsize=64)
def _chain_at(arm: Arm, q_bytes: bytes, shape) -> tuple[tuple, tuple]:
    """_chain's work, remembered: a check of one case calls the reference at the same q dozens of
    times. An Arm is frozen and hashed by identity, and the cache holds it, so a key never
    stands for another arm; the arrays are read-only, so no caller can change a shared one."""
    q = np.frombuffer(q_bytes).reshape(shape)
    frames, joint_frames = [fixed_transform(arm.base)], []
    for joint, qi in zip(arm.joints, q):
        joint_frames.append(frames[-1] @ joint.origin)
        frames.append(joint_frames[-1] @ motion(joint.axis, joint.revolute, qi) @ joint.link)
    for frame in frames + joint_frames:
        frame.flags.writeable = False
    return tuple(frames), tuple(joint_frames)


def link_frames(arm: Arm, q) -> tuple[np.ndarray, ...]:
    """World transforms of frame 0 (the base) and of link frames 1..n (read-only, see _chain_at)."""
    return _chain(arm, q)[0]


def _axes(arm: Arm, joint_frames):
    """(unit axis, point on the axis) of every joint, world frame."""
    return [(f[:3, :3] @ joint.axis, f[:3, 3]) for f, joint in zip(joint_frames, arm.joints)]


def fk(arm: Arm, q) -> np.ndarray:
    return link_frames(arm, q)[-1] @ fixed_transform(arm.tool)


def _point_jacobian(arm: Arm, axes, point, upto: int) -> np.ndarray:
    """6 x n geometric Jacobian [v; w] of a point moving with link ``upto`` (0-based)."""
    jac = np.zeros((6, arm.nq))
    for j in range(upto + 1):
        z, origin = axes[j]
        if arm.joints[j].revolute:
            jac[:3, j], jac[3:, j] = _cross(z, point - origin), z
        else:
            jac[:3, j] = z
    return jac


def jacobian(arm: Arm, q) -> np.ndarray:
    frames, joint_frames = _chain(arm, q)
    tool = frames[-1] @ fixed_transform(arm.tool)
    full = _point_jacobian(arm, _axes(arm, joint_frames), tool[:3, 3], arm.nq - 1)
    return full[list(arm.task_indices)]


def rnea(arm: Arm, q, qd, qdd, gravity=True, chain=None) -> np.ndarray:
    """Recursive Newton-Euler in the world frame: tau = M qdd + c + g (g only if ``gravity``).
    ``chain``: ``_chain(arm, q)`` if the caller has it (inertia's columns share one)."""
    frames, joint_frames = chain or _chain(arm, q)
    axes = _axes(arm, joint_frames)
    omega, alpha = np.zeros(3), np.zeros(3)
    accel = -np.asarray(arm.gravity, dtype=float) if gravity else np.zeros(3)  # at ``point``
    point = frames[0][:3, 3]
    wrenches, coms = [], []
    for i, joint in enumerate(arm.joints):
        z, origin = axes[i]
        rotation = frames[i + 1][:3, :3]
        com = frames[i + 1][:3, 3] + rotation @ np.asarray(joint.com)
        if joint.revolute:
            # The axis point moves with link i-1; link i turns about it.
            accel = accel + _cross(alpha, origin - point) + _cross(omega, _cross(omega, origin - point))
            new_omega = omega + z * qd[i]
            alpha = alpha + z * qdd[i] + _cross(omega, z * qd[i])
            omega = new_omega
            r = com - origin
            accel = accel + _cross(alpha, r) + _cross(omega, _cross(omega, r))
        else:
            r = com - point
            accel = (
                accel
                + _cross(alpha, r)
                + _cross(omega, _cross(omega, r))
                + 2 * _cross(omega, z * qd[i])
                + z * qdd[i]
            )
        point = com
        inertia = rotation @ joint.inertia_matrix() @ rotation.T
        force = joint.mass * accel
        moment = inertia @ alpha + _cross(omega, inertia @ omega)
        wrenches.append((force, moment))
        coms.append(com)
    # Backward pass: the wrench transmitted by joint i carries every link beyond it.
    tau = np.zeros(arm.nq)
    f_out, n_out = np.zeros(3), np.zeros(3)
    for i in reversed(range(arm.nq)):
        force, moment = wrenches[i]
        com = coms[i]
        # wrench about com_i of links i..n: own inertial wrench plus the outer one (about com_{i+1})
        n_out = moment + n_out + (_cross(coms[i + 1] - com, f_out) if i + 1 < arm.nq else 0)
        f_out = force + f_out
        z, origin = axes[i]
        if arm.joints[i].revolute:
            tau[i] = z @ (n_out + _cross(com - origin, f_out))
        else:
            tau[i] = z @ f_out
        tau[i] += arm.joints[i].armature * qdd[i]
    return tau


def inertia(arm: Arm, q) -> np.ndarray:
    zero, chain = np.zeros(arm.nq), _chain(arm, q)
    return np.column_stack([rnea(arm, q, zero, e, gravity=False, chain=chain) for e in np.eye(arm.nq)])


def gravity(arm: Arm, q) -> np.ndarray:
    zero = np.zeros(arm.nq)
    return rnea(arm, q, zero, zero)


def coriolis(arm: Arm, q, qd) -> np.ndarray:
    return rnea(arm, q, qd, np.zeros(arm.nq), gravity=False)


def forward_dynamics(arm: Arm, q, qd, tau) -> np.ndarray:
    return np.linalg.solve(inertia(arm, q), tau - coriolis(arm, q, qd) - gravity(arm, q))


def rotation_vector(rotation: np.ndarray) -> np.ndarray:
    """Axis * angle (angle in [0, pi]) via the unit quaternion (Shepperd's method)."""
    trace = np.trace(rotation)
    cases = [trace, rotation[0, 0], rotation[1, 1], rotation[2, 2]]
    k = int(np.argmax(cases))
    if k == 0:
        w = 0.5 * np.sqrt(1 + trace)
        v = np.array(
            [
                rotation[2, 1] - rotation[1, 2],
                rotation[0, 2] - rotation[2, 0],
                rotation[1, 0] - rotation[0, 1],
            ]
        ) / (4 * w)
    else:
        i = k - 1
        j, m = (i + 1) % 3, (i + 2) % 3
        v = np.zeros(3)
        v[i] = 0.5 * np.sqrt(1 + 2 * rotation[i, i] - trace)
        w = (rotation[m, j] - rotation[j, m]) / (4 * v[i])
        v[j] = (rotation[j, i] + rotation[i, j]) / (4 * v[i])
        v[m] = (rotation[m, i] + rotation[i, m]) / (4 * v[i])
    if w < 0:
        w, v = -w, -v
    norm = np.linalg.norm(v)
    return v * (2 * np.arctan2(norm, w) / norm) if norm > 0 else np.zeros(3)


def pose_error(arm: Arm, q, T_des) -> np.ndarray:
    T = fk(arm, q)
    twist = np.concatenate([T_des[:3, 3] - T[:3, 3], rotation_vector(T_des[:3, :3] @ T[:3, :3].T)])
    return twist[list(arm.task_indices)]


def selection_basis(S) -> np.ndarray:
    """W (NT x k, orthonormal columns) with S = W W^T: the eigenvectors of S for eigenvalue 1."""
    values, vectors = np.linalg.eigh(0.5 * (S + S.T))
    return vectors[:, values > 0.5]


def damping(arm: Arm, q, S) -> tuple[float, float]:
    """(sigma, lambda) of the damped formulation: sigma the smallest of the min(k, NQ) singular
    values of B = W^T J, lambda^2 = lambda_max^2 (1 - (sigma / threshold)^2) below the threshold,
    else 0. (nan, 0) when S = 0."""
    B = selection_basis(S).T @ jacobian(arm, q)
    if B.shape[0] == 0:
        return float("nan"), 0.0
    sigma = float(np.linalg.svd(B, compute_uv=False).min())
    lambda_max, threshold = arm.damping.lambda_max, arm.damping.threshold
    return sigma, (lambda_max * np.sqrt(1 - (sigma / threshold) ** 2) if sigma < threshold else 0.0)


def damped_map(arm: Arm, q, S, rcond) -> np.ndarray:
    """xe -> theta_es of DAMPED: sum_i sigma_i / (sigma_i^2 + lambda^2) v_i u_i^T W^T from LAPACK's
    SVD of B = W^T J; (S J)^+ where lambda = 0."""
    W = selection_basis(S)
    sigma, lam = damping(arm, q, S)
    if lam == 0:
        return np.linalg.pinv(S @ jacobian(arm, q), rcond=rcond)
    U, s, Vt = np.linalg.svd(W.T @ jacobian(arm, q), full_matrices=False)
    return (Vt.T * (s / (s**2 + lam**2))) @ U.T @ W.T


def saturate(arm: Arm, tau) -> tuple[np.ndarray, int]:
    """tau clamped to each joint's effort limit (no limit: unchanged), and how many were clamped."""
    limit = np.array([j.effort if j.effort is not None else np.inf for j in arm.joints])
    return np.clip(tau, -limit, limit), int(np.sum(np.abs(tau) > limit))


def hold(arm: Arm, q, qd, kv) -> np.ndarray:
    """The safe hold: gravity compensation minus joint damping."""
    return gravity(arm, q) - kv * qd


def null_space(arm: Arm, q, qd, q_rest, kr, kn, rcond) -> np.ndarray:
    """N^T (kr (q_rest - q) - kn qd), N = I - J^+ J with LAPACK's pseudoinverse."""
    J = jacobian(arm, q)
    N = np.eye(arm.nq) - np.linalg.pinv(J, rcond=rcond) @ J
    return N.T @ (kr * (q_rest - q) - kn * qd)


def projection_map(arm: Arm, q, S, formulation, rcond) -> np.ndarray:
    """xe -> theta_es: eq. 4 (J^-1 S, or J^+ S if J is not square), eq. 12 ((S J)^+) or DAMPED."""
    J = jacobian(arm, q)
    if formulation == DAMPED:
        return damped_map(arm, q, S, rcond)
    if formulation == MIN_NORM:
        return np.linalg.pinv(S @ J, rcond=rcond)
    if arm.nq == arm.nt:
        return np.linalg.solve(J, S)
    return np.linalg.pinv(J, rcond=rcond) @ S


def joint_error(arm: Arm, q, S, xe, formulation, rcond) -> np.ndarray:
    return projection_map(arm, q, S, formulation, rcond) @ xe


def hybrid_step(arm: Arm, q, qd, T_des, S, f, f_des, kp, kv, kf, formulation, rcond) -> np.ndarray:
    J = jacobian(arm, q)
    P = projection_map(arm, q, S, formulation, rcond)
    theta_es = P @ pose_error(arm, q, T_des)
    thetad_es = P @ (-J @ qd)
    force = J.T @ (np.eye(arm.nt) - S) @ (f_des + kf * (f_des - f))
    return kp * theta_es + kv * thetad_es + force + gravity(arm, q)


def selected_map(arm: Arm, q, S, formulation, rcond) -> np.ndarray:
    """T of eq. 17 (ORIGINAL, J^-1 S J) or eq. 14 (MIN_NORM, (SJ)^+ (SJ))."""
    return projection_map(arm, q, S, formulation, rcond) @ jacobian(arm, q)


def closed_loop(arm: Arm, q, S, kp, kv, formulation, rcond) -> np.ndarray:
    """Eq. 19: [[0, I], [-M^-1 Kp T, -M^-1 Kv T]]."""
    T, M, n = selected_map(arm, q, S, formulation, rcond), inertia(arm, q), arm.nq
    return np.block(
        [
            [np.zeros((n, n)), np.eye(n)],
            [-np.linalg.solve(M, np.diag(kp) @ T), -np.linalg.solve(M, np.diag(kv) @ T)],
        ]
    )


def reduced_system(arm: Arm, q, S, kp, kv, formulation, rcond):
    """(eq. 19 reduced to the range of T, number of structural zero poles). With T = B C
    from T's SVD (rank r), the reduced matrix is [[0, I], [-C M^-1 Kp B, -C M^-1 Kv B]]."""
    T, M = selected_map(arm, q, S, formulation, rcond), inertia(arm, q)
    U, s, Vt = np.linalg.svd(T)
    r = int(np.sum(s > rcond * s[0])) if s[0] > 0 else 0
    B, C = U[:, :r] * s[:r], Vt[:r]
    reduced = np.block(
        [
            [np.zeros((r, r)), np.eye(r)],
            [-C @ np.linalg.solve(M, np.diag(kp) @ B), -C @ np.linalg.solve(M, np.diag(kv) @ B)],
        ]
    )
    return reduced, 2 * (arm.nq - r)


def sufficient_bounds(arm: Arm, q, S, formulation, rcond):
    """Extreme eigenvalues of the symmetric part of T (eq. 13 for every theta_e: lo >= 0, hi <= 1)."""
    T = selected_map(arm, q, S, formulation, rcond)
    w = np.linalg.eigvalsh(0.5 * (T + T.T))
    return w[0], w[-1]


def contact_stiffness(arm: Arm, q, S, kf, Ke) -> np.ndarray:
    """J^T (I + (I - S) diag(kf)) Ke J: the stiffness a spring environment f = f_des + Ke (x - x_eq)
    adds in contact. The arm feels -J^T f and the force part of the law is J^T (I - S)(f_des +
    kf (f_des - f)); with S f_des = 0 (equilibrium) f_des cancels, leaving these two terms."""
    J, identity = jacobian(arm, q), np.eye(arm.nt)
    return J.T @ (identity + (identity - S) @ np.diag(kf)) @ Ke @ J


def closed_loop_contact(arm: Arm, q, S, kp, kv, kf, Ke, formulation, rcond) -> np.ndarray:
    """[[0, I], [-M^-1 (Kp T + J^T (I + (I - S) Kf) Ke J), -M^-1 Kv T]]."""
    T, M, n = selected_map(arm, q, S, formulation, rcond), inertia(arm, q), arm.nq
    stiffness = np.diag(kp) @ T + contact_stiffness(arm, q, S, kf, Ke)
    return np.block(
        [
            [np.zeros((n, n)), np.eye(n)],
            [-np.linalg.solve(M, stiffness), -np.linalg.solve(M, np.diag(kv) @ T)],
        ]
    )


def reduced_contact_system(arm: Arm, q, S, kp, kv, kf, Ke, formulation, rcond):
    """(closed_loop_contact reduced to the row space of [T; Ke J], number of structural zero
    poles): stiffness and damping vanish on the null space of both, so with V an orthonormal
    basis of the row space (rank r), the reduced matrix is [[0, I], [-V^T M^-1 K V, -V^T M^-1 D V]].
    Each block is scaled to max-abs 1 before the rank cutoff (a stiff spring must not hide T)."""
    T, M, J = selected_map(arm, q, S, formulation, rcond), inertia(arm, q), jacobian(arm, q)
    blocks = [B / np.max(np.abs(B)) for B in (T, Ke @ J) if np.max(np.abs(B)) > 0]
    if not blocks:
        return np.zeros((0, 0)), 2 * arm.nq
    _, s, Vt = np.linalg.svd(np.vstack(blocks))
    r = int(np.sum(s > rcond * s[0])) if s[0] > 0 else 0
    V = Vt[:r].T
    stiffness = np.diag(kp) @ T + contact_stiffness(arm, q, S, kf, Ke)
    reduced = np.block(
        [
            [np.zeros((r, r)), np.eye(r)],
            [-V.T @ np.linalg.solve(M, stiffness @ V), -V.T @ np.linalg.solve(M, np.diag(kv) @ T @ V)],
        ]
    )
    return reduced, 2 * (arm.nq - r)
