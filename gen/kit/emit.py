"""Stage 4: arm + kernels -> manifest.json -> C sources rendered from ``templates/``.

The manifest is the single description of a generated library: the templates
and the ctypes loader read nothing else about the arm (the kernels' C text is
the only other input of the templates).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
import shlex
from pathlib import Path

import jinja2

from ..arm.armfile import Arm
from ..base.resources import bundled_arm, template_dir
from ..base.version import __version__
from ..symbolic.printer import Kernel, literal
from . import contract
from .build import CODEGEN_FLAGS, library_file
from .contract import NUMERICS, manifest_entries

# The statuses each function can return (its \return line in the header).
_CHECKED = ["OK", "ERR_NULL", "ERR_NONFINITE"]
_REQUEST = [*_CHECKED, "ERR_BAD_FORMULATION", "ERR_BAD_SELECTION", "ERR_SINGULAR", "ERR_NO_CONVERGENCE"]


def _api(nq: int, nt: int) -> list[dict]:
    """The public functions: name, documentation, arguments in C order (each with its own
    documentation: what it is, units, frame), the statuses it can return."""

    def arr(name, direction, doc, *shape):
        return {"name": name, "kind": "array", "dir": direction, "doc": doc, "shape": list(shape)}

    def ints(name, doc, *shape):
        return {"name": name, "kind": "int", "dir": "out", "doc": doc, "shape": list(shape)}

    q, qd = (
        arr("q", "in", "joint positions (rad or m)", nq),
        arr("qd", "in", "joint velocities (rad/s or m/s)", nq),
    )
    t_des = arr("T_des", "in", "desired world -> tool homogeneous transform (position in m)", 4, 4)
    s = arr("S", "in", "selection matrix, symmetric idempotent (1 = position-controlled task row)", nt, nt)
    kp = arr("kp", "in", "position gain per joint (N m/rad or N/m)", nq)
    kv = arr("kv", "in", "velocity gain per joint (N m s/rad or N s/m)", nq)
    ns = 2 * nq
    formulation = {
        "name": "formulation",
        "kind": "int",
        "dir": "in",
        "shape": [],
        "doc": f'{contract.names(contract.FORMULATIONS)} (see "Formulations")',
    }
    count = {
        "name": "n",
        "kind": "size",
        "dir": "in",
        "doc": "number of configurations (rows of q)",
        "shape": [],
    }
    qs = arr("q", "in", "joint positions, one configuration per row (rad or m)", "n", nq)
    tau = arr("tau", "out", "joint torque command (N m or N)", nq)
    re = arr("re", "out", "real parts of the poles (1/s)", ns)
    im = arr("im", "out", "imaginary parts of the poles (rad/s)", ns)
    n_structural = ints("n_structural", "number of structural zero poles, the last entries of re and im")
    margin = arr("margin", "out", "largest real part of the other poles (1/s)")
    status = ints("status", "status of each configuration", "n")
    state = "closed-loop state matrix, state [q; qd] (entries in 1/s^2 and 1/s)"
    return [
        {
            "name": "fk",
            "doc": "World -> tool homogeneous transform (m).",
            "errors": _CHECKED,
            "args": [q, arr("T", "out", "world -> tool homogeneous transform (position in m)", 4, 4)],
        },
        {
            "name": "jacobian",
            "doc": "Geometric Jacobian of the tool origin in the world frame, task rows of "
            "[v; w] (m/rad and rad/rad; m/m for prismatic joints).",
            "errors": _CHECKED,
            "args": [
                q,
                arr("J", "out", "geometric Jacobian, task rows of [v; w] in the world frame", nt, nq),
            ],
        },
        {
            "name": "inertia",
            "doc": "Joint-space inertia M(q), armature included (kg m^2, kg).",
            "errors": _CHECKED,
            "args": [q, arr("M", "out", "joint-space inertia, symmetric (kg m^2, kg)", nq, nq)],
        },
        {
            "name": "gravity",
            "doc": "Gravity torque g(q) of M qdd + c + g = tau (N m, N).",
            "errors": _CHECKED,
            "args": [q, arr("g", "out", "gravity torque (N m or N)", nq)],
        },
        {
            "name": "coriolis",
            "doc": "Coriolis and centrifugal torque c = C(q, qd) qd (N m, N).",
            "errors": _CHECKED,
            "args": [q, qd, arr("c", "out", "Coriolis and centrifugal torque (N m or N)", nq)],
        },
        {
            "name": "forward_dynamics",
            "doc": "qdd = M^-1 (tau - c - g) by Cholesky; ERR_SINGULAR if M is singular.",
            "errors": [*_CHECKED, "ERR_SINGULAR"],
            "args": [
                q,
                qd,
                arr("tau", "in", "joint torques (N m or N)", nq),
                arr("qdd", "out", "joint accelerations (rad/s^2 or m/s^2)", nq),
            ],
        },
        {
            "name": "pose_error",
            "doc": "Task error, desired minus actual: position difference (m) and, for "
            "orientation rows, the rotation vector of R_des R^T (rad).",
            "errors": _CHECKED,
            "args": [q, t_des, arr("xe", "out", "task error, task rows, world frame (m, rad)", nt)],
        },
        {
            "name": "joint_error",
            "doc": "Selected joint error theta_es: ORIGINAL = J^-1 S xe (eq. 4; J^+ S xe "
            "when J is not square), MIN_NORM = (S J)^+ xe (eq. 12), DAMPED = B^T (B B^T + lambda^2 I)^-1 "
            "W^T xe "
            "(B = W^T J, S = W W^T; lambda from the smallest singular value of B, see the top).",
            "errors": _REQUEST,
            "args": [
                q,
                s,
                arr("xe", "in", "task error, as pose_error gives it (m, rad)", nt),
                formulation,
                arr("theta_es", "out", "selected joint error (rad or m)", nq),
            ],
        },
        {
            "name": "hybrid_step",
            "doc": "Control law of Figure 2: tau = kp.theta_es + kv.thetad_es + "
            "J^T (I - S)(f_des + kf.(f_des - f)) + g(q), theta_es from pose_error(q, T_des), thetad_es the "
            "same "
            "map applied to -J qd.",
            "errors": _REQUEST,
            "args": [
                q,
                qd,
                t_des,
                s,
                arr("f", "in", "measured wrench the tool exerts, task rows (N, N m)", nt),
                arr("f_des", "in", "desired wrench the tool exerts, task rows (N, N m)", nt),
                kp,
                kv,
                arr("kf", "in", "force gain per task row (dimensionless)", nt),
                formulation,
                tau,
            ],
        },
        {
            "name": "closed_loop",
            "doc": "State matrix of eq. 19 at the equilibrium q (qd = 0, T_des = fk(q), "
            "f = f_des = 0, kf = 0), state [q; qd]: the Jacobian of the closed-loop dynamics, from CasADi.",
            "errors": _REQUEST,
            "args": [q, s, kp, kv, formulation, arr("A", "out", state, ns, ns)],
        },
        {
            "name": "eigvals",
            "doc": "All eigenvalues of a general real 2NQ x 2NQ matrix (balancing, Householder "
            "Hessenberg reduction, Francis double-shift QR); complex pairs conjugate and adjacent, +imag "
            "first.",
            "errors": [*_CHECKED, "ERR_NO_CONVERGENCE"],
            "args": [
                arr("A", "in", "a real square matrix", ns, ns),
                arr("re", "out", "real parts of the eigenvalues", ns),
                arr("im", "out", "imaginary parts of the eigenvalues", ns),
            ],
        },
        {
            "name": "poles",
            "doc": "Closed-loop poles of eq. 19: the 2 r poles of the system reduced to the range "
            "of T (r = rank T) first, then the n_structural = 2 (NQ - r) structural zeros, exactly 0. "
            "margin is the "
            "largest real part of the other poles (< 0: locally stable; 0 if r = 0).",
            "errors": _REQUEST,
            "args": [q, s, kp, kv, formulation, re, im, n_structural, margin],
        },
        {
            "name": "poles_batch",
            "doc": "poles() for n configurations q (n x NQ) with the same S and gains; "
            "status[i] per configuration, return value the first non-zero status.",
            "errors": _REQUEST,
            "args": [
                count,
                qs,
                s,
                kp,
                kv,
                formulation,
                arr("re", "out", re["doc"] + ", one row per configuration", "n", ns),
                arr("im", "out", im["doc"] + ", one row per configuration", "n", ns),
                ints("n_structural", n_structural["doc"] + ", per configuration", "n"),
                arr("margin", "out", margin["doc"] + ", per configuration", "n"),
                status,
            ],
        },
        {
            "name": "sufficient_condition",
            "doc": "Extreme eigenvalues lo, hi of the symmetric part of T: eq. 13, "
            "0 <= theta_e' T theta_e <= theta_e' theta_e, holds for every theta_e iff lo >= 0 and hi <= 1.",
            "errors": _REQUEST,
            "args": [
                q,
                s,
                formulation,
                arr("lo", "out", "smallest eigenvalue of (T + T')/2"),
                arr("hi", "out", "largest eigenvalue of (T + T')/2"),
            ],
        },
        {
            "name": "sufficient_condition_batch",
            "doc": "sufficient_condition() for n configurations q (n x NQ).",
            "errors": _REQUEST,
            "args": [
                count,
                qs,
                s,
                formulation,
                arr("lo", "out", "smallest eigenvalue of (T + T')/2, per configuration", "n"),
                arr("hi", "out", "largest eigenvalue of (T + T')/2, per configuration", "n"),
                status,
            ],
        },
        {
            "name": "saturate",
            "doc": "tau_out = tau_in clamped to [-EFFORT_LIMIT, EFFORT_LIMIT] per joint "
            "(joints without a limit pass through); n_clamped = how many were clamped. tau_out may be "
            "tau_in.",
            "errors": _CHECKED,
            "args": [
                arr("tau_in", "in", "joint torque command (N m or N)", nq),
                arr("tau_out", "out", "the command clamped (N m or N); may be tau_in", nq),
                ints("n_clamped", "number of joints clamped"),
            ],
        },
        {
            "name": "hold",
            "doc": "Safe hold tau = g(q) - kv.qd: gravity compensation and joint damping, the command "
            "when hybrid_step fails (needs only q and qd; fails only on NULL or non-finite input).",
            "errors": _CHECKED,
            "args": [q, qd, kv, tau],
        },
        {
            "name": "null_space",
            "doc": "Posture and damping torque N^T (kr.(q_rest - q) - kn.qd) in the null space of "
            "the task Jacobian, N = I - J^+ J (J^+ with the RANK_RTOL cutoff), to add to tau; zero for a "
            "non-redundant "
            "arm away from singularities. Not part of closed_loop, poles or sufficient_condition.",
            "errors": [*_CHECKED, "ERR_NO_CONVERGENCE"],
            "args": [
                q,
                qd,
                arr("q_rest", "in", "rest posture (rad or m)", nq),
                arr("kr", "in", "posture gain per joint (N m/rad or N/m)", nq),
                arr("kn", "in", "self-motion damping gain per joint (N m s/rad or N s/m)", nq),
                arr("tau", "out", "null-space torque to add to the command (N m or N)", nq),
            ],
        },
        *_contact_api(q, s, kp, kv, formulation, arr, re, im, n_structural, margin, nt, ns),
        *_sampled_api(q, qs, s, kp, kv, formulation, count, status, arr, ints, nq, nt),
        *_controller_api(q, qd, t_des, tau, arr, nt),
    ]


def _contact_api(
    q, s, kp, kv, formulation, arr, re, im, n_structural, margin, nt: int, ns: int
) -> list[dict]:
    """The closed loop in contact with a linear spring environment (header: "In contact")."""
    kf = arr("kf", "in", "force gain per task row (dimensionless)", nt)
    ke = arr("Ke", "in", "environment stiffness, task rows, world frame (N/m, N m/rad)", nt, nt)
    return [
        {
            "name": "closed_loop_contact",
            "doc": "State matrix of the closed loop in contact at the equilibrium q "
            "(qd = 0, T_des = fk(q), f = f_des with S f_des = 0), state [q; qd], the environment a spring "
            "f = f_des + Ke (x(q) - x(q_eq)): closed_loop's K plus Kc = -J^T (I + (I - S) diag(kf)) Ke J, "
            'from CasADi. f_des does not enter (see "In contact").',
            "errors": _REQUEST,
            "args": [
                q,
                s,
                kp,
                kv,
                kf,
                ke,
                formulation,
                arr("A", "out", "closed-loop state matrix in contact, state [q; qd]", ns, ns),
            ],
        },
        {
            "name": "poles_contact",
            "doc": "Poles of closed_loop_contact: the 2 r poles of the system reduced to the "
            "row space of [T; Ke J] (r its rank) first, then the n_structural = 2 (NQ - r) structural "
            "zeros, exactly "
            "0; margin as in poles() (< 0: locally stable in contact).",
            "errors": _REQUEST,
            "args": [q, s, kp, kv, kf, ke, formulation, re, im, n_structural, margin],
        },
    ]


def _sampled_api(q, qs, s, kp, kv, formulation, count, status, arr, ints, nq: int, nt: int) -> list[dict]:
    """The sampled-data loop in contact (header: "Sampled"). Analysis functions: their frames
    exceed the real-time stack budget (the header says by how much they may)."""
    nz = 3 * nq + 2 * nt

    def scalar(name, doc):
        return {"name": name, "kind": "scalar", "dir": "in", "doc": doc, "shape": []}

    def optional(a):
        return {**a, "optional": True}

    kf = arr("kf", "in", "force gain per task row (dimensionless)", nt)
    ke = arr("Ke", "in", "environment stiffness, task rows, world frame (N/m, N m/rad)", nt, nt)
    inputs = [
        kf,
        ke,
        formulation,
        scalar("period", "control period T (s), > 0"),
        {
            "name": "delay",
            "kind": "int",
            "dir": "in",
            "shape": [],
            "doc": "computation delay in periods, 0 or 1 (1: tau from the samples at kT is applied over "
            "[(k+1)T, (k+2)T))",
        },
        optional(
            arr(
                "kd",
                "in",
                "force-direction damping per task row, >= 0 (N s/m, N m s/rad; 0 = off, as the paper)",
                nt,
            )
        ),
        optional(arr("ki", "in", "force-error integral gain per task row, >= 0 (1/s; 0 = off)", nt)),
        optional(scalar("tau_f", "force filter time constant (s), >= 0 (0 = off): a = exp(-T / tau_f)")),
        optional(
            arr(
                "f_des",
                "in",
                "desired wrench (N, N m), S f_des = 0: enters only through the held J^T f_des "
                "(0 = neglected)",
                nt,
            )
        ),
    ]
    re = arr("re", "out", "real parts of the poles (dimensionless, z-plane)", nz)
    im = arr("im", "out", "imaginary parts of the poles (z-plane)", nz)
    n_poles = ints("n_poles", "number of the loop's poles, the first entries of re and im")
    n_structural = ints(
        "n_structural", "number of structural poles after them (uncontrolled subspace, delay, unseen states)"
    )
    radius = arr("radius", "out", "largest |z| of the loop's poles (< 1: locally stable)")
    errors = [*_REQUEST, "ERR_BAD_CONFIG"]
    return [
        {
            "name": "poles_sampled",
            "analysis": True,
            "doc": "Poles of the sampled-data closed loop in contact at the equilibrium q: the plant "
            "(arm and spring f = f_des + Ke (x - x_eq), as closed_loop_contact) under zero-order hold of tau "
            "over each period, the controller (hybrid_step's law with the optional kd, integral and filter) "
            "sampled at kT, gravity and J^T f_des computed at the sample and held, delay 0 or 1 period. The "
            "uncontrolled subspace (null space of [T; Ke J; diag(kd) F J]) is removed before discretizing: "
            "the n_poles poles of the rest first, then the n_structural structural poles (see "
            '"Sampled"). radius = max |z| of the first n_poles; ln(radius) / period is the rate (1/s).',
            "errors": errors,
            "args": [
                q,
                s,
                kp,
                kv,
                *inputs,
                re,
                im,
                n_poles,
                n_structural,
                radius,
            ],
        },
        {
            "name": "poles_sampled_batch",
            "analysis": True,
            "doc": "poles_sampled() for n configurations q (n x NQ) with the same S, gains and period; "
            "status[i] per configuration, return value the first non-zero status.",
            "errors": errors,
            "args": [
                count,
                qs,
                s,
                kp,
                kv,
                *inputs,
                arr("re", "out", re["doc"] + ", one row per configuration", "n", nz),
                arr("im", "out", im["doc"] + ", one row per configuration", "n", nz),
                ints("n_poles", n_poles["doc"] + ", per configuration", "n"),
                ints("n_structural", n_structural["doc"] + ", per configuration", "n"),
                arr("radius", "out", radius["doc"] + ", per configuration", "n"),
                status,
            ],
        },
    ]


def _controller_api(q, qd, t_des, tau, arr, nt: int) -> list[dict]:
    """The sampled controller (header: "The controller"): its state is a caller-owned struct."""

    def state(direction, doc):
        return {
            "name": "ctl",
            "kind": "struct",
            "type": "controller",
            "dir": direction,
            "doc": doc,
            "shape": [],
        }

    config = {
        "name": "config",
        "kind": "struct",
        "type": "controller_config",
        "dir": "in",
        "doc": "the configuration, copied into ctl (may be &ctl->config)",
        "shape": [],
    }
    _config = "ERR_BAD_FORMULATION", "ERR_BAD_SELECTION", "ERR_BAD_CONFIG"
    return [
        {
            "name": "controller_init",
            "doc": "Checks config and makes ctl a controller of it, unseeded (z = 0; the first step "
            "seeds the filter and the rate limiter). On an error ctl is not ready: every call but "
            "init then returns ERR_BAD_CONFIG.",
            "errors": ["OK", "ERR_NULL", "ERR_NONFINITE", *_config],
            "args": [state("out", "the controller (caller-owned, any content)"), config],
        },
        {
            "name": "controller_configure",
            "doc": "Changes the configuration of a running controller (S, gains, remedies, period) "
            "without resetting it: the filter, the rate limiter and the seeding stay, the integral "
            "keeps its value on the rows that stay force-controlled, z = clamp((I - S) z, -z_max, z_max) "
            "(0 if the integral is now off). On an error ctl is unchanged and runs on with its old "
            'configuration. See "The controller" for a contact transition.',
            "errors": ["OK", "ERR_NULL", "ERR_NONFINITE", *_config],
            "args": [state("inout", "an initialized controller"), config],
        },
        {
            "name": "controller_reset",
            "doc": "Unseeds the state: z = 0, and the next step seeds the filter and the rate limiter "
            "(no rate limit on that step). The configuration stays.",
            "errors": ["OK", "ERR_NULL", "ERR_BAD_CONFIG"],
            "args": [state("inout", "an initialized controller")],
        },
        {
            "name": "controller_step",
            "doc": "One tick of the sampled controller (the law and the order of its steps: "
            '"The controller"): with every remedy off and xd_des = 0, tau is hybrid_step\'s bit for '
            "bit. On an error tau = 0 and the state is unseeded (z = 0; the next good tick seeds the "
            "filter and the rate limiter): command hold() on that tick.",
            "errors": [*_REQUEST, "ERR_BAD_CONFIG"],
            "args": [
                state("inout", "an initialized controller; its state advances by one tick"),
                q,
                qd,
                t_des,
                arr(
                    "xd_des",
                    "in",
                    "desired task velocity, task rows, world frame (m/s, rad/s); zeros for a set-point",
                    nt,
                ),
                arr("f", "in", "measured wrench the tool exerts, task rows (N, N m)", nt),
                arr("f_des", "in", "desired wrench the tool exerts, task rows (N, N m)", nt),
                tau,
            ],
        },
        {
            "name": "controller_step_accel",
            "doc": "controller_step with the desired task acceleration xdd_des fed forward: "
            "tau += M(q) thetadd_ff, thetadd_ff = xdd_des through the formulation's map (the "
            'position-controlled directions only; "The controller", step 2), before the rate limit '
            "and the saturation. With xdd_des = 0, tau is controller_step's bit for bit. Errors as "
            "controller_step's.",
            "errors": [*_REQUEST, "ERR_BAD_CONFIG"],
            "args": [
                state("inout", "an initialized controller; its state advances by one tick"),
                q,
                qd,
                t_des,
                arr(
                    "xd_des",
                    "in",
                    "desired task velocity, task rows, world frame (m/s, rad/s); zeros for a set-point",
                    nt,
                ),
                arr(
                    "xdd_des",
                    "in",
                    "desired task acceleration, task rows, world frame (m/s^2, rad/s^2); zeros: "
                    "controller_step",
                    nt,
                ),
                arr("f", "in", "measured wrench the tool exerts, task rows (N, N m)", nt),
                arr("f_des", "in", "desired wrench the tool exerts, task rows (N, N m)", nt),
                tau,
            ],
        },
    ]


def _structs(nq: int, nt: int, real: str) -> list[dict]:
    """The public structs (the controller's configuration and state), fields in C order, each
    with its size and alignment for ``real`` (natural alignment: ``real`` 8 or 4 bytes, int 4)."""

    def field(name, kind, doc, *shape):
        return {"name": name, "kind": kind, "doc": doc, "shape": list(shape)}

    config = [
        field(
            "S", "real", "selection matrix, symmetric idempotent (1 = position-controlled task row)", nt, nt
        ),
        field("kp", "real", "position gain per joint (N m/rad or N/m), >= 0", nq),
        field("kv", "real", "velocity gain per joint (N m s/rad or N s/m), >= 0", nq),
        field("kf", "real", "force gain per task row (dimensionless), >= 0", nt),
        field(
            "kd",
            "real",
            "force-direction damping per task row (N s/m, N m s/rad), >= 0; 0 = off (a departure from "
            "the paper)",
            nt,
        ),
        field("ki", "real", "force-error integral gain per task row (1/s), >= 0; 0 = off (departure)", nt),
        field(
            "z_max",
            "real",
            "anti-windup clamp of the integral per task row (N, N m), >= 0; > 0 where ki > 0",
            nt,
        ),
        field(
            "dtau_max",
            "real",
            "torque-rate limit per joint (N m/s, N/s), >= 0; 0 = off for that joint (departure)",
            nq,
        ),
        field("period", "real", "control period T (s), > 0"),
        field("tau_f", "real", "force filter time constant (s), >= 0; 0 = off (departure)"),
        field("formulation", "int", f"{contract.names(contract.FORMULATIONS)}"),
        field("saturate", "int", "1: clamp the output to EFFORT_LIMIT as saturate() does; 0: off"),
    ]
    state = [
        {
            "name": "config",
            "kind": "struct",
            "type": "controller_config",
            "doc": "the configuration (read-only: change it with controller_configure)",
            "shape": [],
        },
        field("a", "real", "filter coefficient exp(-period / tau_f), 0 when the filter is off"),
        field("z", "real", "force-error integral (N, N m), task rows", nt),
        field("fh", "real", "filtered force of the last tick (N, N m), task rows", nt),
        field("tau_prev", "real", "the last output (N m or N): what the rate limiter compares with", nq),
        field("integral", "int", "1 if some ki > 0"),
        field("damping", "int", "1 if some kd > 0"),
        field("seeded", "int", "0 until the first good tick after init, reset or an error"),
        field("ready", "int", "1 after a successful init"),
    ]
    width = {"real": 8 if real == "double" else 4, "int": 4}
    structs: list[dict] = []
    for name, doc, fields in (
        ("controller_config", "Configuration of the sampled controller (all remedies 0 = off).", config),
        (
            "controller",
            "The sampled controller's configuration and state: caller-owned (static, on a stack, "
            "anywhere), one per controlled arm; only the controller_* functions write it.",
            state,
        ),
    ):
        offset, align = 0, 1
        for f in fields:
            if f["kind"] == "struct":
                inner = next(s for s in structs if s["name"] == f["type"])
                size, a = inner["size"], inner["align"]
            else:
                a = width[f["kind"]]
                size = a * math.prod(f["shape"])
            offset = -(-offset // a) * a
            offset += size
            align = max(align, a)
        structs.append(
            {"name": name, "doc": doc, "fields": fields, "size": -(-offset // align) * align, "align": align}
        )
    return structs


def _provenance(arm: Arm, real: str) -> dict:
    """Which robot the kit is: the source file (base name and sha256), a URDF's chain, the base
    and tool frames of the model, and the command that regenerates the kit from the file (a
    bundled arm by its name, which works from any folder; ``--out`` is the caller's)."""
    frames = {
        "base_frame": {"xyz": list(arm.base.xyz), "rpy": list(arm.base.rpy)},
        "tool_frame": {"xyz": list(arm.tool.xyz), "rpy": list(arm.tool.rpy)},
    }
    src = arm.source
    if src is None:  # parsed from bytes: no file to name
        return {"file": None, "sha256": arm.sha256, "format": "arm file", "command": None, **frames}
    stem = Path(src.file).stem
    bundled = bundled_arm(stem) if src.base_link is None and src.file == f"{stem}.yaml" else None
    is_bundled = bundled is not None and hashlib.sha256(bundled.read_bytes()).hexdigest() == src.sha256
    real_option = () if real == "double" else ("--real", real)
    command = ["hybridgen", "codegen", stem if is_bundled else src.file, *src.options, *real_option]
    entry = {
        "file": src.file,
        "sha256": src.sha256,
        "format": "arm file" if src.base_link is None else "urdf",
        "bundled": is_bundled,
        "command": shlex.join(command),
        **frames,
    }
    if src.base_link is not None:
        entry.update(base_link=src.base_link, tip_link=src.tip_link)
    elif arm.imported_from is not None:  # an arm file of hybridgen import: the URDF chain it is
        entry["imported_from"] = dataclasses.asdict(arm.imported_from)
    return entry


def manifest(arm: Arm, kernels: list[Kernel], real: str) -> dict:
    if real not in NUMERICS:
        raise ValueError(f"REAL={real!r} is not supported; supported: {', '.join(NUMERICS)}")
    return {
        "name": arm.name,
        "generator": f"hybridgen {__version__}",
        "arm_sha256": arm.sha256,
        # The source file and how to regenerate the kit from it (see _provenance).
        "source": _provenance(arm, real),
        "real": real,
        "convention": arm.convention,
        "nq": arm.nq,
        "nt": arm.nt,
        "task": list(arm.task),
        "task_indices": list(arm.task_indices),
        # Per joint, in the order of q: its name (a URDF's joint name), limits (rad or m), effort
        # (N m or N) and velocity (rad/s or m/s); null if the file does not give it.
        "joints": [
            {
                "name": j.name,
                "type": j.type,
                "limits": list(j.limits) if j.limits else None,
                "effort": j.effort,
                "velocity": j.velocity,
            }
            for j in arm.joints
        ],
        **manifest_entries(real),
        "damping": {"lambda_max": arm.damping.lambda_max, "threshold": arm.damping.threshold},
        "functions": _api(arm.nq, arm.nt),
        "structs": _structs(arm.nq, arm.nt, real),
        "kernels": [{"name": k.c_name, "doc": k.doc, "instructions": k.n_operations} for k in kernels],
    }


def environment(folder: Path | None = None) -> jinja2.Environment:
    """The jinja2 settings of every template of the project (strict: an unknown name fails)."""
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(folder or template_dir()),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
    )


# The files of the C runtime (templates/runtime/) pasted into every <arm>.c after the kernels,
# in this order: each uses only what comes before it. runtime.h comes first, and sin_cos.c
# before the kernels when they call it.
RUNTIME_FILES = (
    "linalg.c",
    "svd.c",
    "maps.c",
    "pose.c",
    "cholesky.c",
    "eigen.c",
    "closed_loop.c",
    "api.c",
    "contact.c",
    "zoh.c",
    "sampled.c",
    "controller.c",
)
_LOCAL_INCLUDE = re.compile(r'^#include "[^"]+"\n', re.M)


def runtime_text(name: str) -> str:
    """A runtime file as pasted: without its includes of the runtime's own headers (the pasted
    file has their text already)."""
    return re.sub(r"\n{3,}", "\n\n", _LOCAL_INCLUDE.sub("", template_dir("runtime", name).read_text()))


def comment_text(text) -> str:
    """Text from the user's files (a file name, a URDF's link and joint names) made safe inside a
    C, CMake or make comment: control characters (a newline would end a # comment) become '?', and
    "*/" (which would end a C comment) becomes "*\\/"."""
    return re.sub(r"[\x00-\x1f\x7f]", "?", str(text)).replace("*/", "*\\/")


def _context(spec: dict, kernels: list[Kernel]) -> tuple[jinja2.Environment, dict]:
    env = environment()
    single = spec["real"] == "float"
    env.filters["lit"] = lambda value: literal(value, single)
    env.filters["comment"] = comment_text
    context = {
        "m": spec,
        "kernels": kernels,
        "P": spec["name"],
        "U": spec["name"].upper(),
        # The kit's default flags; Clang rejects GCC's -f(no-)tree-* flags.
        "optimization": CODEGEN_FLAGS,
        "clang_optimization": [f for f in CODEGEN_FLAGS if "tree-" not in f],
    }
    return env, context


def runtime_header(spec: dict) -> tuple[str, str]:
    """(<arm>.h, hg_config.h) of a manifest: what the runtime files need to compile on their own
    (tests/test_runtime.py builds them at sizes no bundled arm has)."""
    env, context = _context(spec, [])
    return (
        env.get_template("header.h.jinja").render(context),
        env.get_template("config.h.jinja").render(context),
    )


def _source(env: jinja2.Environment, context: dict) -> str:
    uses_sin_cos = any("sin_cos(" in k.source for k in context["kernels"])
    pasted = ["runtime.h", *(["sin_cos.c"] if uses_sin_cos else []), *RUNTIME_FILES]
    return env.get_template("source.c.jinja").render(
        context,
        config=env.get_template("config.h.jinja").render(context),
        runtime={name: runtime_text(name) for name in pasted},
        runtime_files=RUNTIME_FILES,
    )


def render(spec: dict, kernels: list[Kernel], reports: tuple[str, ...] = ()) -> dict[str, str]:
    """File name -> text of every generated source. ``reports``: the other files the caller
    writes into the same OUT (listed in the manifest's "files", so a later run replaces them)."""
    env, context = _context(spec, kernels)
    name = spec["name"]
    sources = {
        f"{name}.h": env.get_template("header.h.jinja").render(context),
        f"{name}.c": _source(env, context),
        "CMakeLists.txt": env.get_template("CMakeLists.txt.jinja").render(context),
        f"{name}.mk": env.get_template("library.mk.jinja").render(context),
        "hybridgen_arm.h": env.get_template("arm_alias.h.jinja").render(context),
    }
    # "files": what codegen writes into OUT, so that a later run replaces only these; "sha256": the
    # sources as written, so that a later run refuses to discard a hand edit (base.outdir.check).
    owned = {
        **spec,
        "kind": "library",
        "files": sorted([*sources, library_file(name), *reports]),
        "sha256": {file: hashlib.sha256(text.encode()).hexdigest() for file, text in sorted(sources.items())},
    }
    return {**sources, "manifest.json": json.dumps(owned, indent=2, sort_keys=True) + "\n"}
