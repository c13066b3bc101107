"""Stage 4: arm + kernels -> manifest.json -> C sources rendered from ``templates/``.

The manifest is the single description of a generated library: the templates
and the ctypes loader read nothing else about the arm (the kernels' C text is
the only other input of the templates).
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import jinja2

from . import __version__
from .build import CODEGEN_FLAGS
from .armfile import Arm
from .build import library_file
from .printer import Kernel, literal
from .resources import template_dir


# Numerical settings of the double-precision library; each is documented in the header.
NUMERICS = {
    "double": {
        "eps": 2.220446049250313e-16,
        # Singular values <= rank_rtol * sigma_max count as zero in every pseudoinverse.
        "rank_rtol": 1e-10,
        # The QR fast path of the projection maps is taken when a bound on the condition
        # number of the selected rows is <= qr_cond_max; 0.01 / rank_rtol keeps it a factor 100
        # inside the region where the SVD keeps every singular value.
        "qr_cond_max": 1e8,
        # S must satisfy max|S - S'| <= tol and max|S S - S| <= tol.
        "selection_tol": 1e-9,
        # A Cholesky pivot <= pivot_rtol * max(diag M) makes M singular.
        "pivot_rtol": 1e-12,
        # Verdict on eq. 13: violated only if lo < -condition_tol or hi > 1 + condition_tol.
        "condition_tol": 1e-9,
        "svd_max_sweeps": 60,
        # Eigenvalues: at most qr_iterations_per_row * max(10, n) QR iterations (LAPACK's dlahqr
        # cap), after at most balance_max_passes balancing passes of balance_max_scalings each.
        "qr_iterations_per_row": 30,
        "balance_max_passes": 16,
        "balance_max_scalings": 64,
    },
    "float": {
        "eps": 1.1920928955078125e-07,
        "rank_rtol": 1e-5,
        "qr_cond_max": 1e3,
        "selection_tol": 1e-5,
        "pivot_rtol": 1e-6,
        "condition_tol": 1e-4,
        "svd_max_sweeps": 60,
        "qr_iterations_per_row": 30,
        "balance_max_passes": 16,
        "balance_max_scalings": 64,
    },
}

ERROR_CODES = [
    ("OK", 0, "success; every output is finite"),
    ("ERR_NULL", -1, "a pointer argument is NULL"),
    ("ERR_NONFINITE", -2, "an input is NaN or infinite, or a result overflowed"),
    ("ERR_BAD_FORMULATION", -3, "formulation is not ORIGINAL, MIN_NORM or DAMPED"),
    ("ERR_BAD_SELECTION", -4, "S is not symmetric idempotent within SELECTION_TOL"),
    ("ERR_SINGULAR", -5, "ORIGINAL with a rank-deficient square J, or a singular inertia M"),
    ("ERR_NO_CONVERGENCE", -6, "the Jacobi SVD or the QR eigenvalue iteration hit its iteration cap"),
]


def _api(nq: int, nt: int) -> list[dict]:
    """The public functions: name, documentation, arguments in C order."""
    def arr(name, direction, *shape):
        return {"name": name, "kind": "array", "dir": direction, "shape": list(shape)}

    def ints(name, *shape):
        return {"name": name, "kind": "int", "dir": "out", "shape": list(shape)}

    q, qd = arr("q", "in", nq), arr("qd", "in", nq)
    t_des, s = arr("T_des", "in", 4, 4), arr("S", "in", nt, nt)
    kp, kv = arr("kp", "in", nq), arr("kv", "in", nq)
    ns = 2 * nq
    formulation = {"name": "formulation", "kind": "int", "dir": "in", "shape": []}
    count = {"name": "n", "kind": "size", "dir": "in", "shape": []}
    return [
        {"name": "fk", "doc": "World -> tool homogeneous transform (m).", "args": [q, arr("T", "out", 4, 4)]},
        {"name": "jacobian", "doc": "Geometric Jacobian of the tool origin in the world frame, task rows of "
         "[v; w] (m/rad and rad/rad; m/m for prismatic joints).", "args": [q, arr("J", "out", nt, nq)]},
        {"name": "inertia", "doc": "Joint-space inertia M(q), armature included (kg m^2, kg).",
         "args": [q, arr("M", "out", nq, nq)]},
        {"name": "gravity", "doc": "Gravity torque g(q) of M qdd + c + g = tau (N m, N).",
         "args": [q, arr("g", "out", nq)]},
        {"name": "coriolis", "doc": "Coriolis and centrifugal torque c = C(q, qd) qd (N m, N).",
         "args": [q, qd, arr("c", "out", nq)]},
        {"name": "forward_dynamics", "doc": "qdd = M^-1 (tau - c - g) by Cholesky; ERR_SINGULAR if M is singular.",
         "args": [q, qd, arr("tau", "in", nq), arr("qdd", "out", nq)]},
        {"name": "pose_error", "doc": "Task error, desired minus actual: position difference (m) and, for "
         "orientation rows, the rotation vector of R_des R^T (rad).", "args": [q, t_des, arr("xe", "out", nt)]},
        {"name": "joint_error", "doc": "Selected joint error theta_es: ORIGINAL = J^-1 S xe (eq. 4; J^+ S xe "
         "when J is not square), MIN_NORM = (S J)^+ xe (eq. 12), DAMPED = B^T (B B^T + lambda^2 I)^-1 W^T xe "
         "(B = W^T J, S = W W^T; lambda from the smallest singular value of B, see the top).",
         "args": [q, s, arr("xe", "in", nt), formulation, arr("theta_es", "out", nq)]},
        {"name": "hybrid_step", "doc": "Control law of Figure 2: tau = kp.theta_es + kv.thetad_es + "
         "J^T (I - S)(f_des + kf.(f_des - f)) + g(q), theta_es from pose_error(q, T_des), thetad_es the same "
         "map applied to -J qd.",
         "args": [q, qd, t_des, s, arr("f", "in", nt), arr("f_des", "in", nt), kp, kv,
                  arr("kf", "in", nt), formulation, arr("tau", "out", nq)]},
        {"name": "closed_loop", "doc": "State matrix of eq. 19 at the equilibrium q (qd = 0, T_des = fk(q), "
         "f = f_des = 0, kf = 0), state [q; qd]: the Jacobian of the closed-loop dynamics, from CasADi.",
         "args": [q, s, kp, kv, formulation, arr("A", "out", ns, ns)]},
        {"name": "eigvals", "doc": "All eigenvalues of a general real 2NQ x 2NQ matrix (balancing, Householder "
         "Hessenberg reduction, Francis double-shift QR); complex pairs conjugate and adjacent, +imag first.",
         "args": [arr("A", "in", ns, ns), arr("re", "out", ns), arr("im", "out", ns)]},
        {"name": "poles", "doc": "Closed-loop poles of eq. 19: the 2 r poles of the system reduced to the range "
         "of T (r = rank T) first, then the n_structural = 2 (NQ - r) structural zeros, exactly 0. margin is the "
         "largest real part of the other poles (< 0: locally stable; 0 if r = 0).",
         "args": [q, s, kp, kv, formulation, arr("re", "out", ns), arr("im", "out", ns),
                  ints("n_structural"), arr("margin", "out")]},
        {"name": "poles_batch", "doc": "poles() for n configurations q (n x NQ) with the same S and gains; "
         "status[i] per configuration, return value the first non-zero status.",
         "args": [count, arr("q", "in", "n", nq), s, kp, kv, formulation, arr("re", "out", "n", ns),
                  arr("im", "out", "n", ns), ints("n_structural", "n"), arr("margin", "out", "n"),
                  ints("status", "n")]},
        {"name": "sufficient_condition", "doc": "Extreme eigenvalues lo, hi of the symmetric part of T: eq. 13, "
         "0 <= theta_e' T theta_e <= theta_e' theta_e, holds for every theta_e iff lo >= 0 and hi <= 1.",
         "args": [q, s, formulation, arr("lo", "out"), arr("hi", "out")]},
        {"name": "sufficient_condition_batch", "doc": "sufficient_condition() for n configurations q (n x NQ).",
         "args": [count, arr("q", "in", "n", nq), s, formulation, arr("lo", "out", "n"), arr("hi", "out", "n"),
                  ints("status", "n")]},
        {"name": "saturate", "doc": "tau_out = tau_in clamped to [-EFFORT_LIMIT, EFFORT_LIMIT] per joint "
         "(joints without a limit pass through); n_clamped = how many were clamped. tau_out may be tau_in.",
         "args": [arr("tau_in", "in", nq), arr("tau_out", "out", nq), ints("n_clamped")]},
        {"name": "hold", "doc": "Safe hold tau = g(q) - kv.qd: gravity compensation and joint damping, the command "
         "when hybrid_step fails (needs only q and qd; fails only on NULL or non-finite input).",
         "args": [q, qd, kv, arr("tau", "out", nq)]},
        {"name": "null_space", "doc": "Posture and damping torque N^T (kr.(q_rest - q) - kn.qd) in the null space of "
         "the task Jacobian, N = I - J^+ J (J^+ with the RANK_RTOL cutoff), to add to tau; zero for a non-redundant "
         "arm away from singularities. Not part of closed_loop, poles or sufficient_condition.",
         "args": [q, qd, arr("q_rest", "in", nq), arr("kr", "in", nq), arr("kn", "in", nq), arr("tau", "out", nq)]},
        *_contact_api(q, s, kp, kv, formulation, arr, ints, nt, ns),
    ]


def _contact_api(q, s, kp, kv, formulation, arr, ints, nt: int, ns: int) -> list[dict]:
    """The closed loop in contact with a linear spring environment (header: "In contact")."""
    kf, ke = arr("kf", "in", nt), arr("Ke", "in", nt, nt)
    return [
        {"name": "closed_loop_contact", "doc": "State matrix of the closed loop in contact at the equilibrium q "
         "(qd = 0, T_des = fk(q), f = f_des with S f_des = 0), state [q; qd], the environment a spring "
         "f = f_des + Ke (x(q) - x(q_eq)): closed_loop's K plus Kc = -J^T (I + (I - S) diag(kf)) Ke J, "
         "from CasADi. f_des does not enter (see \"In contact\").",
         "args": [q, s, kp, kv, kf, ke, formulation, arr("A", "out", ns, ns)]},
        {"name": "poles_contact", "doc": "Poles of closed_loop_contact: the 2 r poles of the system reduced to the "
         "row space of [T; Ke J] (r its rank) first, then the n_structural = 2 (NQ - r) structural zeros, exactly "
         "0; margin as in poles() (< 0: locally stable in contact).",
         "args": [q, s, kp, kv, kf, ke, formulation, arr("re", "out", ns), arr("im", "out", ns),
                  ints("n_structural"), arr("margin", "out")]},
    ]


def manifest(arm: Arm, kernels: list[Kernel], real: str) -> dict:
    if real not in NUMERICS:
        raise ValueError(f"REAL={real!r} is not supported; supported: {', '.join(NUMERICS)}")
    return {
        "name": arm.name,
        "generator": f"hybridgen {__version__}",
        "arm_sha256": arm.sha256,
        "real": real,
        "convention": arm.convention,
        "nq": arm.nq,
        "nt": arm.nt,
        "task": list(arm.task),
        "task_indices": list(arm.task_indices),
        # Per joint: limits (rad or m), effort (N m or N) and velocity (rad/s or m/s); null if not given.
        "joints": [{"name": j.name, "type": j.type, "limits": list(j.limits) if j.limits else None,
                    "effort": j.effort, "velocity": j.velocity} for j in arm.joints],
        "numerics": NUMERICS[real],
        "damping": {"lambda_max": arm.damping.lambda_max, "threshold": arm.damping.threshold},
        "error_codes": [{"name": n, "value": v, "meaning": m} for n, v, m in ERROR_CODES],
        "functions": _api(arm.nq, arm.nt),
        "kernels": [{"name": k.c_name, "doc": k.doc, "instructions": k.n_operations} for k in kernels],
    }


def environment(folder: Path | None = None) -> jinja2.Environment:
    """The jinja2 settings of every template of the project (strict: an unknown name fails)."""
    return jinja2.Environment(loader=jinja2.FileSystemLoader(folder or template_dir()), undefined=jinja2.StrictUndefined,
                              keep_trailing_newline=True, trim_blocks=True, lstrip_blocks=True)


# The files of the C runtime (templates/runtime/) pasted into every <arm>.c after the kernels,
# in this order: each uses only what comes before it. runtime.h comes first, and sin_cos.c
# before the kernels when they call it.
RUNTIME_FILES = ("linalg.c", "svd.c", "maps.c", "pose.c", "cholesky.c", "eigen.c", "closed_loop.c", "api.c",
                 "contact.c")
_LOCAL_INCLUDE = re.compile(r'^#include "[^"]+"\n', re.M)


def runtime_text(name: str) -> str:
    """A runtime file as pasted: without its includes of the runtime's own headers (the pasted
    file has their text already)."""
    return re.sub(r"\n{3,}", "\n\n", _LOCAL_INCLUDE.sub("", template_dir("runtime", name).read_text()))


def _context(spec: dict, kernels: list[Kernel]) -> tuple[jinja2.Environment, dict]:
    env = environment()
    single = spec["real"] == "float"
    env.filters["lit"] = lambda value: literal(value, single)
    context = {"m": spec, "kernels": kernels, "P": spec["name"], "U": spec["name"].upper(),
               # The kit's default flags; Clang rejects GCC's -f(no-)tree-* flags.
               "optimization": CODEGEN_FLAGS, "clang_optimization": [f for f in CODEGEN_FLAGS if "tree-" not in f]}
    return env, context


def runtime_header(spec: dict) -> tuple[str, str]:
    """(<arm>.h, hg_config.h) of a manifest: what the runtime files need to compile on their own
    (tests/test_runtime.py builds them at sizes no bundled arm has)."""
    env, context = _context(spec, [])
    return (env.get_template("header.h.jinja").render(context),
            env.get_template("config.h.jinja").render(context))


def _source(env: jinja2.Environment, context: dict) -> str:
    uses_sin_cos = any("sin_cos(" in k.source for k in context["kernels"])
    pasted = ["runtime.h", *(["sin_cos.c"] if uses_sin_cos else []), *RUNTIME_FILES]
    config = _LOCAL_INCLUDE.sub("", env.get_template("config.h.jinja").render(context))
    return env.get_template("source.c.jinja").render(
        context, config=config, runtime={name: runtime_text(name) for name in pasted}, runtime_files=RUNTIME_FILES)


def render(spec: dict, kernels: list[Kernel]) -> dict[str, str]:
    """File name -> text of every generated source."""
    env, context = _context(spec, kernels)
    name = spec["name"]
    sources = {
        f"{name}.h": env.get_template("header.h.jinja").render(context),
        f"{name}.c": _source(env, context),
        "CMakeLists.txt": env.get_template("CMakeLists.txt.jinja").render(context),
        f"{name}.mk": env.get_template("library.mk.jinja").render(context),
        "hybridgen_arm.h": env.get_template("arm_alias.h.jinja").render(context),
    }
    # "files": what codegen writes into OUT, so that a later run replaces only these.
    owned = {**spec, "kind": "library", "files": sorted([*sources, library_file(name)])}
    return {**sources, "manifest.json": json.dumps(owned, indent=2, sort_keys=True) + "\n"}
