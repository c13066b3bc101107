"""`hybridgen bench` (make bench): timings of the generated C, against LAPACK, Eigen and
Pinocchio, its flop floor, and from Python. A program, not a test: nothing here asserts a time.
It lives apart from the library (top-level ``bench/``, installed as ``hybridgen.bench``); the
library does not import it, only the CLI's ``bench`` command does, on demand.

For every bundled arm and synthetic DH arms of 2 to 12 joints: codegen and compile time,
code size, and a C++ harness (bench/templates/harness.cpp.jinja) that reports the median and
99th percentile ns per call of the generated functions, of LAPACK ``dgeev`` and Eigen's
fixed-size ``EigenSolver`` on the same matrices, and of Pinocchio's Jacobian and hybrid step
on a model built from the same DH table (checked against ours first), plus this CPU's scalar
peak; the flops and libm calls of each function, counted exactly (count_operations). From
Python (Panda): the numpy reference, CasADi's own ``Function`` call and ``map``, one ctypes
call per configuration, and the batch entry point. Every ratio is taken from numbers
measured in the same run.
"""

from __future__ import annotations

import json
import platform
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
from importlib.resources import files
from pathlib import Path

import numpy as np

from hybridgen.arm import armfile
from hybridgen.base.resources import bundled_arm, bundled_arms
from hybridgen.evidence import reference
from hybridgen.evidence.verify import sample_q
from hybridgen.kit import build, codegen, footprint
from hybridgen.kit.emit import environment
from hybridgen.library.loader import load, read_manifest
from hybridgen.symbolic import kernels, model
from hybridgen.symbolic.printer import literal

# The harness templates ship inside this package (bench/templates/), found through it, never
# through the current folder.
TEMPLATES = Path(str(files(__name__))) / "templates"
SYNTHETIC_JOINTS = (2, 4, 6, 8, 10, 12)
HARNESS = {"repeats": 11, "calls": 10_000, "batch": 100, "sets": 64}
# The reach of issue 5: ns, times faster than the usual way, s, s.
TARGETS = {"hybrid_step_ns": 500.0, "speedup": 5.0, "sweep_s": 2.0, "build_s": 10.0}


def synthetic_arm(n: int) -> str:
    """A standard-DH chain of n revolute joints with alternating +-90 deg twists."""
    joints = "".join(
        f"  - {{type: revolute, a: 0.3, alpha: {'pi/2' if i % 2 == 0 else '-pi/2'}, d: 0.1, theta: 0, "
        "limits: [-pi, pi], mass: 1.0, com: [-0.15, 0, 0], inertia: [0.01, 0.02, 0.02, 0, 0, 0]}\n"
        for i in range(n)
    )
    return (
        f"name: synthetic_{n}\nconvention: standard\ngravity: [0, 0, -9.81]\n"
        f"task: [x, y, z, rx, ry, rz]\njoints:\n{joints}"
    )


class BenchError(RuntimeError):
    """A tool or library the benchmark needs is missing, or a harness failed its own checks."""


EIGEN_INCLUDE = Path("/usr/include/eigen3")
# Compile definitions of Pinocchio's CMake target pinocchio::pinocchio_default.
PINOCCHIO_DEFINES = [
    "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION",
    "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
    "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "-DBOOST_FUSION_INVOKE_MAX_ARITY=12",
]


def pinocchio_prefix() -> Path:
    """Where the ``pin`` wheel put Pinocchio's headers and libpinocchio_default.so."""
    prefix = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix"
    if not (prefix / "include" / "pinocchio").is_dir() or not list(
        (prefix / "lib").glob("libpinocchio_default.so*")
    ):
        raise BenchError(
            f"Pinocchio's C++ API not found under {prefix}: pip install '.[bench]' (make bench does)"
        )
    return prefix


def preflight() -> Path:
    """Check every tool the harness needs, before the first arm; returns Pinocchio's prefix."""
    missing = [tool for tool in ("gcc", "g++") if shutil.which(tool) is None]
    if not (EIGEN_INCLUDE / "Eigen" / "Dense").is_file():
        missing.append("libeigen3-dev")
    if not any(
        Path(d).glob("liblapack.so") for d in ("/usr/lib", f"/usr/lib/{platform.machine()}-linux-gnu")
    ):
        missing.append("liblapack-dev")
    if missing:
        raise BenchError(
            f"make bench needs {', '.join(missing)}: sudo apt-get install g++ liblapack-dev libeigen3-dev"
        )
    return pinocchio_prefix()


def _row_major(matrix) -> list[str]:
    return [literal(float(v)) for v in np.asarray(matrix).ravel()]


def pinocchio_chain(arm: armfile.Arm) -> dict:
    """The DH chain as a Pinocchio model, joint by joint (rendered into the harness).

    Standard DH, Rz(theta + q) Tz(d) Tx(a) Rx(alpha) = [Rz(theta) Tz(d)] Rz(q) [Tx(a) Rx(alpha)]
    (Rz and Tz commute): the joint placement is the previous link's rest [Tx(a) Rx(alpha)]
    (the base for the first) times Rz(theta) Tz(d), the body sits at the link's rest. Modified
    DH, Rx(alpha) Tx(a) Rz(theta + q) Tz(d): the whole fixed part is the joint placement, the
    body sits at the joint. Prismatic joints likewise, with Tz(q) for Rz(q).
    """
    rest = reference.fixed_transform(arm.base)
    joints = []
    for j in arm.joints:
        a, alpha, d, theta = j.dh  # the bench's arms are DH tables
        if arm.convention == "standard":
            fixed = reference.dh_transform("standard", 0.0, 0.0, d, theta)
            body = reference.dh_transform("standard", a, alpha, 0.0, 0.0)
        else:
            fixed, body = reference.dh_transform("modified", a, alpha, d, theta), np.eye(4)
        joints.append(
            {
                "type": "RZ" if j.revolute else "PZ",
                "placement": _row_major(rest @ fixed),
                "body": _row_major(body),
                "mass": literal(j.mass),
                "com": [literal(c) for c in j.com],
                "inertia": _row_major(j.inertia_matrix()),
            }
        )
        rest = body
    return {
        "joints": joints,
        "tool": _row_major(rest @ reference.fixed_transform(arm.tool)),
        "gravity": [literal(g) for g in arm.gravity],
    }


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def generate_timed(arm_path: Path, out: Path) -> dict:
    """Codegen (symbolic model, kernels, rendering) and compile times, measured separately."""
    arm = armfile.load(arm_path)
    start = time.perf_counter()
    printed = kernels.build(model.build(arm), arm.task_indices, arm.name, "double")
    symbolic = time.perf_counter() - start
    start = time.perf_counter()
    folder = codegen.codegen(arm_path, out)
    whole = time.perf_counter() - start
    start = time.perf_counter()
    build.compile_library(folder, arm.name)
    compile_s = time.perf_counter() - start
    return {
        "arm": arm.name,
        "nq": arm.nq,
        "symbolic_s": symbolic,
        "codegen_and_compile_s": whole,
        "compile_s": compile_s,
        "source_lines": (folder / f"{arm.name}.c").read_text().count("\n"),
        "code_bytes": footprint.read_report(folder)["code_bytes"],
        "instructions": sum(k.n_operations for k in printed),
        "folder": str(folder),
    }


def _render(template: str, spec: dict, **extra) -> str:
    name = spec["name"]
    return (
        environment(TEMPLATES)
        .get_template(template)
        .render(m=spec, P=name, U=name.upper(), **HARNESS, **extra)
    )


def run_harness(
    folder: Path, arm: armfile.Arm, pinocchio: Path, progress=print
) -> dict[str, tuple[float, float]]:
    """Compile and run the C++ harness, one progress line per case; name -> (median, p99) ns
    per call, plus scalar_peak_flops_per_ns and the Pinocchio agreement checks as
    check_* -> (worst error, tolerance)."""
    spec = read_manifest(folder)
    name = spec["name"]
    with tempfile.TemporaryDirectory() as tmp:
        cpp, lib, exe = Path(tmp) / "harness.cpp", Path(tmp) / "lib.o", Path(tmp) / "harness"
        cpp.write_text(_render("harness.cpp.jinja", spec, pin=pinocchio_chain(arm)))
        subprocess.run(
            ["gcc", "-std=c99", *build.CODEGEN_FLAGS, "-c", str(folder / f"{name}.c"), "-o", str(lib)],
            check=True,
        )
        subprocess.run(
            [
                "g++",
                "-std=c++17",
                "-O2",
                "-DNDEBUG",
                *PINOCCHIO_DEFINES,
                f"-I{pinocchio / 'include'}",
                f"-I{EIGEN_INCLUDE}",
                f"-I{folder}",
                str(cpp),
                str(lib),
                f"-L{pinocchio / 'lib'}",
                "-lpinocchio_default",
                f"-Wl,-rpath,{pinocchio / 'lib'}",
                "-llapack",
                "-lm",
                "-o",
                str(exe),
            ],
            check=True,
        )
        results = {}
        with subprocess.Popen([str(exe)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) as run:
            for line in run.stdout:
                case, first, second = line.split()
                results[case] = (float(first), float(second))
                progress(f"[bench] {name}: {case} {first} ({second})")
            error = run.stderr.read()
        if run.returncode != 0:
            raise BenchError(f"{name}: benchmark harness failed ({run.returncode}): {error.strip()}")
    return results


COUNTS = ("flops", "sqrt", "sin", "cos", "atan2", "hypot", "fabs")


def count_operations(folder: Path) -> dict[str, dict[str, float]]:
    """Floating-point operations and libm calls per call of each timed library function, on
    the harness's inputs: the generated C compiled as C++ with a counting real type."""
    spec = read_manifest(folder)
    name = spec["name"]
    header = (folder / f"{name}.h").read_text()
    typedef = f"typedef double {name}_real;"
    if header.count(typedef) != 1:
        raise BenchError(f"{name}.h: expected one '{typedef}' (a double-precision library)")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        # Both next to each other: the source includes its header from its own folder.
        (tmp / f"{name}.h").write_text(header.replace(typedef, f"typedef hybridgen_counted {name}_real;"))
        (tmp / f"{name}.c").write_text((folder / f"{name}.c").read_text())
        (tmp / "counted.hpp").write_text((TEMPLATES / "counted.hpp").read_text())
        (tmp / "count.cpp").write_text(_render("count.cpp.jinja", spec))
        exe = tmp / "count"
        subprocess.run(
            [
                "g++",
                "-std=c++17",
                "-O1",
                f"-I{tmp}",
                "-include",
                "counted.hpp",
                "-x",
                "c++",
                str(tmp / f"{name}.c"),
                str(tmp / "count.cpp"),
                "-o",
                str(exe),
            ],
            check=True,
        )
        out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    return {
        fields[0]: dict(zip(COUNTS, map(float, fields[1:]))) for fields in map(str.split, out.splitlines())
    }


def python_level(folder: Path, arm: armfile.Arm, n: int = 2000, batch: int = 100_000) -> dict:
    """Per-call time from Python of the numpy reference, CasADi's Function and ctypes, and the
    throughput of the batch entry point against a Python loop of single calls."""
    import casadi as ca

    lib = load(folder)
    rng = np.random.default_rng(0)
    qs = sample_q(arm, rng, n)
    m = model.build(arm)
    jac = ca.Function("J", [m.q], [m.jacobian])

    def per_call(fn):
        start = time.perf_counter()
        for q in qs:
            fn(q)
        return (time.perf_counter() - start) / n * 1e9

    S, kp, kv = np.diag([0.0] + [1.0] * (arm.nt - 1)), np.full(arm.nq, 400.0), np.full(arm.nq, 40.0)
    many = sample_q(arm, rng, batch)
    start = time.perf_counter()
    lib.poles_batch(many, S, kp, kv, "min_norm")
    batch_ns = (time.perf_counter() - start) / batch * 1e9
    jac_map = jac.map(n)
    start = time.perf_counter()
    jac_map(qs.T)
    casadi_map_ns = (time.perf_counter() - start) / n * 1e9
    return {
        "jacobian_numpy_reference_ns": per_call(lambda q: reference.jacobian(arm, q)),
        "jacobian_casadi_function_ns": per_call(lambda q: jac(q)),
        "jacobian_casadi_map_ns": casadi_map_ns,
        "jacobian_ctypes_ns": per_call(lib.jacobian),
        "poles_ctypes_loop_ns": per_call(lambda q: lib.poles(q, S, kp, kv, "min_norm")),
        "poles_batch_ns": batch_ns,
        "batch_size": batch,
    }


def run(out: Path, progress=print) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    arms_dir = out / "arms"
    arms_dir.mkdir(exist_ok=True)
    paths = bundled_arms()
    for n in SYNTHETIC_JOINTS:
        path = arms_dir / f"synthetic_{n}.yaml"
        path.write_text(synthetic_arm(n))
        paths.append(path)
    pinocchio = preflight()
    rows = []
    for path in paths:
        row = generate_timed(path, out / "generated" / path.stem)
        progress(
            f"[bench] {row['arm']} ({row['nq']} joints): codegen + compile "
            f"{row['codegen_and_compile_s']:.1f} s, "
            f"{row['code_bytes']} bytes of code"
        )
        row["timings"] = run_harness(Path(row["folder"]), armfile.load(path), pinocchio, progress)
        row["counts"] = count_operations(Path(row["folder"]))
        rows.append(row)
    panda = next(r for r in rows if r["arm"] == "panda")
    python = python_level(Path(panda["folder"]), armfile.load(bundled_arm("panda")))
    progress(f"[bench] python (panda): {json.dumps({k: round(v) for k, v in python.items()})}")
    result = {
        "cpu": cpu_name(),
        "python": sys.version.split()[0],
        "harness": HARNESS,
        "rows": rows,
        "python_level": python,
    }
    (out / "results.json").write_text(json.dumps(result, indent=2) + "\n")
    (out / "results.md").write_text(markdown(result))
    plot(result, out / "bench.png")
    return result


FUNCTIONS = (
    "fk",
    "jacobian",
    "inertia",
    "gravity",
    "joint_error_original",
    "joint_error_min_norm",
    "hybrid_step",
    "closed_loop",
    "eigvals",
    "poles",
)


def floor_ns(row: dict, function: str) -> float:
    """Time of the function's counted flops at the measured scalar peak (libm calls excluded)."""
    return row["counts"][function]["flops"] / row["timings"]["scalar_peak_flops_per_ns"][0]


def _verdict(value: float, target: float, better_high: bool) -> str:
    met = value >= target if better_high else value <= target
    return "met" if met else f"NOT met, {(target / value if better_high else value / target):.2f}x short"


def markdown(result: dict) -> str:
    rows = result["rows"]
    by_arm = {r["arm"]: r for r in rows}
    panda = by_arm["panda"]
    peak = panda["timings"]["scalar_peak_flops_per_ns"][0]
    lines = [
        f"CPU: {result['cpu']}; one run, medians (p99) in ns per call, {HARNESS['repeats']} repeats of "
        f"{HARNESS['calls']} calls on {HARNESS['sets']} input sets. Rerun: `make bench`.",
        "",
        "### Generated C",
        "",
        "| arm | joints | " + " | ".join(FUNCTIONS) + " |",
        "|---|---|" + "---|" * len(FUNCTIONS),
    ]
    for r in rows:
        t = r["timings"]
        lines.append(
            f"| {r['arm']} | {r['nq']} | "
            + " | ".join(f"{t[f][0]:.0f} ({t[f][1]:.0f})" for f in FUNCTIONS)
            + " |"
        )
    lines += [
        "",
        "### Against the usual way (same run, same inputs; ratio = their time / ours)",
        "",
        "Pinocchio: `computeJointJacobians` (forward kinematics included) + `updateFramePlacement` + "
        "`getFrameJacobian(LOCAL_WORLD_ALIGNED)` of the tool frame; its hybrid step adds `rnea(q, 0, 0)`, "
        "`log3`, Eigen's `CompleteOrthogonalDecomposition` of S J and the same control law. Its model is "
        "built "
        "from the DH table joint by joint and checked against ours before timing (worst relative "
        "difference shown; tolerance 1e-10, times cond(S J) for the step).",
        "",
        "| arm | jacobian | Pinocchio | ratio | hybrid_step | Pinocchio | ratio | check J / step | eigvals | "
        "dgeev | ratio | Eigen | ratio |",
        "|---|" + "---|" * 12,
    ]
    for r in rows:
        t = r["timings"]
        lines.append(
            f"| {r['arm']} | {t['jacobian'][0]:.0f} | {t['pinocchio_jacobian'][0]:.0f} | "
            f"{t['pinocchio_jacobian'][0] / t['jacobian'][0]:.1f}x | {t['hybrid_step'][0]:.0f} | "
            f"{t['pinocchio_hybrid_step'][0]:.0f} | "
            f"{t['pinocchio_hybrid_step'][0] / t['hybrid_step'][0]:.1f}x | "
            f"{t['check_pinocchio_jacobian'][0]:.1e} / {t['check_pinocchio_hybrid_step'][0]:.1e} | "
            f"{t['eigvals'][0]:.0f} | {t['lapack_dgeev'][0]:.0f} | "
            f"{t['lapack_dgeev'][0] / t['eigvals'][0]:.2f}x | "
            f"{t['eigen_eigensolver'][0]:.0f} | {t['eigen_eigensolver'][0] / t['eigvals'][0]:.2f}x |"
        )
    lines += [
        "",
        f"### The floor (scalar peak measured by each arm's harness in this run; Panda's: {peak:.2f} "
        "flops/ns)",
        "",
        "Flops (+ - * /) and libm calls per call, counted by compiling the generated C as C++ with a "
        "counting real type and calling it on the same inputs (iterative routines: mean over the sets). "
        "Floor = flops / peak, libm calls excluded; ratio = median time / floor.",
        "",
        "| arm | function | flops | sqrt | sin + cos | atan2 + hypot | median ns | floor ns | ratio |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if r["arm"].startswith("synthetic_") and r["nq"] not in (2, 12):
            continue
        for f in FUNCTIONS:
            c, t = r["counts"][f], r["timings"][f][0]
            floor = floor_ns(r, f)
            lines.append(
                f"| {r['arm']} | {f} | {c['flops']:.0f} | {c['sqrt']:.1f} | {c['sin'] + c['cos']:.0f} | "
                f"{c['atan2'] + c['hypot']:.1f} | {t:.0f} | {floor:.0f} | "
                f"{t / floor if floor else float('nan'):.1f} |"
            )
    lines += [
        "",
        "### Generator cost",
        "",
        "| arm | joints | kernel instructions | C lines | code (bytes) | symbolic (s) | codegen + compile "
        "(s) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['arm']} | {r['nq']} | {r['instructions']} | {r['source_lines']} | {r['code_bytes']} | "
            f"{r['symbolic_s']:.2f} | {r['codegen_and_compile_s']:.1f} |"
        )
    p = result["python_level"]
    lines += [
        "",
        "### From Python (Panda), ns per configuration",
        "",
        "| numpy reference J | CasADi Function J | CasADi map J | ctypes J | ctypes poles, loop | "
        "poles_batch "
        "| batch vs loop |",
        "|---|---|---|---|---|---|---|",
        f"| {p['jacobian_numpy_reference_ns']:.0f} | {p['jacobian_casadi_function_ns']:.0f} | "
        f"{p['jacobian_casadi_map_ns']:.0f} | {p['jacobian_ctypes_ns']:.0f} | "
        f"{p['poles_ctypes_loop_ns']:.0f} | "
        f"{p['poles_batch_ns']:.0f} | {p['poles_ctypes_loop_ns'] / p['poles_batch_ns']:.1f}x |",
    ]
    step, step_pin = panda["timings"]["hybrid_step"][0], panda["timings"]["pinocchio_hybrid_step"][0]
    eig_ratios = {
        r["arm"]: min(r["timings"]["lapack_dgeev"][0], r["timings"]["eigen_eigensolver"][0])
        / r["timings"]["eigvals"][0]
        for r in rows
    }
    worst_arm = min(eig_ratios, key=eig_ratios.get)
    worst = by_arm[worst_arm]
    needed = (
        min(worst["timings"]["lapack_dgeev"][0], worst["timings"]["eigen_eigensolver"][0])
        / TARGETS["speedup"]
    )
    sweep_s = p["poles_batch_ns"] * 1e5 / 1e9
    build_s = panda["codegen_and_compile_s"]
    lines += [
        "",
        "### Targets (issue 5)",
        "",
        f"- `hybrid_step`, 7 joints, <= {TARGETS['hybrid_step_ns']:.0f} ns: {step:.0f} ns "
        f"({_verdict(step, TARGETS['hybrid_step_ns'], False)}); floor {floor_ns(panda, 'hybrid_step'):.0f} "
        "ns.",
        f"- `hybrid_step` >= 5x faster than the Pinocchio pipeline: {step_pin / step:.1f}x "
        f"({_verdict(step_pin / step, TARGETS['speedup'], True)}).",
        "- `eigvals` >= 5x faster than both dgeev and Eigen at every size: worst "
        f"{eig_ratios[worst_arm]:.2f}x "
        f"({worst_arm}, {2 * worst['nq']}x{2 * worst['nq']}; "
        f"{_verdict(eig_ratios[worst_arm], TARGETS['speedup'], True)}). "
        f"Its floor there is {floor_ns(worst, 'eigvals'):.0f} ns against the {needed:.0f} ns needed"
        + (
            ": this algorithm's flops alone, at scalar peak, cannot reach 5x."
            if floor_ns(worst, "eigvals") > needed
            else "."
        ),
        f"- 10^5-configuration `poles_batch` sweep of the 7-joint arm <= 2 s on one core: {sweep_s:.2f} s "
        f"({_verdict(sweep_s, TARGETS['sweep_s'], False)}).",
        f"- codegen + compile of a 7-joint arm <= 10 s: {build_s:.1f} s "
        f"({_verdict(build_s, TARGETS['build_s'], False)}).",
    ]
    return "\n".join(lines) + "\n"


def plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = sorted((r for r in result["rows"] if r["arm"].startswith("synthetic_")), key=lambda r: r["nq"])
    joints = [r["nq"] for r in rows]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for f in ("fk", "jacobian", "inertia", "hybrid_step", "closed_loop", "eigvals", "poles"):
        axes[0].semilogy(joints, [r["timings"][f][0] for r in rows], "o-", label=f)
    for f in ("lapack_dgeev", "eigen_eigensolver", "pinocchio_hybrid_step"):
        axes[0].semilogy(joints, [r["timings"][f][0] for r in rows], "s--", label=f)
    axes[0].semilogy(
        joints, [floor_ns(r, "hybrid_step") for r in rows], "k:", label="hybrid_step floor (flops/peak)"
    )
    axes[0].set(xlabel="joints", ylabel="median ns per call", title="Generated C (synthetic DH arms)")
    axes[0].legend(fontsize=7)
    axes[1].plot(joints, [r["codegen_and_compile_s"] for r in rows], "o-", label="codegen + compile (s)")
    axes[1].set(xlabel="joints", ylabel="s", title="Generator cost")
    axes[1].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
