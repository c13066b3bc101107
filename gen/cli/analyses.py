"""Commands that analyse the closed loop on a generated library: paper, stability, safety, mjcf,
contact."""

from __future__ import annotations

import sys
from pathlib import Path

from ..analysis.contact import FEED_FORWARD
from ..base import outdir, progress
from ..base.resources import bundled_arm
from .options import (
    FILE_OUT_HELP,
    OUT_HELP,
    add_arm,
    add_force,
    add_gains,
    arm_options,
    count,
    gains_file,
    library,
    load_arm,
    nonnegative,
    offscreen_rendering_missing,
    out_file,
    positive,
    require,
    require_plotting,
    seed,
    typed_arm,
    warn,
    warn_arm,
)


class SafetyError(ValueError):
    """An arm without a safety scenario."""


class PaperError(ValueError):
    """A paper --folder that is not a kit of the paper's arm."""


def _paper_folder(folder: Path, arm: str) -> None:
    """Refuse, in one line, a --folder that is not a generated kit of the bundled ``arm``: the
    report's numbers are the paper's arm's, and compiling ``<arm>.c`` in another kit failed as
    an internal error naming a file the user never had."""
    from ..kit.codegen import load_arm
    from ..library.loader import other_output, read_manifest

    if not (folder / "manifest.json").is_file():
        what = (
            "is a file, not a folder"
            if folder.is_file()
            else "holds no manifest.json"
            if folder.exists()
            else "does not exist"
        )
        raise PaperError(
            f"--folder {folder} {what}: give a folder of `hybridgen codegen {arm}`, or leave --folder out"
        )
    other = other_output(folder)
    if other is not None:
        raise PaperError(f"--folder {other[0]}")
    made = read_manifest(folder)
    if made.get("name") != arm or made.get("arm_sha256") != load_arm(bundled_arm(arm)).sha256:
        what = f"the arm {made.get('name')}" if made.get("name") != arm else f"an edited {arm}"
        raise PaperError(
            f"--folder {folder} is a kit of {what}; paper reproduces the paper's own arm {arm} "
            "(leave --folder out); for your arm: hybridgen stability ARM, hybridgen certify ARM"
        )


def _paper(args) -> int:
    require_plotting("paper")
    import tempfile

    from ..analysis import paper
    from ..kit import build
    from ..kit.codegen import codegen
    from ..library.loader import load

    out = Path(args.out)
    outdir.check(out, "paper", args.force)
    with tempfile.TemporaryDirectory() as tmp:
        if args.folder is None:  # the bundled arm, generated afresh
            folder = codegen(bundled_arm(paper.ARM), Path(tmp) / paper.ARM)
        else:
            folder = Path(args.folder)
            _paper_folder(folder, paper.ARM)
        lib = load(folder, build.compile_library(folder, paper.ARM))
        results = paper.reproduce(lib)
        contact = paper.reproduce_contact(lib)  # the same arm against a wall
        sampled = paper.reproduce_sampled(lib)  # ... and the loop sampled at 1 kHz
        remedies = paper.reproduce_remedies(lib)
    text = (
        paper.report(results)
        + "\n"
        + paper.contact_report(contact)
        + "\n"
        + paper.sampled_report(sampled, remedies)
    )
    with outdir.replacing(out, "paper", args.force) as staging:
        paper.figures(results, staging)
        paper.contact_figure(contact, staging)
        paper.sampled_figure(sampled, staging)
        (staging / "report.md").write_text(text)
    print(text, end="")
    print("\n".join(paper.sampled_summary(sampled)))
    print(f"hybridgen: wrote {out}/report.md and figures")
    return 0


def _stability(args) -> int:
    require_plotting("stability")
    import json

    from ..analysis import stability
    from ..kit.codegen import codegen
    from ..library.loader import load

    arm = load_arm(args, warnings=False)
    file = gains_file(args, arm, {"--kp": args.kp, "--kv": args.kv})
    if file is None:
        kp, kv = (
            _gains(stability, "--kp", args.kp or f"{stability.KP:g}", arm.nq),
            _gains(stability, "--kv", args.kv or f"{stability.KV:g}", arm.nq),
        )
    else:
        kp, kv = file.kp, file.kv
    if args.delay is not None and args.rate is None:
        print(
            "hybridgen: error: --delay needs --rate (a delay is in periods of the sampled loop)",
            file=sys.stderr,
        )
        return 2
    try:
        normal, stiffness = stability.parse_contact(args.contact) if args.contact is not None else (None, 0.0)
        loop = stability.Loop(args.rate, args.delay or 0, normal, stiffness)
        stability.check_loop(arm, loop)  # before generating a library for nothing (skips: in the report)
    except stability.LoopError as exc:
        print(f"hybridgen: error: --contact: {exc}", file=sys.stderr)
        return 2
    warn_arm(arm)
    out = Path(args.out) if args.out else Path("build/stability") / arm.name
    with outdir.replacing(out, "stability", args.force) as staging:
        lib = load(codegen(args.arm, staging / "library", **arm_options(args)))
        fast = stability.too_fast_joints(arm, lib, kv, loop)
        if fast:
            warn(
                f"hybridgen: note: at {loop.rate:g} Hz, delay {loop.delay}, --kv is beyond what a sampled "
                f"damper on a joint's own inertia tolerates on {', '.join(fast)}: the verdicts then say more "
                "about these gains than about the formulations (lower --kv there, or see hybridgen tune)"
            )
        result = stability.run(arm, lib, args.samples, kp, kv, seed=args.seed, loop=loop)
        if file is not None:
            result["gains_file"] = file.as_dict(file.uses(STABILITY_USES, STABILITY_FILTER))
        text = (
            stability.heading(arm, result)
            + (
                ""
                if file is None
                else "\n\n"
                + file.describe(
                    file.uses(STABILITY_USES, STABILITY_FILTER),
                    None if loop.rate is None else (loop.rate, loop.delay),
                )
                + "."
            )
            + ("\n\nGains too fast for the rate: " + "; ".join(fast) + "." if fast else "")
            + "\n\n"
            + stability.table(result)
            + f"\n\nwall time of the sweep: {result['seconds']:.1f} s\n"
        )
        (staging / "report.md").write_text(text)
        summary = {k: v for k, v in result.items() if k not in ("qs", "verdicts")}
        (staging / "stability.json").write_text(json.dumps(summary, indent=2) + "\n")
        stability.figure(arm, result, staging / "stability.png")
    print(text, end="")
    print(f"hybridgen: wrote {out}/report.md, stability.json, stability.png")
    return 0


# What stability and safety take from a --gains file (their loops have no force feedback).
STABILITY_USES = "kp, kv (kf and force_damping unused: stability's loop has kf = 0 and no force damping)"
SAFETY_USES = "kp, kv (kf and force_damping unused: safety's S = I has no force row)"
CONTACT_USES = "kp, kv, kf and force_damping (the controller's kd per task row)"
# ... and what they do with a file's force_filter (tune --force-filter's tau_f), where it has one.
STABILITY_FILTER = "force_filter unused (stability's loop has no force feedback to filter)"
SAFETY_FILTER = "force_filter unused (safety's S = I has no force row)"
CONTACT_FILTER = "force_filter (the controller's tau_f)"


def _gains(stability, option: str, text: str, nq: int):
    try:
        return stability.gains(text, nq)
    except stability.GainError as exc:
        raise stability.GainError(f"{option}: {exc}") from None


def _safety(args) -> int:
    require_plotting("safety")
    import json

    from ..analysis import safety
    from ..kit.codegen import codegen
    from ..library.loader import load

    arm = load_arm(args, warnings=False)
    if arm.name not in safety.SCENARIOS:
        raise SafetyError(
            f"no safety scenario for the arm {arm.name!r}: the scenarios are written for the bundled arms "
            f"{' and '.join(sorted(safety.SCENARIOS))} (their configurations and paths); for another arm, "
            f"`hybridgen stability {typed_arm(args, arm)}` maps where MIN_NORM, DAMPED and ORIGINAL are "
            "unstable over its joint space"
        )
    file = gains_file(args, arm, {})
    warn_arm(arm)
    out = Path(args.out) if args.out else Path("build/safety") / arm.name
    with outdir.replacing(out, "safety", args.force) as staging:
        lib = load(codegen(args.arm, staging / "library", **arm_options(args)))
        if file is None:
            result = safety.run(arm, lib)
        else:
            result = safety.run(
                arm,
                lib,
                file.kp,
                file.kv,
                file.describe(file.uses(SAFETY_USES, SAFETY_FILTER), (1 / safety.PERIOD, 0), options=False),
            )
            result["gains_file"] = file.as_dict(file.uses(SAFETY_USES, SAFETY_FILTER))
        text = safety.report(result)
        (staging / "report.md").write_text(text)
        summary = {k: v for k, v in result.items() if k != "runs"}
        (staging / "safety.json").write_text(json.dumps(summary, indent=2) + "\n")
        safety.figure(result, staging / "safety.png")
    print(text, end="")
    print(f"hybridgen: wrote {out}/report.md, safety.json, safety.png")
    return 0


def _mjcf(args) -> int:
    from ..analysis import mjcf

    arm = load_arm(args)
    for line in mjcf.adjustments(arm):
        warn(line)
    out = Path(args.out)
    outdir.check_stamped(out, outdir.MJCF_STAMP, args.force)
    outdir.write_file(out, outdir.stamped(mjcf.model_xml(arm), outdir.MJCF_STAMP))
    print(f"hybridgen: wrote {out} (MuJoCo model of {arm.name})")
    return 0


RENDERING = "; its frame.png also needs OpenGL offscreen (Debian: apt-get install libosmesa6)"


def _contact(args) -> int:
    import os

    # before mujoco is first imported (the require below): it picks its OpenGL backend then
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    require("sim", "mujoco", "contact", "MuJoCo", RENDERING)
    require("sim", "scipy", "contact", "scipy (the sampled loop's matrix exponential)")
    require_plotting("contact")
    from ..analysis import contact

    arm = load_arm(args, warnings=False)
    out = Path(args.out) if args.out else Path("build/contact") / args.scenario
    try:
        # before generating a library for nothing
        contact.check_scenario(arm, args.scenario, typed_arm(args, arm))
        file = gains_file(
            args,
            arm,
            {"--kf": args.kf, "--force-damping": args.force_damping},
            {"--force-filter": args.force_filter},
        )
        loop = contact.Loop(args.rate, args.delay, args.substeps, args.integrator)
        loop.check()
        contact.check_periods(args.scenario, args.duration, loop)
        if args.scenario not in contact.KF_PARAMETRIZED and args.kf is not None:
            raise contact.ScenarioError(
                f"--kf: only the {', '.join(contact.KF_PARAMETRIZED)} scenario takes it "
                f"({args.scenario} is written for kf = 1 on every row)"
            )
        outdir.check(out, "contact", args.force)
        with outdir.replacing(out, "contact", args.force) as staging:
            lib, _ = library(
                args, arm, staging / "library", contact.ScenarioError, "controller_step", arm_options(args)
            )
            warn_arm(arm)  # once the arm and its library are accepted
            why = offscreen_rendering_missing()
            if why:
                warn(f"hybridgen: note: frame.png will not be rendered: {why}")
            damping = (args.force_damping or 0.0) if file is None else tuple(file.force_damping.tolist())
            tau_f = args.force_filter or 0.0
            if file is not None and file.force_filter is not None:
                tau_f = file.force_filter
            remedies = contact.Remedies(damping, args.force_integral, tau_f)
            uses = None if file is None else file.uses(CONTACT_USES, CONTACT_FILTER)
            if file is not None:
                print(f"hybridgen: {file.describe(uses, (args.rate, args.delay))}")
            results = contact.run(
                arm,
                lib,
                args.scenario,
                staging,
                args.duration,
                progress.bar(),
                remedies,
                feed_forward="none" if args.no_feed_forward else args.feed_forward,
                loop=loop,
                stiffness=args.stiffness,
                kf=args.kf,
                gains=None if file is None else (file.kp, file.kv, file.kf),
                gains_record=None if file is None else file.as_dict(uses),
            )
    except contact.ScenarioError as exc:
        print(f"hybridgen: error: {exc}", file=sys.stderr)
        return 2
    print(
        f"hybridgen: control at {loop.rate:g} Hz (T = {loop.period:g} s), delay {loop.delay}, MuJoCo "
        f"{loop.integrator} with {loop.substeps} substep(s) of {loop.timestep:.3g} s"
        + (
            " (one step per period: the continuous loop's rate, not the sampled one's)"
            if loop.continuous()
            else ""
        )
    )
    for run in results["runs"]:
        print(
            f"{run['setup']:16s} {run['formulation']:9s} force error rms {run['force_error_rms_N']:.3g} N, "
            f"position error rms {1e3 * run['position_error_rms_m']:.3g} mm, contact "
            f"{'lost' if run['contact_lost'] else 'kept'}, "
            # what the test is: a blow-up of the simulation, not the loop's stability (a stable
            # loop's run and a slowly growing one's both end without one; the rate, below, tells)
            + (
                run["stopped"]
                if run["diverged"]
                else f"no blow-up (|qd| <= {contact.BLOW_UP_SPEED:g} rad/s, m/s) to the end"
            )
        )
        if "measured_rate" in run:
            continuous = (
                f", continuous margin {run['predicted_rate']:.3f} 1/s (the reference here)"
                if loop.continuous()
                else ""
            )
            print(
                f"{'':26s} k = {run['stiffness_N_per_m']:g} N/m, kf = {run['kf']:g}: predicted radius "
                f"{run['radius']:.6f}, ln(radius)/T {run['sampled_rate']:.3f} 1/s{continuous}; measured rate "
                f"{run['measured_rate']:.3f} 1/s over {run['fitted_s']:.3f} s, contact "
                f"{'kept' if run['contact_kept'] else 'lost'} there, agrees {run['agrees']}"
                + (" (growing: the loop is unstable)" if run["measured_rate"] > 0 else "")
            )
    frame = results["frame"]
    frame = f"{frame} (the last run's final frame)" if frame.endswith(".png") else f"no frame ({frame})"
    print(
        f"hybridgen: wrote {out}/metrics.json, {results['plot']} (force and position against time), {frame}"
    )
    return 0


def register(commands) -> None:
    """paper, stability, safety, mjcf and contact."""
    reproduce = commands.add_parser(
        "paper", help="reproduce Section 6 of the paper from the generated C library"
    )
    reproduce.add_argument(
        "--folder",
        default=None,
        help="a folder of `hybridgen codegen an_hollerbach_2r`, the paper's 2-link arm "
        "(another arm: stability, certify) "
        "[default: generate the bundled an_hollerbach_2r afresh]",
    )
    reproduce.add_argument("--out", default="build/paper", help=OUT_HELP + ": the figures and report.md")
    add_force(reproduce)
    reproduce.set_defaults(run=_paper)
    sweep = commands.add_parser(
        "stability",
        help="fraction of the joint space where each formulation is "
        "locally unstable or violates eq. 13, for every 0/1 diagonal S",
    )
    add_arm(sweep)
    sweep.add_argument(
        "--samples",
        type=count,
        default=100_000,
        help="(configuration, S) samples, split evenly over the selection matrices",
    )
    sweep.add_argument(
        "--kp", default=None, help="position gains, one or NQ comma-separated values > 0 [default: 400]"
    )
    sweep.add_argument(
        "--kv", default=None, help="velocity gains, one or NQ comma-separated values > 0 [default: 40]"
    )
    add_gains(sweep, "kp and kv", "--kp, --kv")
    sweep.add_argument("--seed", type=seed, default=0, help="random seed of the samples")
    sweep.add_argument(
        "--rate",
        type=positive,
        default=None,
        help="control rate (Hz): the verdict is the loop sampled at this rate (poles_sampled, unstable "
        "unless radius < 1) instead of the continuous margin [default: continuous time]",
    )
    sweep.add_argument(
        "--delay",
        type=int,
        choices=[0, 1],
        default=None,
        help="with --rate: computation delay in periods (1: tau from the samples at kT acts over "
        "[(k+1)T, (k+2)T)) [default: 0]",
    )
    sweep.add_argument(
        "--contact",
        default=None,
        metavar="NX,NY,NZ,K",
        help="the loop against a spring Ke = K n n^T on the translational task rows: n = (NX, NY, NZ) a "
        "unit normal in world axes, K > 0 in N/m, e.g. 1,0,0,1e5 (kf = 0, f_des = 0); selections whose "
        "position rows include n are skipped [default: free space]",
    )
    sweep.add_argument("--out", default=None, help=OUT_HELP + " [default: build/stability/<name>]")
    add_force(sweep)
    sweep.set_defaults(run=_stability)
    sf = commands.add_parser(
        "safety",
        help="MIN_NORM vs DAMPED on a trajectory near a singular configuration "
        "(puma560: wrist, panda: stretched elbow), simulated with the generated library",
    )
    add_arm(sf, "an arm with a scenario: puma560 or panda (bundled names, or their arm files)")
    add_gains(sf, "kp and kv [default: the scenario's, inertia-scaled]")
    sf.add_argument("--out", default=None, help=OUT_HELP + " [default: build/safety/<name>]")
    add_force(sf)
    sf.set_defaults(run=_safety)
    mj = commands.add_parser("mjcf", help="arm file or URDF -> MuJoCo model (MJCF XML) of the same arm")
    add_arm(mj)
    mj.add_argument(
        "--out", required=True, type=out_file("model.xml"), help=FILE_OUT_HELP + ": the MJCF model (.xml)"
    )
    add_force(mj)
    mj.set_defaults(run=_mjcf)
    ct = commands.add_parser(
        "contact",
        help="the generated controller driving MuJoCo in contact, the plant integrated finer than the "
        "control period (scenarios: wall, table, tilted)",
    )
    add_arm(ct, "an_hollerbach_2r for wall, panda for table and tilted (bundled names, or their arm files)")
    ct.add_argument(
        "--scenario", required=True, choices=["wall", "table", "tilted"], help="what the arm presses on"
    )
    ct.add_argument(
        "--out",
        default=None,
        help=OUT_HELP + ": metrics.json, plots and a rendered frame [default: build/contact/<scenario>]",
    )
    ct.add_argument(
        "--duration", type=positive, default=None, help="seconds per run [default: the scenario's]"
    )
    ct.add_argument(
        "--library", default=None, help="an already generated folder of this arm (default: generate one)"
    )
    ct.add_argument(
        "--force-damping",
        type=nonnegative,
        default=None,
        help="departure from the paper: damping kd (N s/m) "
        "in the force-controlled directions, w -= kd (I - S) J qd, tau += J^T (I - S) w [default: 0, off]",
    )
    add_gains(ct, "kp, kv, kf and force_damping, replacing the scenario's", "--kf, --force-damping")
    ct.add_argument(
        "--force-integral",
        type=nonnegative,
        default=0.0,
        help="departure from the paper: integral gain ki "
        "(1/s) on the force error, w += z, z += T ki (I - S)(f_des - f) per tick (0: off)",
    )
    ct.add_argument(
        "--force-filter",
        type=nonnegative,
        default=None,
        help="departure from the paper: time constant (s) of "
        "a first-order filter of the measured force (0: off) [default: a --gains file's force_filter, "
        "else 0] (not with a --gains file that gives one)",
    )
    ct.add_argument(
        "--rate", type=positive, default=1000.0, help="control rate (Hz): the controller's period T = 1/rate"
    )
    ct.add_argument(
        "--delay",
        type=int,
        choices=[0, 1],
        default=0,
        help="computation delay in periods: 1 applies the torque computed from the previous period's sample "
        "(over the first period: the first sample's)",
    )
    ct.add_argument(
        "--stiffness",
        type=positive,
        default=None,
        help="the surface's stiffness along its normal (N/m) [default: 1e4]",
    )
    ct.add_argument(
        "--kf",
        type=nonnegative,
        default=None,
        help="force feedback gain kf on the force-controlled row (wall scenario only) [default: 1]",
    )
    ct.add_argument(
        "--substeps",
        type=count,
        default=100,
        help="MuJoCo steps per control period (timestep T/N, the torque held over the period); 1 with "
        "euler reproduces the continuous loop's rate, not the sampled loop's. A 6 s Panda run (table, "
        "tilted) took 88 s at 100, 46 s at 10 (whose metrics are within 0.5 %%) on a loaded two-core machine",
    )
    ct.add_argument(
        "--integrator",
        choices=["euler", "rk4"],
        default="euler",
        help="MuJoCo's integrator: semi-implicit Euler (mjINT_EULER) or RK4 (mjINT_RK4)",
    )
    fed = ct.add_mutually_exclusive_group()
    fed.add_argument(
        "--feed-forward",
        choices=FEED_FORWARD,
        default="acceleration",
        help="what the controller is given of the moving target (table, tilted): its velocity xd_des "
        "(controller_step), its velocity and acceleration xdd_des (controller_step_accel), "
        "or none",
    )
    fed.add_argument(
        "--no-feed-forward",
        action="store_true",
        help="the same as --feed-forward none: the paper's law, which sees only the pose",
    )
    add_force(ct)
    ct.set_defaults(run=_contact)
