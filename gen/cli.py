"""The `hybridgen` command line. Exit status: 0 ok, 2 bad input (one line, no traceback)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import __version__, armfile, outdir
from .armfile import ArmFileError
from .build import BuildError
from .codegen import codegen
from .outdir import OutputError
from .resources import bundled_arm, bundled_arms
from .stability import GainError


class _Help(argparse.HelpFormatter):
    """Every option's default at the end of its help, where it has one."""

    def _get_help_string(self, action):
        text = action.help or ""
        if (
            action.default not in (None, argparse.SUPPRESS)
            and action.option_strings
            and "[default" not in text
        ):
            text += " [default: %(default)s]"
        return text


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and the defaults in --help."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _Help)
        super().__init__(*args, **kwargs)

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _whole(minimum: int):
    """argparse type: a whole number >= ``minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < minimum:
            raise argparse.ArgumentTypeError(f"expected a whole number >= {minimum}, got {text}")
        return value

    return parse


_count, _seed = _whole(1), _whole(0)


def _real(text: str, minimum: float, strict: bool) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (value > minimum if strict else value >= minimum) or value == float("inf"):
        raise argparse.ArgumentTypeError(
            f"expected a finite number {'>' if strict else '>='} {minimum:g}, got {text!r}"
        )
    return value


def _positive(text: str) -> float:
    return _real(text, 0.0, strict=True)


def _nonnegative(text: str) -> float:
    return _real(text, 0.0, strict=False)


def _arm(text: str) -> Path:
    """An arm file's path, or the name of a bundled arm (``panda``)."""
    path = Path(text)
    if path.exists() or path.suffix:
        return path
    bundled = bundled_arm(text)
    if bundled is None:
        names = ", ".join(p.stem for p in bundled_arms())
        raise argparse.ArgumentTypeError(f"{text!r} is neither a file nor a bundled arm ({names})")
    return bundled


def _warn(line: str) -> None:
    print(line, file=sys.stderr)


def _arm_options(args) -> dict:
    """--strict-inertia, and for a URDF --base/--tip/--task/--name (see hybridgen.urdf)."""
    task = tuple(row.strip() for row in args.task.split(",")) if args.task else None
    return {
        "strict_inertia": args.strict_inertia,
        "base": args.base,
        "tip": args.tip,
        "task": task,
        "name": args.name,
    }


def _codegen(args) -> int:
    out = codegen(args.arm, args.out, args.real, warn=_warn, **_arm_options(args))
    print(f"hybridgen: wrote {out}/ (C sources, manifest.json, footprint.json, shared library)")
    return 0


def _import(args) -> int:
    from . import urdf

    if not urdf.is_urdf(args.urdf):
        print(f"hybridgen: error: {args.urdf}: import reads a URDF (.urdf)", file=sys.stderr)
        return 2
    options = _arm_options(args)
    text, warnings = urdf.to_arm_file(
        args.urdf, options["base"], options["tip"], options["task"], options["name"]
    )
    arm = armfile.parse(
        text.encode(), f"{args.urdf} [as arm file]", options["strict_inertia"]
    )  # refuse before writing
    for line in (*warnings, *arm.warnings):
        _warn(line)
    sys.stdout.write(text)
    return 0


def _add_arm_options(parser, urdf_required: bool) -> None:
    parser.add_argument(
        "--strict-inertia",
        action="store_true",
        help="make doubtful inertials (triangle inequality, rotational inertia without mass) errors",
    )
    parser.add_argument("--base", required=urdf_required, default=None, help="URDF: the base link of the arm")
    parser.add_argument(
        "--tip", required=urdf_required, default=None, help="URDF: the tip link (the tool frame)"
    )
    parser.add_argument(
        "--task", default=None, help="URDF: task rows, comma-separated [default: x,y,z,rx,ry,rz]"
    )
    parser.add_argument("--name", default=None, help="URDF: the C prefix [default: the robot's name]")


def _paper(args) -> int:
    import tempfile

    from . import build, load, paper

    out = Path(args.out)
    outdir.check(out, "paper")
    with tempfile.TemporaryDirectory() as tmp:
        if args.folder is None:  # the bundled arm, generated afresh
            folder = codegen(bundled_arm(paper.ARM), Path(tmp) / paper.ARM)
        else:
            folder = Path(args.folder)
        lib = load(folder, build.compile_library(folder, paper.ARM))
        results = paper.reproduce(lib)
        contact = paper.reproduce_contact(lib)  # the same arm against a wall
    text = paper.report(results) + "\n" + paper.contact_report(contact)
    with outdir.replacing(out, "paper") as staging:
        paper.figures(results, staging)
        paper.contact_figure(contact, staging)
        (staging / "report.md").write_text(text)
    print(text, end="")
    print(f"hybridgen: wrote {out}/report.md and figures")
    return 0


def _stability(args) -> int:
    import json

    from . import armfile, load, stability

    arm = armfile.load(args.arm)
    kp, kv = stability.gains(args.kp, arm.nq), stability.gains(args.kv, arm.nq)
    out = Path(args.out) / arm.name
    with outdir.replacing(out, "stability") as staging:
        lib = load(codegen(args.arm, staging / "library"))
        result = stability.run(arm, lib, args.samples, kp, kv, seed=args.seed)
        text = (
            stability.heading(arm, result)
            + "\n\n"
            + stability.table(result)
            + f"\n\n{result['seconds']:.1f} s\n"
        )
        (staging / "report.md").write_text(text)
        summary = {k: v for k, v in result.items() if k not in ("qs", "verdicts")}
        (staging / "stability.json").write_text(json.dumps(summary, indent=2) + "\n")
        picture = stability.figure(arm, result, staging / "stability.png")
    print(text, end="")
    print(f"hybridgen: wrote {out}/report.md, stability.json" + (", stability.png" if picture else ""))
    return 0


def _safety(args) -> int:
    import json

    from . import armfile, load, safety

    arm = armfile.load(args.arm)
    if arm.name not in safety.SCENARIOS:
        raise SafetyError(
            f"no safety scenario for the arm {arm.name!r}; scenarios: {', '.join(sorted(safety.SCENARIOS))}"
        )
    out = Path(args.out) / arm.name
    with outdir.replacing(out, "safety") as staging:
        lib = load(codegen(args.arm, staging / "library"))
        result = safety.run(arm, lib)
        text = safety.report(result)
        (staging / "report.md").write_text(text)
        summary = {k: v for k, v in result.items() if k != "runs"}
        (staging / "safety.json").write_text(json.dumps(summary, indent=2) + "\n")
        safety.figure(result, staging / "safety.png")
    print(text, end="")
    print(f"hybridgen: wrote {out}/report.md, safety.json, safety.png")
    return 0


class SafetyError(ValueError):
    """An arm without a safety scenario."""


def _firmware_check(args) -> int:
    from . import firmware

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
    with outdir.replacing(args.out, "firmware") as staging:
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
    from . import robustness

    missing = robustness.missing_tools()
    if missing:
        print(
            f"hybridgen: error: missing {', '.join(missing)} (Debian: apt-get install clang valgrind)",
            file=sys.stderr,
        )
        return 2
    arms = args.arms or [bundled_arm("an_hollerbach_2r"), bundled_arm("panda")]
    with outdir.replacing(args.out, "robustness") as staging:
        ok = robustness.report(
            arms, args.fuzz_seconds, staging, progress=lambda line: print(line, flush=True)
        )
    print("robustness: all checks passed" if ok else "robustness: FAILURES above")
    return 0 if ok else 1


def _bench(args) -> int:
    from . import bench

    try:
        with outdir.replacing(args.out, "bench") as staging:
            bench.run(staging, progress=lambda line: print(line, flush=True))
    except bench.BenchError as exc:
        print(f"hybridgen: error: {exc}", file=sys.stderr)
        return 2
    print((Path(args.out) / "results.md").read_text(), end="")
    print(f"hybridgen: wrote {args.out}/results.md, results.json, bench.png")
    return 0


def _mjcf(args) -> int:
    from . import armfile, mjcf

    arm = armfile.load(args.arm)
    for line in (*arm.warnings, *mjcf.adjustments(arm)):
        _warn(line)
    out = Path(args.out)
    outdir.check_file(out, mjcf.MARK)
    out.parent.mkdir(parents=True, exist_ok=True)
    outdir.write_file(out, mjcf.model_xml(arm))
    print(f"hybridgen: wrote {out} (MuJoCo model of {arm.name})")
    return 0


def _contact(args) -> int:
    from . import armfile, load
    from .loader import read_manifest

    try:
        from . import contact
    except ImportError as exc:
        print(f"hybridgen: error: MuJoCo is needed ({exc}; pip install mujoco)", file=sys.stderr)
        return 2
    arm = armfile.load(args.arm)
    out = Path(args.out)
    try:
        contact.check_scenario(arm, args.scenario)  # before generating a library for nothing
        outdir.check(out, "contact")
        with outdir.replacing(out, "contact") as staging:
            if args.library:
                try:
                    manifest = read_manifest(args.library)
                except (OSError, ValueError) as exc:
                    raise contact.ScenarioError(
                        f"{args.library}: not a generated library folder ({exc})"
                    ) from None
                if manifest.get("arm_sha256") != arm.sha256:
                    raise contact.ScenarioError(f"{args.library} was not generated from {args.arm}")
                try:
                    lib = load(args.library)
                except OSError as exc:
                    raise contact.ScenarioError(f"{args.library}: {exc}") from None
                if "controller" not in lib.structs:
                    raise contact.ScenarioError(
                        f"{args.library} has no sampled controller (generated by an older hybridgen): "
                        "run codegen again"
                    )
            else:
                lib = load(codegen(args.arm, staging / "library"))
            remedies = contact.Remedies(args.force_damping, args.force_integral, args.force_filter)
            results = contact.run(
                arm,
                lib,
                args.scenario,
                staging,
                args.duration,
                contact.progress_bar,
                remedies,
                feed_forward=not args.no_feed_forward,
            )
    except contact.ScenarioError as exc:
        print(f"hybridgen: error: {exc}", file=sys.stderr)
        return 2
    for run in results["runs"]:
        print(
            f"{run['setup']:16s} {run['formulation']:9s} force error rms {run['force_error_rms_N']:.3g} N, "
            f"position error rms {1e3 * run['position_error_rms_m']:.3g} mm, contact lost "
            f"{run['contact_lost']}, "
            f"diverged {run['diverged']}"
            + (
                f", rate {run['measured_rate']:.3f} 1/s (linearization " f"{run['predicted_rate']:.3f})"
                if "measured_rate" in run
                else ""
            )
        )
    print(f"hybridgen: wrote {out}/metrics.json, {results['plot']}, frame: {results['frame']}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = _Parser(prog="hybridgen", description=__doc__)
    parser.add_argument("--version", action="version", version=f"hybridgen {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    arm_help = (
        "arm file (YAML; see docs/arm-file.md), or the name of a bundled arm ("
        + ", ".join(p.stem for p in bundled_arms())
        + ")"
    )
    cg = commands.add_parser("codegen", help="arm file -> C sources, manifest.json and shared library")
    cg.add_argument("arm", type=_arm, help=arm_help + "; or a URDF (.urdf, with --base and --tip)")
    cg.add_argument(
        "--out",
        default=None,
        help="output folder: new, empty or an earlier codegen output " "[default: generated/<name>]",
    )
    cg.add_argument("--real", default="double", choices=["double", "float"], help="scalar type of the C code")
    _add_arm_options(cg, urdf_required=False)
    cg.set_defaults(run=_codegen)
    imp = commands.add_parser("import", help="URDF -> the equivalent arm file, on standard output")
    imp.add_argument("urdf", help="the URDF file")
    _add_arm_options(imp, urdf_required=True)
    imp.set_defaults(run=_import)
    reproduce = commands.add_parser(
        "paper", help="reproduce Section 6 of the paper from the generated C library"
    )
    reproduce.add_argument(
        "--folder",
        default=None,
        help="a generated folder of the paper's 2-link arm to use "
        "[default: generate the bundled an_hollerbach_2r afresh]",
    )
    reproduce.add_argument("--out", default="build/paper", help="where the figures and report.md go")
    reproduce.set_defaults(run=_paper)
    sweep = commands.add_parser(
        "stability",
        help="fraction of the joint space where each formulation is "
        "locally unstable or violates eq. 13, for every 0/1 diagonal S",
    )
    sweep.add_argument("arm", type=_arm, help=arm_help)
    sweep.add_argument(
        "--samples",
        type=_count,
        default=100_000,
        help="(configuration, S) samples, split evenly over the selection matrices",
    )
    sweep.add_argument("--kp", default="400", help="position gains, one or NQ comma-separated values > 0")
    sweep.add_argument("--kv", default="40", help="velocity gains, one or NQ comma-separated values > 0")
    sweep.add_argument("--seed", type=_seed, default=0, help="random seed of the samples")
    sweep.add_argument("--out", default="build/stability", help="results go to OUT/<name>/")
    sweep.set_defaults(run=_stability)
    sf = commands.add_parser(
        "safety",
        help="MIN_NORM vs DAMPED on a trajectory near a singular configuration "
        "(puma560: wrist, panda: stretched elbow), simulated with the generated library",
    )
    sf.add_argument(
        "arm", type=_arm, help="a bundled arm with a scenario (puma560 or panda), or its arm file"
    )
    sf.add_argument("--out", default="build/safety", help="results go to OUT/<name>/")
    sf.set_defaults(run=_safety)
    fw = commands.add_parser(
        "firmware-check",
        help="cross-compile for Cortex-M7 (double) and Cortex-M4 (float), "
        "report symbols, stack and size, compare a QEMU run with the reference, and count "
        "the instructions per call and the image size of the real-time path",
    )
    fw.add_argument(
        "arms", nargs="*", type=_arm, help="arm files or bundled names [default: every bundled arm]"
    )
    fw.add_argument(
        "--out", default="build/firmware", help="where the generated folders, report.md and report.json go"
    )
    fw.set_defaults(run=_firmware_check)
    rb = commands.add_parser(
        "robustness",
        help="malformed arm files, fault checks under ASan/UBSan and valgrind, "
        "libFuzzer on every public function",
    )
    rb.add_argument("arms", nargs="*", type=_arm, help="arms to check [default: an_hollerbach_2r and panda]")
    rb.add_argument(
        "--fuzz-seconds", type=_count, default=10, help="fuzzing time per public function, whole seconds"
    )
    rb.add_argument("--out", default="build/robustness", help="work folder (fuzz targets, corpora)")
    rb.set_defaults(run=_robustness)
    bn = commands.add_parser(
        "bench",
        help="timings of the generated C against LAPACK, Eigen, Pinocchio and Python, " "and its flop floor",
    )
    bn.add_argument("--out", default="build/bench", help="results go here")
    bn.set_defaults(run=_bench)
    mj = commands.add_parser("mjcf", help="arm file -> MuJoCo model (MJCF XML) of the same arm")
    mj.add_argument("arm", type=_arm, help=arm_help)
    mj.add_argument("--out", required=True, help="the .xml file to write")
    mj.set_defaults(run=_mjcf)
    ct = commands.add_parser(
        "contact",
        help="the generated controller driving MuJoCo at 1 kHz in contact "
        "(scenarios: wall, table, tilted)",
    )
    ct.add_argument(
        "arm", type=_arm, help="an_hollerbach_2r for wall, panda for table and tilted (or their arm files)"
    )
    ct.add_argument(
        "--scenario", required=True, choices=["wall", "table", "tilted"], help="what the arm presses on"
    )
    ct.add_argument("--out", default="build/contact", help="metrics.json, plots and a rendered frame go here")
    ct.add_argument(
        "--duration", type=_positive, default=None, help="seconds per run [default: the scenario's]"
    )
    ct.add_argument(
        "--library", default=None, help="an already generated folder of this arm (default: generate one)"
    )
    ct.add_argument(
        "--force-damping",
        type=_nonnegative,
        default=0.0,
        help="departure from the paper: damping kd (N s/m) "
        "in the force-controlled directions, w -= kd (I - S) J qd, tau += J^T (I - S) w (0: off)",
    )
    ct.add_argument(
        "--force-integral",
        type=_nonnegative,
        default=0.0,
        help="departure from the paper: integral gain ki "
        "(1/s) on the force error, w += z, z += T ki (I - S)(f_des - f) per tick (0: off)",
    )
    ct.add_argument(
        "--force-filter",
        type=_nonnegative,
        default=0.0,
        help="departure from the paper: time constant (s) of "
        "a first-order filter of the measured force (0: off)",
    )
    ct.add_argument(
        "--no-feed-forward",
        action="store_true",
        help="do not give the controller the moving target's velocity (table, tilted): the paper's law",
    )
    ct.set_defaults(run=_contact)
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except (ArmFileError, GainError, OutputError, SafetyError) as exc:
        print(f"hybridgen: error: {exc}", file=sys.stderr)
        return 2
    except BuildError as exc:
        print(f"hybridgen: internal error, the generated C did not compile:\n{exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
