"""Stage 2: an :class:`~hybridgen.arm.armfile.Arm` -> its symbolic model in CasADi SX.

Conventions (docs/arm-file.md, "Conventions"):
- every joint, whatever the arm file's convention, is ``T_i = origin_i * motion_i(q_i) * link_i``
  (:mod:`hybridgen.arm.armfile` turns DH rows into this form): ``motion`` turns about the unit
  ``axis`` (revolute) or moves along it (prismatic), in the joint frame;
- link frame i is the frame T_i ends in; centres of mass and inertias are given in it.
- world -> tool: ``T = base * T_1 ... T_n * tool``.
- the Jacobian is the geometric one of the tool origin in the world frame, rows ``[v; w]``.
- dynamics ``M(q) qdd + c(q, qd) + g(q) = tau``.

The dynamics, in the world frame: M by the composite-rigid-body algorithm, c (and M v) by
recursive Newton-Euler in spatial vectors at the world origin, g as the gradient of the
potential energy. The first two are O(nq^2) and O(nq) expressions, where the Jacobian forms
(M = sum of J_i^T M_i J_i, c in Kane's form) grow as nq^3: at 12 joints they printed 3.5
times the C and took most of the library's compile time. The numpy reference in
:mod:`hybridgen.evidence.reference` computes M as columns of a point-based Newton-Euler (each
link's centre-of-mass acceleration propagated link by link), and c and g by that recursion too:
for c the two share the Newton-Euler recursion but no formula, and Pinocchio checks both
(tests/test_urdf.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from ..arm.armfile import Arm, Frame, cos_sin


def _cos_sin(angle):
    """cos and sin: exact 0 and +-1 for a constant multiple of pi/2 (armfile.cos_sin)."""
    if isinstance(angle, (int, float)):
        return cos_sin(angle)
    return ca.cos(angle), ca.sin(angle)


def _rot_x(angle):
    c, s = _cos_sin(angle)
    return ca.vertcat(
        ca.horzcat(1, 0, 0, 0), ca.horzcat(0, c, -s, 0), ca.horzcat(0, s, c, 0), ca.horzcat(0, 0, 0, 1)
    )


def _rot_z(angle):
    c, s = _cos_sin(angle)
    return ca.vertcat(
        ca.horzcat(c, -s, 0, 0), ca.horzcat(s, c, 0, 0), ca.horzcat(0, 0, 1, 0), ca.horzcat(0, 0, 0, 1)
    )


def _translate(x, y, z):
    return ca.vertcat(
        ca.horzcat(1, 0, 0, x), ca.horzcat(0, 1, 0, y), ca.horzcat(0, 0, 1, z), ca.horzcat(0, 0, 0, 1)
    )


def _fixed(frame: Frame):
    """URDF origin: translate, then fixed-axis roll-pitch-yaw, R = Rz(yaw) Ry(pitch) Rx(roll)."""
    roll, pitch, yaw = frame.rpy
    cp, sp = _cos_sin(pitch)
    rot_y = ca.vertcat(
        ca.horzcat(cp, 0, sp, 0), ca.horzcat(0, 1, 0, 0), ca.horzcat(-sp, 0, cp, 0), ca.horzcat(0, 0, 0, 1)
    )
    return _translate(*frame.xyz) @ _rot_z(yaw) @ rot_y @ _rot_x(roll)


def _rot_y(angle):
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(
        ca.horzcat(c, 0, s, 0), ca.horzcat(0, 1, 0, 0), ca.horzcat(-s, 0, c, 0), ca.horzcat(0, 0, 0, 1)
    )


_ELEMENTARY = {0: _rot_x, 1: _rot_y, 2: _rot_z}


def _motion(axis, revolute: bool, qi):
    """The joint's motion: rotation by qi about ``axis`` or translation by qi along it. An axis
    along a coordinate axis (every DH joint, most URDF joints) uses the elementary rotation,
    whose expression is the shortest; any other axis uses Rodrigues' formula."""
    if not revolute:
        return _translate(*(float(a) * qi for a in axis))
    nonzero = [k for k in range(3) if axis[k] != 0]
    if len(nonzero) == 1:
        k = nonzero[0]
        return _ELEMENTARY[k](qi if axis[k] > 0 else -qi)
    kx, ky, kz = (float(a) for a in axis)
    skew = ca.DM([[0, -kz, ky], [kz, 0, -kx], [-ky, kx, 0]])
    rotation = ca.DM.eye(3) + ca.sin(qi) * skew + (1 - ca.cos(qi)) * (skew @ skew)
    return ca.vertcat(ca.horzcat(rotation, ca.DM.zeros(3, 1)), ca.DM([[0, 0, 0, 1]]))


def _direction(frame, axis):
    """World direction of ``axis`` (joint-frame coordinates): a column of ``frame`` for a
    coordinate axis, so the expression has no products by 0 or 1."""
    nonzero = [k for k in range(3) if axis[k] != 0]
    if len(nonzero) == 1:
        k = nonzero[0]
        return frame[0:3, k] if axis[k] > 0 else -frame[0:3, k]
    return frame[0:3, 0:3] @ ca.DM(axis)


def _constant(matrix):
    """A fixed 4x4 transform, or None for the identity (so no product is built for it)."""
    return None if (matrix == ca.DM.eye(4).full()).all() else ca.DM(matrix)


def _then(frame, matrix):
    constant = _constant(matrix)
    return frame if constant is None else frame @ constant


@dataclass(frozen=True)
class SymbolicModel:
    """Symbolic inputs and the expressions every generated function is built from."""

    q: ca.SX
    qd: ca.SX
    fk: ca.SX  # 4x4 world -> tool
    jacobian: ca.SX  # nt x nq, task rows of [v; w]
    inertia: ca.SX  # nq x nq
    gravity: ca.SX  # nq
    coriolis: ca.SX  # nq, c = C(q, qd) qd
    inertia_times: ca.SX  # nq, M(q) qd, qd standing for any joint vector (not formed from M)
    f_des: ca.SX  # nt, a desired wrench in the task rows (N, N m)
    held_stiffness: ca.SX  # nq x nq, d(g + J^T f_des)/dq (see _held_stiffness)


@dataclass(frozen=True)
class _Body:
    """A link's mass properties in the world frame at the symbolic q."""

    mass: float
    com: ca.SX  # 3, world position of the centre of mass
    rotation: ca.SX  # 3x3, world <- link frame
    inertia: ca.DM  # 3x3, rotational inertia about the centre of mass, link frame

    def momentum(self, omega, v0):
        """(L, p): the body's momentum under the spatial velocity (omega, v0) (v0: the velocity
        of the body's point at the world origin), L about the world origin. I is applied as
        R (I (R^T omega)), never formed in the world frame."""
        p = self.mass * (v0 + ca.cross(omega, self.com))
        return self.rotation @ (self.inertia @ (self.rotation.T @ omega)) + ca.cross(self.com, p), p


def _bodies(arm: Arm, frames) -> list[_Body]:
    out = []
    for i, joint in enumerate(arm.joints):
        rotation = frames[i + 1][0:3, 0:3]
        com = frames[i + 1][0:3, 3] + rotation @ ca.DM(joint.com)
        out.append(_Body(joint.mass, com, rotation, ca.DM(joint.inertia_matrix())))
    return out


def _motion_subspace(arm: Arm, axes, origins, i):
    """Joint i's spatial axis at the world origin, (angular, linear): (z, o x z) for a revolute
    joint, (None, z) for a prismatic one (None: no angular part, so no product by 0 is built)."""
    z = axes[i]
    return (z, ca.cross(origins[i], z)) if arm.joints[i].revolute else (None, z)


def _newton_euler(arm: Arm, bodies, axes, origins, qd=None, qdd=None) -> ca.SX:
    """tau = M(q) qdd + c(q, qd) without gravity and armature, by recursive Newton-Euler in
    spatial vectors at the world origin: O(nq) where the Jacobian forms are O(nq^3). None for
    qd or qdd leaves its terms out (``inertia_times``: qd = None; ``coriolis``: qdd = None).

    Forward, each link's spatial velocity V = (omega, v0) and acceleration A = (alpha, a0), v0
    and a0 those of the link's point at the world origin: V_i = V_(i-1) + s_i qd_i,
    A_i = A_(i-1) + s_i qdd_i + (V_(i-1) x s_i) qd_i, s_i the joint's spatial axis (fixed in
    link i-1, hence its rate V_(i-1) x s_i). Each body's wrench about the origin,
    (n, f) = I A + V x* (I V). Then from the tip down the sums (N_j, F_j) of the bodies beyond
    joint j, and tau_j = s_j . (N_j, F_j) = z_j . (N_j - o_j x F_j) (revolute) or z_j . F_j."""
    omega, v0 = ca.SX.zeros(3), ca.SX.zeros(3)
    alpha, a0 = ca.SX.zeros(3), ca.SX.zeros(3)
    wrenches = []
    for i, body in enumerate(bodies):
        angular, linear = _motion_subspace(arm, axes, origins, i)
        if qd is not None:  # the axis' rate, with the velocity of link i-1, then link i's velocity
            rate = ca.cross(omega, linear)
            if angular is not None:
                rate = rate + ca.cross(v0, angular)
                alpha = alpha + ca.cross(omega, angular) * qd[i]
                omega = omega + angular * qd[i]
            a0 = a0 + rate * qd[i]
            v0 = v0 + linear * qd[i]
        if qdd is not None:
            if angular is not None:
                alpha = alpha + angular * qdd[i]
            a0 = a0 + linear * qdd[i]
        moment, force = body.momentum(alpha, a0)
        if qd is not None:
            spin, momentum = body.momentum(omega, v0)
            moment = moment + ca.cross(omega, spin) + ca.cross(v0, momentum)
            force = force + ca.cross(omega, momentum)
        wrenches.append((moment, force))
    return _joint_torques(arm, axes, origins, wrenches)


def _joint_torques(arm: Arm, axes, origins, wrenches) -> ca.SX:
    """tau_j = s_j . (the sum of the wrenches of the bodies j .. n), from the tip down."""
    tau, N, F = [None] * arm.nq, ca.SX.zeros(3), ca.SX.zeros(3)
    for j in reversed(range(arm.nq)):
        N, F = N + wrenches[j][0], F + wrenches[j][1]
        z = axes[j]
        tau[j] = ca.dot(z, N - ca.cross(origins[j], F)) if arm.joints[j].revolute else ca.dot(z, F)
    return ca.vertcat(*tau)


def _composite_inertia(arm: Arm, bodies, axes, origins) -> ca.SX:
    """M(q) without the armature by the composite-rigid-body algorithm: O(nq^2). From the tip
    down, the composite body k..n (mass m, first moment h = sum m_i c_i, rotational inertia
    about the world origin I_O = sum R_i I_i R_i^T + m_i (|c_i|^2 1 - c_i c_i^T)) moved by
    joint k's spatial axis s_k = (w, v) has momentum p = m v + w x h, L = I_O w + h x v; then
    M_jk = M_kj = s_j . (L, p) for every j <= k (the composite moves rigidly with joint k)."""
    M = ca.SX.zeros(arm.nq, arm.nq)
    mass, moment, rotational = 0.0, ca.SX.zeros(3), ca.SX.zeros(3, 3)
    for k in reversed(range(arm.nq)):
        body = bodies[k]
        c = body.com
        mass += body.mass
        moment = moment + body.mass * c
        rotational = (
            rotational
            + body.rotation @ body.inertia @ body.rotation.T
            + body.mass * (ca.dot(c, c) * ca.SX.eye(3) - c @ c.T)
        )
        angular, linear = _motion_subspace(arm, axes, origins, k)
        p = mass * linear
        L = ca.cross(moment, linear)
        if angular is not None:
            p, L = p + ca.cross(angular, moment), L + rotational @ angular
        for j in range(k + 1):
            z = axes[j]
            entry = ca.dot(z, L - ca.cross(origins[j], p)) if arm.joints[j].revolute else ca.dot(z, p)
            M[j, k] = entry
            M[k, j] = entry
    return M


def build(arm: Arm) -> SymbolicModel:
    q = ca.SX.sym("q", arm.nq)
    qd = ca.SX.sym("qd", arm.nq)
    frames = [_fixed(arm.base)]  # frames[i] = world -> link frame i
    axes = []  # world direction of each joint's axis
    origins = []  # world position of each joint's frame origin, a point on its axis
    for i, joint in enumerate(arm.joints):
        joint_frame = _then(frames[-1], joint.origin)
        axes.append(_direction(joint_frame, joint.axis))
        origins.append(joint_frame[0:3, 3])
        frames.append(_then(joint_frame @ _motion(joint.axis, joint.revolute, q[i]), joint.link))
    fk = frames[-1] @ _fixed(arm.tool)

    def angular_jacobian(upto: int) -> ca.SX:
        """3 x nq map of qd to the angular velocity of link ``upto`` (0-based)."""
        cols = [axes[j] if (j <= upto and arm.joints[j].revolute) else ca.SX.zeros(3) for j in range(arm.nq)]
        return ca.horzcat(*cols)

    linear = ca.jacobian(fk[0:3, 3], q)
    full = ca.vertcat(linear, angular_jacobian(arm.nq - 1))
    jacobian = full[list(arm.task_indices), :]

    bodies = _bodies(arm, frames)
    potential = ca.SX(0)
    for body in bodies:
        potential -= body.mass * ca.dot(ca.DM(arm.gravity), body.com)
    armature = ca.DM([joint.armature for joint in arm.joints])
    inertia = _composite_inertia(arm, bodies, axes, origins) + ca.diag(armature)
    coriolis = _newton_euler(arm, bodies, axes, origins, qd=qd)
    inertia_times = _newton_euler(arm, bodies, axes, origins, qdd=qd) + armature * qd
    gravity = ca.gradient(potential, q)
    f_des = ca.SX.sym("f_des", len(arm.task_indices))
    held = _held_stiffness(arm, q, potential, fk[0:3, 3], axes, f_des)
    return SymbolicModel(q, qd, fk, jacobian, inertia, gravity, coriolis, inertia_times, f_des, held)


def _held_stiffness(arm: Arm, q, potential, tool, axes, f_des) -> ca.SX:
    """G = d(g + J^T f_des)/dq. With f = (f_v, f_w) the wrench in all six rows (f_des in the task
    rows), the linear rows of J^T f are the gradient of tool . f_v and g that of the potential V,
    so that part of G is the Hessian of V + tool . f_v (a symmetric O(nq^2) expression, where the
    Jacobian of J^T f was O(nq^3)); the angular rows are z_j . f_w for a revolute j, whose slope in
    q_k is f_w . (z_k x z_j) for a revolute k < j (turning joint k turns every axis beyond it)
    and 0 otherwise."""
    f = [ca.SX(0)] * 6
    for row, index in enumerate(arm.task_indices):
        f[index] = f_des[row]
    G, _ = ca.hessian(potential + ca.dot(tool, ca.vertcat(*f[0:3])), q)
    if not any(index >= 3 for index in arm.task_indices):
        return G  # no moment rows: f_w = 0
    f_w = ca.vertcat(*f[3:6])
    revolute = [joint.revolute for joint in arm.joints]
    for j in range(arm.nq):
        for k in range(j):
            if revolute[j] and revolute[k]:
                G[j, k] += ca.dot(f_w, ca.cross(axes[k], axes[j]))
    return G
