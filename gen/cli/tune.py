"""`hybridgen tune`: the controller's gains that maximize the worst-case stability margin of the
sampled loop over a sample of the workspace, the selections and a stiffness interval, with the
evidence of where they hold (docs/tune.md). Exit status: 0 feasible, 2 bad input, 3 infeasible
(the best gains found are written, marked infeasible)."""

from __future__ import annotations

import json
import shlex
import sys
import tempfile
import time
from pathlib import Path

from ..base import outdir, progress
from .certify import JOINT_HELP, CertifyError, parse_box_at
from .options import (
    OUT_HELP,
    add_arm,
    add_force,
    arm_options,
    count,
    interval,
    library,
    load_arm,
    positive,
    require,
    require_plotting,
    seed,
    warn_arm,
)

INFEASIBLE = 3


def _fail(message: str) -> int:
    print(f"hybridgen: error: {message}", file=sys.stderr)
    return 2


def _box(args, arm):
    """--box / --at (certify's syntax), each boxed joint inside its limits."""
    from ..analysis.tune import TuneError

    if not args.box:
        if args.at:
            raise TuneError("--at holds the joints --box does not sample: give --box too")
        return None, None
    try:
        return parse_box_at(args.box, args.at, arm)
    except CertifyError as exc:
        raise TuneError(str(exc)) from None


# Not in the regenerating command: where the output goes and how it is computed, not what.
_NOT_REGENERATING = {"out", "force", "workers", "library", "help"}


def regenerating_command(args, parser, codegen_command: str) -> str:
    """The tune command that regenerates this output (gains.h says it, as a kit's header says its
    codegen): the arm and its options as the kit's manifest gives them (``codegen_command``),
    then every option of ``parser`` the user set, in its parsed value (a path as given)."""
    words = shlex.split(codegen_command)
    words[1] = "tune"
    given = set(words)
    for action in parser._actions:
        value = getattr(args, action.dest, None)
        if not action.option_strings or action.dest in _NOT_REGENERATING or value in (None, action.default):
            continue
        option = action.option_strings[-1]
        if option in given:  # --base, --tip, --task, --name, --strict-inertia: in the kit's command
            continue
        if value is True:
            words.append(option)
        elif isinstance(value, list):  # --selection, repeated
            words += [w for v in value for w in (option, v)]
        elif isinstance(value, tuple):  # an interval LO:HI
            words += [option, f"{value[0]!r}:{value[1]!r}"]
        else:
            words += [option, repr(value) if isinstance(value, float) else str(value)]
    return shlex.join(words)


def _duration(seconds: float) -> str:
    """A measured time to 3 significant digits in a unit that shows them: a candidate's fixed
    cost of 30 us printed as '0.0 ms' (pass 10)."""
    if seconds >= 1:
        return f"{seconds:.3g} s"
    if seconds >= 1e-3:
        return f"{1e3 * seconds:.3g} ms"
    return f"{1e6 * seconds:.3g} us"


def _tune(args) -> int:
    require_plotting("tune")
    require("tune", "scipy", "tune", "scipy (differential evolution and the polish)")
    from ..analysis import tune

    started = time.perf_counter()
    arm = load_arm(args, warnings=False)
    try:
        if args.delay not in (0, 1):
            raise tune.TuneError(f"--delay: 0 or 1 periods, got {args.delay}")
        selections = tune.parse_selections(args.selection, arm)
        if args.bandwidth is not None and args.bandwidth > tune.W_RATE_FRACTION * args.rate:
            raise tune.TuneError(
                f"--bandwidth {args.bandwidth:g} Hz: no gains of the search reach it at {args.rate:g} Hz "
                f"(w is searched up to 2 pi x {tune.W_RATE_FRACTION:g} x rate = "
                f"{tune.W_RATE_FRACTION * args.rate:g} Hz; the slowest pole cannot be faster): infeasible"
            )
        box, at = _box(args, arm)
        trajectory = None
        if args.configurations is not None:
            if box is not None:
                raise tune.TuneError(
                    "--configurations: not with --box and --at (the file gives the configurations)"
                )
            trajectory = (str(args.configurations), tune.read_configurations(args.configurations, arm))
        if args.step is not None and all(j.effort is None for j in arm.joints):
            raise tune.TuneError(
                f"--step: the arm {arm.name} gives no joint an effort limit (a joint's effort in the arm "
                "file, a URDF's <limit effort>): nothing to keep the step within"
            )
    except tune.TuneError as exc:
        return _fail(str(exc))
    warn_arm(arm)
    out = Path(args.out) if args.out else Path("build/tune") / arm.name
    outdir.check(out, tune.KIND, args.force)
    show = progress.bar()
    with tempfile.TemporaryDirectory() as tmp:
        try:
            lib, _ = library(
                args, arm, Path(tmp) / arm.name, tune.TuneError, "poles_sampled_batch", arm_options(args)
            )
        except tune.TuneError as exc:
            return _fail(str(exc))
        if args.formulation not in lib.formulations:
            return _fail(f"--formulation: {args.formulation} is not one of {', '.join(lib.formulations)}")
        command = regenerating_command(args, args.parser, lib.manifest["source"]["command"])

        def problem(qs):
            return tune.Problem(
                arm,
                lib,
                args.formulation,
                1.0 / args.rate,
                args.delay,
                selections,
                qs,
                args.stiffness,
                args.rotational_stiffness or args.stiffness,
                bandwidth=args.bandwidth,
                force_filter=args.force_filter,
            )

        probe = problem(tune.sample(arm, 64, args.seed, 0, box, at))
        cost, c0, c1 = tune.measure_cost(probe)
        calls = tune.calls_per_candidate(probe)
        evaluations = tune.planned_evaluations(
            pareto=args.bandwidth is None, parameters=len(tune.names(probe))
        )
        measured = (
            f"the measured {_duration(cost)} per configuration of one batch call; one candidate "
            f"({calls} calls) "
            + (f"{_duration(c0)} + " if c0 > 0 else "")
            + f"{_duration(c1)} per configuration"
            + ("" if c0 > 0 else " (no fixed cost measurable)")
            + f"; x {evaluations} candidate evaluations planned"
        )
        if args.samples is None:
            n = tune.default_samples(calls)
            sized = f"{tune.configurations(n)} ({tune.SAMPLE_WORK} / {calls} calls per candidate); {measured}"
        else:
            n = args.samples
            sized = f"{tune.configurations(n)} (--samples); {measured}"
        if trajectory is not None:
            qs = tune.subset(trajectory[1], n, args.seed)
            sized = (
                f"{len(qs)} of the {len(trajectory[1])} configurations of {trajectory[0]}, at most " + sized
            )
            n = len(qs)
        else:
            qs = tune.sample(arm, n, args.seed, 0, box, at)
        predicted = evaluations * tune.candidate_seconds(c0, c1, n) / args.workers
        sized += f": {predicted:.0f} s of search predicted"
        print(f"hybridgen tune: {sized}", file=sys.stderr)
        result = tune.run(
            problem(qs),
            args.seed,
            args.workers,
            show,
            box=box,
            at=at,
            step=args.step,
            trajectory=trajectory,
        )
    result["command"] = command
    result["sized"] = sized
    result["box"] = None if not box else {f"q{j + 1}": list(v) for j, v in sorted(box.items())}
    result["at"] = None if not box else [float(v) for v in at]
    result["wall_seconds"] = time.perf_counter() - started
    text = tune.report(result) + f"\n{sized}.\n\nWall time of the command: {result['wall_seconds']:.1f} s.\n"
    summary = {k: v for k, v in result.items() if not k.startswith("_")}
    with outdir.replacing(out, tune.KIND, args.force) as staging:
        (staging / "gains.yaml").write_text(tune.gains_yaml(result))
        (staging / "gains.h").write_text(tune.gains_header(result))
        (staging / "report.md").write_text(text)
        (staging / "tune.json").write_text(json.dumps(summary, indent=1) + "\n")
        tune.figure(result, staging / "tune.png")
    print(text, end="")
    print(f"hybridgen: wrote {out}/gains.yaml, gains.h, report.md, tune.json, tune.png")
    if not result["feasible"]:
        print(
            f"hybridgen: infeasible (exit {INFEASIBLE}): " + "; ".join(result["reasons"]),
            file=sys.stderr,
        )
        return INFEASIBLE
    return 0


def register(commands) -> None:
    from ..kit.contract import LABELS

    p = commands.add_parser(
        "tune",
        help="gains (kp, kv, kf, kd) that maximize the worst-case stability margin of the sampled loop "
        "over the workspace, the selections and a stiffness interval (evidence: hybridgen docs tune)",
    )
    add_arm(p)
    p.add_argument(
        "--stiffness",
        required=True,
        type=interval("N/m"),
        help="surface stiffness interval LO:HI (N/m), e.g. 1e3:1e6",
    )
    p.add_argument(
        "--rotational-stiffness",
        default=None,
        type=interval("N m/rad"),
        help="rotational force rows' interval LO:HI (N m/rad) [default: the --stiffness numbers]",
    )
    p.add_argument("--rate", type=positive, default=1000.0, help="control rate (Hz)")
    p.add_argument("--delay", type=int, default=1, help="computation delay, 0 or 1 periods")
    p.add_argument(
        "--formulation",
        default="min_norm",
        type=str.lower,
        choices=list(LABELS),
        help="the projection map (any case)",
    )
    p.add_argument(
        "--selection",
        action="append",
        default=None,
        help="POS:FORCE task rows, e.g. 'y:x' or 'x,y:z' (FORCE may be left out: every other row); "
        "repeat or separate by ';' [default: every 0/1 diagonal with a position and a force row]",
    )
    p.add_argument(
        "--bandwidth",
        type=positive,
        default=None,
        help="lower bound (Hz) on the slowest "
        "position pole, |ln z| / (2 pi T) in free space (hybridgen docs tune)",
    )
    p.add_argument(
        "--step",
        type=positive,
        default=None,
        metavar="M",
        help="the largest task-space step (m on x/y/z rows, rad on rx/ry/rz) the position part must take "
        "within the arm file's effort limits at the sampled configurations (hybridgen docs tune)",
    )
    p.add_argument(
        "--samples",
        type=count,
        default=None,
        help="configurations of the search [default: 3400 divided by the batch calls one candidate "
        "costs, in [8, 4000]; the command prints the search time it predicts]",
    )
    p.add_argument(
        "--configurations",
        type=Path,
        default=None,
        metavar="FILE",
        help="the configurations to tune over instead of a random sample (e.g. a trajectory): .npy or CSV, "
        "one configuration a row (rad, m), within the joint limits; the search takes --samples of "
        "them, the evidence every one (hybridgen docs tune)",
    )
    p.add_argument(
        "--force-filter",
        action="store_true",
        help="search the force filter's time constant tau_f too (s, in [T/10, 100 T]; the controller's "
        "first-order filter of the measured force), a sixth parameter [default: no filter, tau_f = 0]",
    )
    p.add_argument("--seed", type=seed, default=0, help="seed of the samples and of the search")
    p.add_argument(
        "--box",
        default=None,
        action="append",
        help=f"sample only these joints, JOINT=LOW:HIGH, e.g. 'q2=15deg:165deg' (certify's syntax; "
        f"{JOINT_HELP}); repeatable",
    )
    p.add_argument(
        "--at",
        default=[],
        action="append",
        help=f"the joints --box does not sample, JOINT=VALUE, e.g. 'q1=0' ({JOINT_HELP}); repeatable "
        "[default: 0]",
    )
    p.add_argument("--workers", type=count, default=1, help="threads evaluating a generation's candidates")
    p.add_argument(
        "--library", default=None, help="an already generated folder of this arm (default: generate one)"
    )
    p.add_argument("--out", default=None, help=OUT_HELP + " [default: build/tune/<name>]")
    add_force(p)
    p.set_defaults(run=_tune, parser=p)
