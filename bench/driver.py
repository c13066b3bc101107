"""The run: every bundled arm and the synthetic ones, each through codegen, the harness, the
control harness and the counts; the Python-side timings on the Panda; results.json, results.md
and bench.png. ``only="control"``: the control harness alone (DAMPED, controller and sampled-data
rows), on the arms given (default: the Panda, with the sweep)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from hybridgen.arm import armfile
from hybridgen.base.resources import bundled_arm, bundled_arms

from .control import SWEEP, run_control
from .counting import count_operations
from .harness import HARNESS, SYNTHETIC_JOINTS, cpu_name, generate_timed, run_harness, synthetic_arm
from .pinocchio import preflight
from .python_timing import python_level
from .report import control_markdown, markdown, plot

ONLY = ("control",)


def _control(row: dict, path: Path, sides: bool, sweep: int, progress) -> dict:
    """The control harness of one generated arm: the sweep on SWEEP's arm, the DAMPED rows where
    ``sides`` (every real arm, as `make firmware-check` draws them; not the synthetic chains,
    where drawing cases below the threshold of a 10- or 12-joint chain takes minutes)."""
    return run_control(
        Path(row["folder"]),
        armfile.load(path),
        sweep=sweep if row["arm"] == SWEEP["arm"] else 0,
        sides=sides,
        progress=progress,
    )


def run(
    out: Path, progress=print, only: str | None = None, arms=None, sweep: int = SWEEP["configurations"]
) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    arms_dir = out / "arms"
    arms_dir.mkdir(exist_ok=True)
    if only == "control":
        paths = [Path(a) for a in arms] if arms else [bundled_arm(SWEEP["arm"])]
        rows = []
        for path in paths:
            row = generate_timed(path, out / "generated" / path.stem)
            # the user's arms are real ones: their DAMPED rows too (they were left blank)
            row["control"] = _control(row, path, True, sweep, progress)
            rows.append(row)
        result = {"cpu": cpu_name(), "harness": HARNESS, "only": only, "sweep": sweep, "rows": rows}
        (out / "results.json").write_text(json.dumps(result, indent=2) + "\n")
        (out / "results.md").write_text(control_markdown(result, standalone=True))
        return result
    paths = bundled_arms()
    bundled = {p.resolve() for p in paths}  # the DAMPED rows' arms: not the synthetic chains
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
        row["control"] = _control(row, path, path.resolve() in bundled, sweep, progress)
        row["counts"] = count_operations(Path(row["folder"]))
        rows.append(row)
    panda = next(r for r in rows if r["arm"] == "panda")
    python = python_level(Path(panda["folder"]), armfile.load(bundled_arm("panda")))
    progress(f"[bench] python (panda): {json.dumps({k: round(v) for k, v in python.items()})}")
    result = {
        "cpu": cpu_name(),
        "python": sys.version.split()[0],
        "harness": HARNESS,
        "sweep": sweep,
        "rows": rows,
        "python_level": python,
    }
    (out / "results.json").write_text(json.dumps(result, indent=2) + "\n")
    (out / "results.md").write_text(markdown(result))
    plot(result, out / "bench.png")
    return result
