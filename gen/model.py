"""Stage 2: an :class:`~gen.armfile.Arm` -> its symbolic model in CasADi SX.

Conventions (README, "Conventions"):
- standard DH: ``T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``; joint i moves about/along z_{i-1}.
- modified (Craig) DH: ``T_i = Rx(alpha_i) Tx(a_i) Rz(theta_i) Tz(d_i)`` where joint i's
  ``a``/``alpha`` are Craig's a_{i-1}/alpha_{i-1}; joint i moves about/along z_i.
- link frame i is the frame T_i ends in; centres of mass and inertias are given in it.
- world -> tool: ``T = base * T_1 ... T_n * tool``.
- the Jacobian is the geometric one of the tool origin in the world frame, rows ``[v; w]``.
- dynamics ``M(q) qdd + c(q, qd) + g(q) = tau``.

The dynamics are derived from the link Jacobians: M = sum of J_i^T M_i J_i, g as
the gradient of the potential energy, and c in Kane's form (each body's
velocity-product acceleration by automatic differentiation, projected by J_i^T).
The numpy reference in :mod:`hybridgen.reference` uses the recursive Newton-Euler
algorithm instead, so the two share no algorithm.
"""
from __future__ import annotations

from dataclasses import dataclass

import math

import casadi as ca

from .armfile import Arm, Frame


def _cos_sin(angle):
    """cos and sin of ``angle``; exact 0 and +-1 for a constant multiple of pi/2 (up to its
    rounding), where math.cos(pi/2) = 6.1e-17 would otherwise be kept as a factor in every
    expression of the chain (the Panda's kernels: a third of their operations)."""
    if isinstance(angle, (int, float)):
        quarter = round(angle / (math.pi / 2))
        if abs(angle - quarter * math.pi / 2) <= 4 * 2.220446049250313e-16 * max(1.0, abs(angle)):
            return ((1, 0), (0, 1), (-1, 0), (0, -1))[quarter % 4]
    return ca.cos(angle), ca.sin(angle)


def _rot_x(angle):
    c, s = _cos_sin(angle)
    return ca.vertcat(ca.horzcat(1, 0, 0, 0), ca.horzcat(0, c, -s, 0), ca.horzcat(0, s, c, 0), ca.horzcat(0, 0, 0, 1))


def _rot_z(angle):
    c, s = _cos_sin(angle)
    return ca.vertcat(ca.horzcat(c, -s, 0, 0), ca.horzcat(s, c, 0, 0), ca.horzcat(0, 0, 1, 0), ca.horzcat(0, 0, 0, 1))


def _translate(x, y, z):
    return ca.vertcat(ca.horzcat(1, 0, 0, x), ca.horzcat(0, 1, 0, y), ca.horzcat(0, 0, 1, z), ca.horzcat(0, 0, 0, 1))


def _fixed(frame: Frame):
    """URDF origin: translate, then fixed-axis roll-pitch-yaw, R = Rz(yaw) Ry(pitch) Rx(roll)."""
    roll, pitch, yaw = frame.rpy
    cp, sp = _cos_sin(pitch)
    rot_y = ca.vertcat(ca.horzcat(cp, 0, sp, 0), ca.horzcat(0, 1, 0, 0), ca.horzcat(-sp, 0, cp, 0), ca.horzcat(0, 0, 0, 1))
    return _translate(*frame.xyz) @ _rot_z(yaw) @ rot_y @ _rot_x(roll)


def _joint_transform(convention: str, a, alpha, d, theta):
    if convention == "standard":
        return _rot_z(theta) @ _translate(0, 0, d) @ _translate(a, 0, 0) @ _rot_x(alpha)
    return _rot_x(alpha) @ _translate(a, 0, 0) @ _rot_z(theta) @ _translate(0, 0, d)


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


def build(arm: Arm) -> SymbolicModel:
    q = ca.SX.sym("q", arm.nq)
    qd = ca.SX.sym("qd", arm.nq)
    frames = [_fixed(arm.base)]  # frames[i] = world -> link frame i
    for i, joint in enumerate(arm.joints):
        theta = joint.theta + (q[i] if joint.revolute else 0)
        d = joint.d + (0 if joint.revolute else q[i])
        frames.append(frames[-1] @ _joint_transform(arm.convention, joint.a, joint.alpha, d, theta))
    fk = frames[-1] @ _fixed(arm.tool)
    # The frame whose z axis joint i moves about (standard: the one before T_i).
    axis_frames = frames[:-1] if arm.convention == "standard" else frames[1:]
    axes = [axis_frames[i][0:3, 2] for i in range(arm.nq)]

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
    inertia += ca.diag(ca.DM([joint.armature for joint in arm.joints]))
    gravity = ca.gradient(potential, q)
    return SymbolicModel(q, qd, fk, jacobian, inertia, gravity, coriolis)
