"""The controller and sampled-data rows: hybrid_step with DAMPED on cost cases on both sides of
the damping threshold (beside MIN_NORM on the same cases), controller_step with its remedies
off and on (beside hybrid_step), poles_sampled per call and the poles_sampled_batch sweep, all
timed by one C++ harness per arm (templates/control.cpp.jinja) that needs no Pinocchio."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from hybridgen.arm import armfile
from hybridgen.evidence import firmware
from hybridgen.evidence.verify import sample_q
from hybridgen.library.loader import HybridgenError, read_manifest
from hybridgen.symbolic.printer import hex_literal

from . import BenchError
from .harness import HARNESS, compile_harness, render, run_cases

# The inputs of one cost case, in the order of the harness's struct Case.
FIELDS = ("q", "qd", "T_des", "S", "f", "f_des", "kp", "kv", "kf")

# poles_sampled per call: far slower than a step, so fewer calls (HARNESS's repeats and sets).
POLES = {"pole_calls": 200, "pole_batch": 10}
# The sweep of issue 21: 10^5 configurations in 10 timed chunks (one batch call each), on one
# core (the harness is one thread), for the Panda; its goal in seconds.
SWEEP = {"configurations": 100_000, "chunks": 10, "arm": "panda", "goal_s": 5.0}
# The sampled loop: 1 kHz, delay 0 and 1, a wall of 1e4 and 1e6 N/m normal to the first task
# row, that row force-controlled with f_des = 10 N (the paper's), kp 400, kv 40, kf 0.5
# (harness.cpp.jinja's gains), MIN_NORM, the remedies off.
SAMPLED = {"period": 1e-3, "kp": 400.0, "kv": 40.0, "kf": 0.5, "f_des": 10.0}
SAMPLED_CASES = tuple(
    {"label": f"d{delay}_k{label}", "delay": delay, "k": label, "stiffness": stiffness}
    for delay in (0, 1)
    for label, stiffness in (("1e4", 1e4), ("1e6", 1e6))
)


def cost_case_sets(arm: armfile.Arm, sides: bool = True) -> list[dict]:
    """The cost cases of `make firmware-check` (same seed, same draws): "plain" (any side, for
    hybrid_step and controller_step), and "above" and "below" the damping threshold for DAMPED."""
    sets = [{"name": "plain", "cases": firmware.cost_cases(arm)}]
    if sides:
        sets += [
            {"name": side, "cases": firmware.cost_cases(arm, side=side)} for side in firmware.DAMPED_SIDES
        ]
    for s in sets:
        s["cases"] = [{f: [hex_literal(v) for v in np.ravel(c[f])] for f in FIELDS} for c in s["cases"]]
    return sets


def source(folder: Path, arm: armfile.Arm, sweep: int = 0, sides: bool = True, scale: float = 1.0) -> str:
    """The harness of ``folder``'s library; ``sweep`` configurations for the batch sweep (0: no
    sweep); ``sides``: the DAMPED rows (drawing their cases can take seconds); ``scale`` shrinks
    the calls per case (a smoke test)."""
    spec = read_manifest(folder)
    if spec["real"] != "double":
        raise BenchError(f"{spec['name']}: the harness times a double-precision library")
    sets = cost_case_sets(arm, sides)
    calls = max(HARNESS["batch"], int(HARNESS["calls"] * scale) // HARNESS["batch"] * HARNESS["batch"])
    pole_calls = max(
        POLES["pole_batch"], int(POLES["pole_calls"] * scale) // POLES["pole_batch"] * POLES["pole_batch"]
    )
    return render(
        "control.cpp.jinja",
        spec,
        **{
            "step_calls": calls,
            "pole_calls": pole_calls,
            "pole_batch": POLES["pole_batch"],
            "ncases": len(sets[0]["cases"]),
            "case_sets": sets,
            "fields": FIELDS,
            "controller": {"period": firmware.CONTROLLER_PERIOD, **firmware.CONTROLLER_EXTRAS},
            "sampled": SAMPLED,
            "period": SAMPLED["period"],
            "sampled_cases": SAMPLED_CASES,
            "sweep": sweep,
            "chunks": SWEEP["chunks"],
        },
    )


def run_control(
    folder: Path, arm: armfile.Arm, sweep: int = 0, sides: bool = True, scale: float = 1.0, progress=print
) -> dict[str, tuple[float, float]]:
    """Compile and run the harness, one progress line per case: name -> (median, p99) ns per
    call; sweep_* -> (total s, chunks x median chunk s) in wall-clock time, sweep_*_cpu the same
    in the harness thread's CPU time, sweep_*_failed_stable -> (failed, stable) configurations;
    damped_equals_min_norm@side -> (cases, of)."""
    spec = read_manifest(folder)
    name = spec["name"]
    if sweep % SWEEP["chunks"]:
        raise BenchError(f"the sweep's {sweep} configurations are not {SWEEP['chunks']} equal chunks")
    try:
        text = source(folder, arm, sweep, sides, scale)
    except HybridgenError as exc:
        raise BenchError(f"{name}: {exc}") from exc
    with tempfile.TemporaryDirectory() as tmp:
        cpp, exe, qs = (Path(tmp) / f for f in ("control.cpp", "control", "q.bin"))
        cpp.write_text(text)
        # SETS configurations for poles_sampled, then the sweep's, within the joint limits
        rng = np.random.default_rng(0)
        np.ascontiguousarray(sample_q(arm, rng, HARNESS["sets"] + sweep), dtype=np.float64).tofile(qs)
        compile_harness(folder, name, cpp, exe)
        return run_cases([str(exe), str(qs)], name, "control harness", progress)
