"""Stage 2: an :class:`~hybridgen.arm.armfile.Arm` -> its symbolic model in CasADi SX.

Conventions (docs/arm-file.md, "Conventions"):
- every joint, whatever the arm file's convention, is ``T_i = origin_i * motion_i(q_i) * link_i``
  (:mod:`hybridgen.arm.armfile` turns DH rows into this form): ``motion`` turns about the unit
  ``axis`` (revolute) or moves along it (prismatic), in the joint frame;
- link frame i is the frame T_i ends in; centres of mass and inertias are given in it.
- world -> tool: ``T = base * T_1 ... T_n * tool``.
- the Jacobian is the geometric one of the tool origin in the world frame, rows ``[v; w]``.
- dynamics ``M(q) qdd + c(q, qd) + g(q) = tau``.

The dynamics are derived from the link Jacobians: M = sum of J_i^T M_i J_i, g as
the gradient of the potential energy, and c in Kane's form (each body's
velocity-product acceleration by automatic differentiation, projected by J_i^T).
The numpy reference in :mod:`hybridgen.evidence.reference` uses the recursive Newton-Euler
algorithm instead, so the two share no algorithm.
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


def _inertia_times(arm: Arm, frames, axes, origins, v: ca.SX) -> ca.SX:
    """M(q) v without the armature, by Newton-Euler at zero velocity and gravity with v as the
    joint accelerations, in the world frame: O(nq) where forming M is O(nq^2) (the acceleration
    feed-forward needs M times one vector). Forward, each link's angular acceleration and the
    linear acceleration of the point of it at the world origin: alpha_i = alpha_(i-1) + z_i v_i,
    a0_i = a0_(i-1) + (o_i x z_i) v_i (revolute) or + z_i v_i (prismatic). Then each body's
    force f = m (a0 + alpha x c) at its centre of mass c and moment about the origin
    n = I alpha + c x f, summed from the tip down (F_j, N_j): tau_j = z_j . (N_j - o_j x F_j)
    (revolute) or z_j . F_j (prismatic)."""
    alpha, a0, forces, moments = ca.SX.zeros(3), ca.SX.zeros(3), [], []
    for i, joint in enumerate(arm.joints):
        z, o = axes[i], origins[i]
        if joint.revolute:
            alpha, a0 = alpha + z * v[i], a0 + ca.cross(o, z) * v[i]
        else:
            a0 = a0 + z * v[i]
        rotation = frames[i + 1][0:3, 0:3]
        com = frames[i + 1][0:3, 3] + rotation @ ca.DM(joint.com)
        force = joint.mass * (a0 + ca.cross(alpha, com))
        spin = rotation @ (ca.DM(joint.inertia_matrix()) @ (rotation.T @ alpha))  # I alpha, I not formed
        forces.append(force)
        moments.append(spin + ca.cross(com, force))
    tau, F, N = [None] * arm.nq, ca.SX.zeros(3), ca.SX.zeros(3)
    for j in reversed(range(arm.nq)):
        F, N = F + forces[j], N + moments[j]
        z = axes[j]
        tau[j] = ca.dot(z, N - ca.cross(origins[j], F)) if arm.joints[j].revolute else ca.dot(z, F)
    return ca.vertcat(*tau)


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

    inertia = ca.SX.zeros(arm.nq, arm.nq)
    coriolis = ca.SX.zeros(arm.nq)
    potential = ca.SX(0)
    for i, joint in enumerate(arm.joints):
        rotation = frames[i + 1][0:3, 0:3]
        com = frames[i + 1][0:3, 3] + rotation @ ca.DM(joint.com)
        jv, jw = ca.jacobian(com, q), angular_jacobian(i)
        inertia_world = rotation @ ca.DM(joint.inertia_matrix()) @ rotation.T
        inertia += joint.mass * (jv.T @ jv) + jw.T @ inertia_world @ jw
        potential -= joint.mass * ca.dot(ca.DM(arm.gravity), com)
        # Kane's form of c: each body's velocity-product accelerations (d/dt of J qd at
        # qdd = 0, by forward-mode AD) projected back through its Jacobians.
        v, w = jv @ qd, jw @ qd
        a, alpha = ca.jtimes(v, q, qd), ca.jtimes(w, q, qd)
        coriolis += jv.T @ (joint.mass * a) + jw.T @ (inertia_world @ alpha + ca.cross(w, inertia_world @ w))
    armature = ca.DM([joint.armature for joint in arm.joints])
    inertia += ca.diag(armature)
    inertia_times = _inertia_times(arm, frames, axes, origins, qd) + armature * qd
    gravity = ca.gradient(potential, q)
    return SymbolicModel(q, qd, fk, jacobian, inertia, gravity, coriolis, inertia_times)
