"""Instructions per call of ``hybrid_step`` (MIN_NORM) and of the Pinocchio pipeline on the same
inputs, counted by callgrind: deterministic where timings on a shared machine are not. The
harness (templates/instructions.cpp.jinja) runs the timing harness's inputs, its Pinocchio
model and its compile flags; each count is the mean over the input sets, loop included (a few
instructions per call). A ratio of instruction counts is not a ratio of times: it ignores the
instructions' latencies, their parallelism and the memory system.

    python -m hybridgen.bench.instructions [ARM ...] [--keep DIR]

ARM: a bundled arm's name, an arm file, or synthetic_N (the bench's synthetic chain of N
joints); default the bench's list below. --keep DIR keeps each arm's generated folder and
callgrind dumps (compiled with -g) for callgrind_annotate.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from hybridgen.arm import armfile
from hybridgen.arm.armfile import ArmFileError
from hybridgen.base.outdir import OutputError
from hybridgen.base.resources import bundled_arm
from hybridgen.kit import codegen
from hybridgen.kit.build import BuildError
from hybridgen.library.loader import read_manifest

from . import BenchError
from .harness import HARNESS, compile_harness, render, synthetic_arm
from .pinocchio import EIGEN_INCLUDE, PINOCCHIO_DEFINES, pinocchio_chain, pinocchio_prefix

ARMS = ("synthetic_2", "synthetic_4", "synthetic_6", "synthetic_8", "panda")

CASES = ("hybrid_step", "pinocchio_hybrid_step")


def _dumps(prefix: Path) -> dict[str, int]:
    """Case name -> total instructions, from callgrind's dumps <prefix>.N (one per case)."""
    totals = {}
    for dump in prefix.parent.glob(prefix.name + ".*"):
        text = dump.read_text()
        trigger = re.search(r"^desc: Trigger: Client Request: (\S+)$", text, re.M)
        total = re.search(r"^summary: (\d+)$", text, re.M)
        if trigger and total:
            totals[trigger.group(1)] = int(total.group(1))
    return totals


def count_instructions(folder: Path, arm: armfile.Arm, pinocchio: Path, keep: Path | None = None) -> dict:
    """Case -> instructions per call (CASES) of the generated arm in ``folder``."""
    if shutil.which("valgrind") is None:
        raise BenchError("counting instructions needs valgrind: sudo apt-get install valgrind")
    spec = read_manifest(folder)
    name = spec["name"]
    with tempfile.TemporaryDirectory() as tmp:
        cpp, exe = Path(tmp) / "instructions.cpp", Path(tmp) / "instructions"
        cpp.write_text(render("instructions.cpp.jinja", spec, pin=pinocchio_chain(arm)))
        debug = ["-g"] if keep else []  # -g does not change GCC's code, only adds line tables
        compile_harness(
            folder,
            name,
            cpp,
            exe,
            [*debug, *PINOCCHIO_DEFINES, f"-I{pinocchio / 'include'}", f"-I{EIGEN_INCLUDE}"],
            [f"-L{pinocchio / 'lib'}", "-lpinocchio_default", f"-Wl,-rpath,{pinocchio / 'lib'}"],
            library_flags=debug,
        )
        out = Path(keep or tmp) / f"callgrind.{name}"
        run = subprocess.run(
            ["valgrind", "--tool=callgrind", "--instr-atstart=no", f"--callgrind-out-file={out}", str(exe)],
            capture_output=True,
            text=True,
        )
        if run.returncode != 0:
            raise BenchError(
                f"{name}: the instruction counter failed ({run.returncode}): {run.stderr.strip()}"
            )
        totals = _dumps(out)
    if set(totals) != set(CASES):
        raise BenchError(f"{name}: callgrind dumps of {sorted(totals)}, expected {list(CASES)}")
    return {case: totals[case] / HARNESS["sets"] for case in CASES}


def _arm_file(arm: str, folder: Path) -> Path:
    if match := re.fullmatch(r"synthetic_(\d+)", arm):
        path = folder / f"{arm}.yaml"
        path.write_text(synthetic_arm(int(match.group(1))))
        return path
    path = bundled_arm(arm) or Path(arm)
    if not path.is_file():
        raise BenchError(f"{arm}: not a bundled arm, an arm file or synthetic_N")
    return path


def table(rows: list[dict]) -> str:
    """Markdown: instructions per call, hybrid_step vs Pinocchio, and their ratio."""
    lines = [
        "| arm | joints | hybrid_step | Pinocchio pipeline | instruction ratio |",
        "|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        ours, theirs = r["hybrid_step"], r["pinocchio_hybrid_step"]
        lines.append(f"| {r['arm']} | {r['nq']} | {ours:.0f} | {theirs:.0f} | {theirs / ours:.2f}x |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m hybridgen.bench.instructions", description=__doc__)
    parser.add_argument("arms", nargs="*", default=list(ARMS))
    parser.add_argument("--keep", type=Path, help="keep the callgrind dumps (built with -g) here")
    args = parser.parse_args(argv)
    try:
        rows = _count(args.arms, args.keep)
    except (BenchError, OutputError, ArmFileError, BuildError) as error:
        print(f"hybridgen.bench.instructions: error: {error}", file=sys.stderr)
        return 2
    print(table(rows))
    return 0


def _count(arms: list[str], keep: Path | None) -> list[dict]:
    pinocchio = pinocchio_prefix()
    if keep:
        keep.mkdir(parents=True, exist_ok=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for arm in arms:
            path = _arm_file(arm, Path(tmp))
            loaded = armfile.load(path)
            folder = codegen.codegen(path, Path(keep or tmp) / "generated" / loaded.name)
            rows.append(
                {"arm": loaded.name, "nq": loaded.nq, **count_instructions(folder, loaded, pinocchio, keep)}
            )
            print(table(rows[-1:]).splitlines()[-1], flush=True)
    return rows


if __name__ == "__main__":
    raise SystemExit(main())
