"""`hybridgen bench` (make bench): timings of the generated C, against LAPACK and Eigen, and
from Python. A program, not a test: nothing here asserts a time.

For every bundled arm and synthetic DH arms of 2 to 12 joints: codegen and compile time,
code size, and a C++ harness (templates/bench/harness.cpp.jinja) that reports the median and
99th percentile ns per call of the generated functions and of LAPACK ``dgeev`` and Eigen's
fixed-size ``EigenSolver`` on the same matrices. From Python (Panda): the numpy reference,
CasADi's own ``Function`` call, one ctypes call per configuration, and the batch entry point.
Every ratio is taken from numbers measured in the same run.
"""
from __future__ import annotations

import json
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from . import armfile, build, codegen, kernels, model, reference
from .emit import environment, read_manifest
from .loader import load

TEMPLATES = Path(__file__).resolve().parent.parent / "templates" / "bench"
SYNTHETIC_JOINTS = (2, 4, 6, 8, 10, 12)
HARNESS = {"repeats": 11, "calls": 10_000, "batch": 100, "sets": 64}
TARGETS = {"hybrid_step_ns": 500.0, "eigvals_speedup": 5.0}


def synthetic_arm(n: int) -> str:
    """A standard-DH chain of n revolute joints with alternating +-90 deg twists."""
    joints = "".join(
        f"  - {{type: revolute, a: 0.3, alpha: {'pi/2' if i % 2 == 0 else '-pi/2'}, d: 0.1, theta: 0, "
        "limits: [-pi, pi], mass: 1.0, com: [-0.15, 0, 0], inertia: [0.01, 0.02, 0.02, 0, 0, 0]}\n"
        for i in range(n))
    return (f"name: synthetic_{n}\nconvention: standard\ngravity: [0, 0, -9.81]\n"
            f"task: [x, y, z, rx, ry, rz]\njoints:\n{joints}")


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
    return {"arm": arm.name, "nq": arm.nq, "symbolic_s": symbolic, "codegen_and_compile_s": whole,
            "compile_s": compile_s, "source_lines": (folder / f"{arm.name}.c").read_text().count("\n"),
            "code_bytes": read_manifest(folder)["footprint"]["code_bytes"],
            "instructions": sum(k.n_operations for k in printed), "folder": str(folder)}


def run_harness(folder: Path) -> dict[str, tuple[float, float]]:
    spec = read_manifest(folder)
    name = spec["name"]
    source = environment(TEMPLATES).get_template("harness.cpp.jinja").render(m=spec, P=name, U=name.upper(), **HARNESS)
    with tempfile.TemporaryDirectory() as tmp:
        cpp, lib, exe = Path(tmp) / "harness.cpp", Path(tmp) / "lib.o", Path(tmp) / "harness"
        cpp.write_text(source)
        subprocess.run(["gcc", "-std=c99", *build.CODEGEN_FLAGS, "-c", str(folder / f"{name}.c"), "-o", str(lib)],
                       check=True)
        subprocess.run(["g++", "-std=c++17", "-O2", "-DNDEBUG", "-I/usr/include/eigen3", f"-I{folder}", str(cpp),
                        str(lib), "-llapack", "-lm", "-o", str(exe)], check=True)
        out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    return {line.split()[0]: (float(line.split()[1]), float(line.split()[2])) for line in out.splitlines()}


def python_level(folder: Path, arm: armfile.Arm, n: int = 2000, batch: int = 100_000) -> dict:
    """Per-call time from Python of the numpy reference, CasADi's Function and ctypes, and the
    throughput of the batch entry point against a Python loop of single calls."""
    import casadi as ca

    lib = load(folder)
    rng = np.random.default_rng(0)
    qs = np.array([[rng.uniform(*(j.limits or (-np.pi, np.pi))) for j in arm.joints] for _ in range(n)])
    m = model.build(arm)
    jac = ca.Function("J", [m.q], [m.jacobian])

    def per_call(fn):
        start = time.perf_counter()
        for q in qs:
            fn(q)
        return (time.perf_counter() - start) / n * 1e9

    S, kp, kv = np.diag([0.0] + [1.0] * (arm.nt - 1)), np.full(arm.nq, 400.0), np.full(arm.nq, 40.0)
    many = np.array([[rng.uniform(*(j.limits or (-np.pi, np.pi))) for j in arm.joints] for _ in range(batch)])
    start = time.perf_counter()
    lib.poles_batch(many, S, kp, kv, "min_norm")
    batch_ns = (time.perf_counter() - start) / batch * 1e9
    jac_map = jac.map(n)
    start = time.perf_counter()
    jac_map(qs.T)
    casadi_map_ns = (time.perf_counter() - start) / n * 1e9
    return {"jacobian_numpy_reference_ns": per_call(lambda q: reference.jacobian(arm, q)),
            "jacobian_casadi_function_ns": per_call(lambda q: jac(q)),
            "jacobian_casadi_map_ns": casadi_map_ns,
            "jacobian_ctypes_ns": per_call(lib.jacobian),
            "poles_ctypes_loop_ns": per_call(lambda q: lib.poles(q, S, kp, kv, "min_norm")),
            "poles_batch_ns": batch_ns, "batch_size": batch}


def run(out: Path, progress=print) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    arms_dir = out / "arms"
    arms_dir.mkdir(exist_ok=True)
    paths = sorted(Path("arms").glob("*.yaml"))
    for n in SYNTHETIC_JOINTS:
        path = arms_dir / f"synthetic_{n}.yaml"
        path.write_text(synthetic_arm(n))
        paths.append(path)
    rows = []
    for path in paths:
        row = generate_timed(path, out / "generated" / path.stem)
        row["timings"] = run_harness(Path(row["folder"]))
        rows.append(row)
        t = row["timings"]
        progress(f"[bench] {row['arm']} ({row['nq']} joints): hybrid_step {t['hybrid_step'][0]:.0f} ns, eigvals "
                 f"{t['eigvals'][0]:.0f} ns (dgeev {t['lapack_dgeev'][0]:.0f}, Eigen {t['eigen_eigensolver'][0]:.0f}), "
                 f"codegen+compile {row['codegen_and_compile_s']:.1f} s")
    panda = next(r for r in rows if r["arm"] == "panda")
    python = python_level(Path(panda["folder"]), armfile.load("arms/panda.yaml"))
    progress(f"[bench] python (panda): {json.dumps({k: round(v) for k, v in python.items()})}")
    result = {"cpu": cpu_name(), "python": sys.version.split()[0], "harness": HARNESS, "rows": rows,
              "python_level": python}
    (out / "results.json").write_text(json.dumps(result, indent=2) + "\n")
    (out / "results.md").write_text(markdown(result))
    plot(result, out / "bench.png")
    return result


FUNCTIONS = ("fk", "jacobian", "inertia", "gravity", "joint_error_original", "joint_error_min_norm", "hybrid_step",
             "closed_loop", "eigvals", "poles")


def markdown(result: dict) -> str:
    lines = [f"CPU: {result['cpu']}; medians (p99) in ns per call, {HARNESS['repeats']} repeats of "
             f"{HARNESS['calls']} calls.", "",
             "| arm | joints | " + " | ".join(FUNCTIONS) + " | dgeev | Eigen | eigvals vs dgeev | eigvals vs Eigen |",
             "|---|---|" + "---|" * (len(FUNCTIONS) + 4)]
    for r in result["rows"]:
        t = r["timings"]
        cells = [f"{t[f][0]:.0f} ({t[f][1]:.0f})" for f in FUNCTIONS]
        lines.append(f"| {r['arm']} | {r['nq']} | " + " | ".join(cells)
                     + f" | {t['lapack_dgeev'][0]:.0f} | {t['eigen_eigensolver'][0]:.0f} | "
                     f"{t['lapack_dgeev'][0] / t['eigvals'][0]:.2f}x | {t['eigen_eigensolver'][0] / t['eigvals'][0]:.2f}x |")
    lines += ["", "| arm | joints | kernel instructions | C lines | code (bytes) | symbolic (s) | codegen + compile (s) |",
              "|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        lines.append(f"| {r['arm']} | {r['nq']} | {r['instructions']} | {r['source_lines']} | {r['code_bytes']} | "
                     f"{r['symbolic_s']:.2f} | {r['codegen_and_compile_s']:.1f} |")
    p = result["python_level"]
    lines += ["", "From Python (Panda), ns per configuration:", "",
              "| numpy reference J | CasADi Function J | CasADi map J | ctypes J | ctypes poles, loop | poles_batch |",
              "|---|---|---|---|---|---|",
              f"| {p['jacobian_numpy_reference_ns']:.0f} | {p['jacobian_casadi_function_ns']:.0f} | "
              f"{p['jacobian_casadi_map_ns']:.0f} | {p['jacobian_ctypes_ns']:.0f} | {p['poles_ctypes_loop_ns']:.0f} | "
              f"{p['poles_batch_ns']:.0f} |"]
    panda = next(r for r in result["rows"] if r["arm"] == "panda")["timings"]
    speedups = [min(r["timings"]["lapack_dgeev"][0], r["timings"]["eigen_eigensolver"][0]) / r["timings"]["eigvals"][0]
                for r in result["rows"]]
    sweep_s = p["poles_batch_ns"] * 1e5 / 1e9
    lines += ["", "Targets (issue 5):", "",
              f"- hybrid_step, 7 joints, <= {TARGETS['hybrid_step_ns']:.0f} ns: {panda['hybrid_step'][0]:.0f} ns "
              f"({'met' if panda['hybrid_step'][0] <= TARGETS['hybrid_step_ns'] else 'NOT met, ' + format(panda['hybrid_step'][0] / TARGETS['hybrid_step_ns'], '.1f') + 'x over'})",
              f"- eigvals >= 5x faster than dgeev and Eigen at every size: worst {min(speedups):.2f}x "
              f"({'met' if min(speedups) >= TARGETS['eigvals_speedup'] else 'NOT met'})",
              f"- 10^5-configuration pole sweep of the 7-joint arm <= 2 s on one core: {sweep_s:.2f} s "
              f"({'met' if sweep_s <= 2 else 'NOT met'})",
              f"- codegen + compile of a 7-joint arm <= 10 s: "
              f"{next(r for r in result['rows'] if r['arm'] == 'panda')['codegen_and_compile_s']:.1f} s",
              "- against Pinocchio, and the floating-point floor: not measured yet."]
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
    for f in ("lapack_dgeev", "eigen_eigensolver"):
        axes[0].semilogy(joints, [r["timings"][f][0] for r in rows], "s--", label=f)
    axes[0].set(xlabel="joints", ylabel="median ns per call", title="Generated C (synthetic DH arms)")
    axes[0].legend(fontsize=7)
    axes[1].plot(joints, [r["codegen_and_compile_s"] for r in rows], "o-", label="codegen + compile (s)")
    axes[1].set(xlabel="joints", ylabel="s", title="Generator cost")
    axes[1].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
