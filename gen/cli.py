"""The `hybridgen` command line. Exit status: 0 ok, 2 bad input (message, no traceback)."""
from __future__ import annotations

import argparse
import sys

from . import __version__
from .armfile import ArmFileError
from .build import BuildError
from .codegen import codegen
from .stability import GainError


def _codegen(args) -> int:
    out = codegen(args.arm, args.out, args.real)
    print(f"hybridgen: wrote {out}/ (C sources, manifest.json, shared library)")
    return 0


def _paper(args) -> int:
    from pathlib import Path

    from . import build, load, paper

    folder, out = Path(args.folder), Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    lib = load(folder, build.compile_library(folder, "an_hollerbach_2r"))
    results = paper.reproduce(lib)
    paper.figures(results, out)
    text = paper.report(results)
    (out / "report.md").write_text(text)
    print(text, end="")
    print(f"hybridgen: wrote {out}/report.md and figures")
    return 0


def _stability(args) -> int:
    import json
    from pathlib import Path

    from . import armfile, load, stability

    arm = armfile.load(args.arm)
    kp, kv = stability.gains(args.kp, arm.nq, 400.0), stability.gains(args.kv, arm.nq, 40.0)
    out = Path(args.out) / arm.name
    lib = load(codegen(args.arm, out / "library"))
    result = stability.run(arm, lib, args.samples, kp, kv, seed=args.seed)
    text = (f"# Stability of {arm.name}: {args.samples} samples, {result['configurations_per_selection']} "
            f"configurations for each S, kp = {kp.tolist()}, kv = {kv.tolist()}\n\n"
            + stability.table(result) + f"\n\n{result['seconds']:.1f} s\n")
    (out / "report.md").write_text(text)
    summary = {k: v for k, v in result.items() if k not in ("qs", "verdicts")}
    (out / "stability.json").write_text(json.dumps(summary, indent=2) + "\n")
    picture = stability.figure(arm, result, out / "stability.png")
    print(text, end="")
    print(f"hybridgen: wrote {out}/report.md, stability.json" + (", stability.png" if picture else ""))
    return 0


def _firmware_check(args) -> int:
    from pathlib import Path

    from . import firmware
    from .resources import bundled_arms

    missing = firmware.missing_tools()
    if missing:
        print(f"hybridgen: error: missing {', '.join(missing)} (Debian: apt-get install gcc-arm-none-eabi "
              "libnewlib-arm-none-eabi qemu-system-arm)", file=sys.stderr)
        return 2
    arms = args.arms or [str(p) for p in bundled_arms()]
    print("| arm | real | target | compiles, libm only, no static state | undefined symbols | worst stack (bytes) "
          "| code (bytes) | QEMU vs numpy reference |")
    print("|---|---|---|---|---|---|---|---|")
    failed, report = False, {}
    for arm in arms:
        for real in ("double", "float"):
            try:
                row = firmware.check_arm(Path(arm), real, Path(args.out))
            except BuildError as exc:
                print(f"| {Path(arm).stem} | {real} | {firmware.TARGETS[real].cpu} | FAILED: {str(exc).splitlines()[-1]} "
                      "| | | | |")
                failed = True
                continue
            ok = row["allowed"] and row["qemu"].startswith("ok") and "cost" in row
            failed |= not ok
            if "cost" in row:
                report.setdefault(row["arm"], {})[real] = row["cost"]
            print(f"| {row['arm']} | {real} | {row['target']} | {'yes' if row['allowed'] else 'NO: ' + ' '.join(row['foreign'] + row['mutable'])} "
                  f"| {' '.join(row['undefined'])} | {row['worst_stack_bytes']} ({row['worst_stack_function']}) "
                  f"| {row['code_bytes']} | {row['qemu']}{'; cost ' + row['cost_error'] if 'cost_error' in row else ''} |",
                  flush=True)
    firmware.write_report(report, Path(args.out))
    print()
    print(firmware.report_markdown(report), end="")
    print(f"hybridgen: wrote {args.out}/report.md and report.json")
    return 1 if failed else 0


def _robustness(args) -> int:
    from pathlib import Path

    from . import robustness

    missing = robustness.missing_tools()
    if missing:
        print(f"hybridgen: error: missing {', '.join(missing)} (Debian: apt-get install clang valgrind)",
              file=sys.stderr)
        return 2
    arms = [Path(a) for a in (args.arms or ["arms/an_hollerbach_2r.yaml", "arms/panda.yaml"])]
    ok = robustness.report(arms, args.fuzz_seconds, Path(args.out), progress=lambda line: print(line, flush=True))
    print("robustness: all checks passed" if ok else "robustness: FAILURES above")
    return 0 if ok else 1


def _bench(args) -> int:
    from pathlib import Path

    from . import bench

    try:
        bench.run(Path(args.out), progress=lambda line: print(line, flush=True))
    except bench.BenchError as exc:
        print(f"hybridgen: error: {exc}", file=sys.stderr)
        return 2
    print((Path(args.out) / "results.md").read_text(), end="")
    print(f"hybridgen: wrote {args.out}/results.md, results.json, bench.png")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="hybridgen", description=__doc__)
    parser.add_argument("--version", action="version", version=f"hybridgen {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)
    gen = commands.add_parser("codegen", help="arm file -> C sources, manifest.json and shared library")
    gen.add_argument("arm", help="arm file (YAML; see README)")
    gen.add_argument("--out", default=None, help="output folder (default: generated/<name>)")
    gen.add_argument("--real", default="double", choices=["double", "float"], help="scalar type of the C code")
    gen.set_defaults(run=_codegen)
    reproduce = commands.add_parser("paper", help="reproduce Section 6 of the paper from the generated C library")
    reproduce.add_argument("--folder", default="generated/an_hollerbach_2r", help="generated folder of the 2-link arm")
    reproduce.add_argument("--out", default="build/paper", help="where the figures and report.md go")
    reproduce.set_defaults(run=_paper)
    sweep = commands.add_parser("stability", help="fraction of the joint space where each formulation is "
                                "locally unstable or violates eq. 13, for every 0/1 diagonal S")
    sweep.add_argument("arm", help="arm file (YAML)")
    sweep.add_argument("--samples", type=int, default=100_000,
                       help="(configuration, S) samples, split evenly over the selection matrices")
    sweep.add_argument("--kp", default=None, help="position gains, one or NQ comma-separated values (default 400)")
    sweep.add_argument("--kv", default=None, help="velocity gains, one or NQ comma-separated values (default 40)")
    sweep.add_argument("--seed", type=int, default=0, help="random seed of the samples")
    sweep.add_argument("--out", default="build/stability", help="results go to OUT/<name>/")
    sweep.set_defaults(run=_stability)
    fw = commands.add_parser("firmware-check", help="cross-compile for Cortex-M7 (double) and Cortex-M4 (float), "
                             "report symbols, stack and size, compare a QEMU run with the reference, and count "
                             "the instructions per call and the image size of the real-time path")
    fw.add_argument("arms", nargs="*", help="arm files (default: every file in arms/)")
    fw.add_argument("--out", default="build/firmware", help="where the generated folders, report.md and report.json go")
    fw.set_defaults(run=_firmware_check)
    rb = commands.add_parser("robustness", help="malformed arm files, fault checks under ASan/UBSan and valgrind, "
                             "libFuzzer on every public function")
    rb.add_argument("arms", nargs="*", help="bundled arms to check (default: an_hollerbach_2r and panda)")
    rb.add_argument("--fuzz-seconds", type=int, default=10, help="fuzzing time per public function, whole seconds")
    rb.add_argument("--out", default="build/robustness", help="work folder (fuzz targets, corpora)")
    rb.set_defaults(run=_robustness)
    bn = commands.add_parser("bench", help="timings of the generated C against LAPACK, Eigen, Pinocchio and Python, and its flop floor")
    bn.add_argument("--out", default="build/bench", help="results go here")
    bn.set_defaults(run=_bench)
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except (ArmFileError, GainError) as exc:
        print(f"hybridgen: error: {exc}", file=sys.stderr)
        return 2
    except BuildError as exc:
        print(f"hybridgen: internal error, the generated C did not compile:\n{exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
