"""The product's own checks: firmware-check, robustness, bench."""

from __future__ import annotations

import sys
from pathlib import Path

from ..base import outdir
from ..base.resources import bundled_arm, bundled_arms
from ..kit.build import BuildError
from .options import OUT_HELP, add_force, arm_path, count, whole


def _firmware_check(args) -> int:
    from ..evidence import firmware

    missing = firmware.missing_tools()
    if missing:
        print(
            f"hybridgen: error: missing {', '.join(missing)} (Debian: apt-get install gcc-arm-none-eabi "
            "libnewlib-arm-none-eabi qemu-system-arm)",
            file=sys.stderr,
        )
        return 2
    arms = args.arms or bundled_arms()
    print(
        "| arm | real | target | compiles, libm only, no static state | undefined symbols | worst stack "
        "(bytes) "
        "| code (bytes) | QEMU vs numpy reference |"
    )
    print("|---|---|---|---|---|---|---|---|")
    failed, report = False, {}
    with outdir.replacing(args.out, "firmware", args.force) as staging:
        for arm in arms:
            for real in ("double", "float"):
                try:
                    row = firmware.check_arm(Path(arm), real, staging)
                except BuildError as exc:
                    print(
                        f"| {Path(arm).stem} | {real} | {firmware.TARGETS[real].cpu} | FAILED: "
                        f"{str(exc).splitlines()[-1]} "
                        "| | | | |"
                    )
                    failed = True
                    continue
                ok = row["allowed"] and row["qemu"].startswith("ok") and "cost" in row
                failed |= not ok
                if "cost" in row:
                    report.setdefault(row["arm"], {})[real] = row["cost"]
                print(
                    f"| {row['arm']} | {real} | {row['target']} | "
                    f"{'yes' if row['allowed'] else 'NO: ' + ' '.join(row['foreign'] + row['mutable'])} "
                    f"| {' '.join(row['undefined'])} | {row['worst_stack_bytes']} "
                    f"({row['worst_stack_function']}) "
                    f"| {row['code_bytes']} | "
                    f"{row['qemu']}{'; cost ' + row['cost_error'] if 'cost_error' in row else ''} |",
                    flush=True,
                )
        firmware.write_report(report, staging)
    print()
    print(firmware.report_markdown(report), end="")
    print(f"hybridgen: wrote {args.out}/report.md and report.json")
    return 1 if failed else 0


def _robustness(args) -> int:
    from ..evidence import robustness

    missing = robustness.missing_tools()
    if missing:
        print(
            f"hybridgen: error: missing {', '.join(missing)} (Debian: apt-get install clang valgrind)",
            file=sys.stderr,
        )
        return 2
    arms = args.arms or [bundled_arm("an_hollerbach_2r"), bundled_arm("panda")]
    with outdir.replacing(args.out, "robustness", args.force) as staging:
        ok = robustness.report(
            arms, args.fuzz_seconds, staging, progress=lambda line: print(line, flush=True)
        )
    print("robustness: all checks passed" if ok else "robustness: FAILURES above")
    return 0 if ok else 1


def _bench(args) -> int:
    from ..bench import BenchError, driver

    if args.arms and args.only != "control":
        print("hybridgen: error: bench takes arms only with --only control", file=sys.stderr)
        return 2
    chunks = driver.SWEEP["chunks"]
    if args.sweep is not None and args.sweep % chunks:
        print(
            f"hybridgen: error: --sweep must be a multiple of {chunks} (timed in {chunks} chunks)",
            file=sys.stderr,
        )
        return 2
    try:
        with outdir.replacing(args.out, "bench", args.force) as staging:
            driver.run(
                staging,
                progress=lambda line: print(line, flush=True),
                only=args.only,
                arms=args.arms,
                **({} if args.sweep is None else {"sweep": args.sweep}),
            )
    except BenchError as exc:
        print(f"hybridgen: error: {exc}", file=sys.stderr)
        return 2
    print((Path(args.out) / "results.md").read_text(), end="")
    print(f"hybridgen: wrote {args.out}/results.md, results.json{'' if args.only else ', bench.png'}")
    return 0


def register(commands) -> None:
    """firmware-check, robustness and bench."""
    fw = commands.add_parser(
        "firmware-check",
        help="cross-compile for Cortex-M7 (double) and Cortex-M4 (float), "
        "report symbols, stack and size, compare a QEMU run with the reference, and count "
        "the instructions per call and the image size of the real-time path",
    )
    fw.add_argument(
        "arms", nargs="*", type=arm_path, help="arm files or bundled names [default: every bundled arm]"
    )
    fw.add_argument(
        "--out", default="build/firmware", help=OUT_HELP + ": generated folders, report.md, report.json"
    )
    add_force(fw)
    fw.set_defaults(run=_firmware_check)
    rb = commands.add_parser(
        "robustness",
        help="malformed arm files, fault checks under ASan/UBSan and valgrind, "
        "libFuzzer on every public function",
    )
    rb.add_argument(
        "arms", nargs="*", type=arm_path, help="arms to check [default: an_hollerbach_2r and panda]"
    )
    rb.add_argument(
        "--fuzz-seconds", type=count, default=10, help="fuzzing time per public function, whole seconds"
    )
    rb.add_argument("--out", default="build/robustness", help=OUT_HELP + ": fuzz targets, corpora")
    add_force(rb)
    rb.set_defaults(run=_robustness)
    bn = commands.add_parser(
        "bench",
        help="timings of the generated C against LAPACK, Eigen, Pinocchio and Python, " "and its flop floor",
    )
    bn.add_argument(
        "arms",
        nargs="*",
        type=arm_path,
        help="with --only control: arm files or bundled names [default: panda, with the sweep]",
    )
    bn.add_argument(
        "--only",
        choices=["control"],
        help="control: only the DAMPED, controller_step and sampled-pole rows (no Pinocchio needed)",
    )
    bn.add_argument(
        "--sweep",
        type=whole(0),
        help="configurations of the Panda's poles_sampled_batch sweep, timed in 10 equal chunks (0: none) "
        "[default: the goal's 10^5]",
    )
    bn.add_argument("--out", default="build/bench", help=OUT_HELP)
    add_force(bn)
    bn.set_defaults(run=_bench)
