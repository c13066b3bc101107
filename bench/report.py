"""The report: results.md against the targets, and bench.png."""

from __future__ import annotations

from pathlib import Path

from .control import POLES, SAMPLED, SAMPLED_CASES, SWEEP
from .harness import HARNESS

# The reach of issue 5: ns, times faster than the usual way, s, s.
TARGETS = {"hybrid_step_ns": 500.0, "speedup": 5.0, "sweep_s": 2.0, "build_s": 10.0}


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
    lines += ["", control_markdown(result).rstrip("\n")]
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
    sweeps = _sweeps(panda)
    if sweeps:
        per = SWEEP["configurations"] / result.get("sweep", SWEEP["configurations"])
        worst = max(sweeps, key=lambda c: c[3])
        lines.append(
            f"- (issue 21) 10^5-configuration `poles_sampled_batch` sweep of the Panda <= "
            f"{SWEEP['goal_s']:.0f} s on one core: worst {worst[3] * per:.1f} s of CPU time "
            f"({worst[1] * per:.1f} s wall-clock; {worst[0]['label']}; "
            f"{_verdict(worst[3] * per, SWEEP['goal_s'], False)})."
        )
    return "\n".join(lines) + "\n"


def _sweeps(row: dict) -> list[tuple]:
    """The sweep cases run on ``row``: (case, total s, chunks x median chunk s) in wall-clock
    time, then the same two in CPU time."""
    c = row.get("control", {})
    return [
        (case, *c[f"sweep_{case['label']}"], *c[f"sweep_{case['label']}_cpu"])
        for case in SAMPLED_CASES
        if f"sweep_{case['label']}" in c
    ]


def _poles_cell(c: dict, label: str) -> str:
    """poles_sampled's median in µs, and how many configurations failed if any did."""
    failed, of = c.get(f"poles_sampled_{label}_failed", (0, 0))
    return f"{c['poles_sampled_' + label][0] / 1e3:.1f}" + (
        f" ({failed:.0f}/{of:.0f} failed)" if failed else ""
    )


def control_markdown(result: dict, standalone: bool = False) -> str:
    """The DAMPED, controller and sampled-data rows (bench/control.py), with their ratios."""
    rows = [r for r in result["rows"] if "control" in r]
    lines = []
    if standalone:
        lines += [
            f"CPU: {result['cpu']}; one run, medians (p99) in ns per call. Rerun: "
            "`hybridgen bench --only control [ARM ...]`.",
            "",
        ]
    lines += [
        "### Controller, DAMPED and sampled-data functions (same run, ratios within it)",
        "",
        f"Steps: {HARNESS['repeats']} repeats of {HARNESS['calls']} calls in batches of {HARNESS['batch']}, "
        "cycling through the 8 cost cases of `make firmware-check` (0/1 diagonal S, MIN_NORM); "
        "controller_step with its remedies off and on (firmware's CONTROLLER_EXTRAS, 1 ms), each "
        "timed tick a seeded one; ratio = its median / hybrid_step's on the same cases. DAMPED: "
        "cost cases whose selected rows' smallest singular value is above or below the damping "
        "threshold, beside MIN_NORM on the same cases (ratio DAMPED / MIN_NORM; 'same bits': cases "
        "where DAMPED's torque is MIN_NORM's bit for bit, i.e. the QR bound proved the fast path).",
        "",
        "| arm | hybrid_step | controller_step | ratio | extras on | ratio | MIN_NORM above | DAMPED above "
        "| ratio | same bits | MIN_NORM below | DAMPED below | ratio |",
        "|---|" + "---|" * 12,
    ]
    for r in rows:
        c = r["control"]
        step = c["hybrid_step"][0]
        cells = [
            f"{step:.0f}",
            f"{c['controller_step'][0]:.0f}",
            f"{c['controller_step'][0] / step:.2f}x",
            f"{c['controller_step_extras'][0]:.0f}",
            f"{c['controller_step_extras'][0] / step:.2f}x",
        ]
        for side in ("above", "below"):
            if f"hybrid_step_damped@{side}" not in c:
                cells += ["", "", ""] + ([""] if side == "above" else [])
                continue
            ours, damped = c[f"hybrid_step@{side}"][0], c[f"hybrid_step_damped@{side}"][0]
            cells += [f"{ours:.0f}", f"{damped:.0f}", f"{damped / ours:.2f}x"]
            if side == "above":
                same = c["damped_equals_min_norm@above"]
                cells.append(f"{same[0]:.0f}/{same[1]:.0f}")
        lines.append(f"| {r['arm']} | " + " | ".join(cells) + " |")
    lines += [
        "",
        f"poles_sampled, one call ({HARNESS['repeats']} repeats of {POLES['pole_calls']} calls in batches of "
        f"{POLES['pole_batch']} on {HARNESS['sets']} configurations within the joint limits): µs per call at "
        f"{1 / SAMPLED['period']:.0f} Hz, a wall of stiffness k normal to the first task row, that row "
        f"force-controlled (f_des {SAMPLED['f_des']:g} N), kp {SAMPLED['kp']:g}, kv {SAMPLED['kv']:g}, "
        f"kf {SAMPLED['kf']:g}, MIN_NORM, remedies off.",
        "",
        "| arm | " + " | ".join(f"delay {c['delay']}, k {c['k']}" for c in SAMPLED_CASES) + " |",
        "|---|" + "---|" * len(SAMPLED_CASES),
    ]
    for r in rows:
        c = r["control"]
        lines.append(
            f"| {r['arm']} | " + " | ".join(_poles_cell(c, case["label"]) for case in SAMPLED_CASES) + " |"
        )
    for r in rows:
        sweeps = _sweeps(r)
        if not sweeps:
            continue
        c = r["control"]
        n = result.get("sweep", SWEEP["configurations"])
        per = SWEEP["configurations"] / n  # the goal is for SWEEP's count; a smaller run is scaled
        lines += [
            "",
            f"{r['arm']}: the `poles_sampled_batch` sweep (issue 21: <= {SWEEP['goal_s']:.0f} s for "
            f"{SWEEP['configurations']} configurations on one core) on {n} configurations, the same "
            f"inputs as above, in {SWEEP['chunks']} batch calls timed apart: the total, and "
            f"{SWEEP['chunks']} x the median call (less sensitive to a neighbour on the machine), in "
            "the harness thread's CPU time (its time on one core, judged against the goal) and in "
            "wall-clock time"
            + (f", all scaled by {per:g} to {SWEEP['configurations']} configurations" if per != 1 else "")
            + "; 'stable': radius < 1.",
            "",
            "| delay | k (N/m) | CPU total (s) | CPU chunks x median (s) | wall total (s) | "
            "wall chunks x median (s) | goal | failed | stable |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for case, total, median, cpu, cpu_median in sweeps:
            failed, stable = c[f"sweep_{case['label']}_failed_stable"]
            lines.append(
                f"| {case['delay']} | {case['k']} | {cpu * per:.2f} | {cpu_median * per:.2f} | "
                f"{total * per:.2f} | {median * per:.2f} | "
                f"{_verdict(cpu * per, SWEEP['goal_s'], False)} | {failed:.0f} | {stable:.0f} |"
            )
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
