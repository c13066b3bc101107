"""`hybridgen certify`: stability proven over a box of configurations (docs/certify.md)."""

from __future__ import annotations

import difflib
import hashlib
import json
import math
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ..base import outdir, progress, signals
from .options import (
    OUT_HELP,
    add_arm,
    add_force,
    add_gains,
    arm_options,
    count,
    gains_file,
    interval,
    library,
    load_arm,
    positive,
    require_plotting,
    warn,
    warn_arm,
)

PAPER_ARM = "an_hollerbach_2r"
# What certify takes from a --gains file: the enclosed law is the paper's, without force damping.
USES = "kp, kv, kf (force_damping is not in the enclosed law, the paper's: kd = 0)"
FILTER_USE = "force_filter unused (the enclosed law has no force filter)"


class CertifyError(ValueError):
    """A --box, --at or --selection that does not fit the arm."""


def _value(text: str, where: str) -> float:
    """'10deg', '0.5rad', '0.5' (rad or m) -> float (rad or m)."""
    text = text.strip()
    scale = 1.0
    for suffix, factor in (("deg", math.pi / 180.0), ("rad", 1.0), ("m", 1.0)):
        if text.endswith(suffix):
            text, scale = text[: -len(suffix)], factor
            break
    try:
        value = float(text) * scale
    except ValueError:
        value = float("nan")
    if not math.isfinite(value):
        raise CertifyError(f"{where}: expected a number with an optional deg, rad or m, got {text!r}")
    return value


# How --box and --at name a joint: qN counts from 1, as the paper's theta1, theta2 do, while the
# header, the manifest and Python index q from 0; the help and the refusals say so.
JOINT_HELP = "JOINT a joint's name or qN, N from 1: q1 is the header's q[0]"


def _joint(name: str, arm, where: str) -> int:
    """'q2' (1-based) or a joint's name -> its index."""
    name = name.strip()
    names = [j.name for j in arm.joints]
    if name in names:
        return names.index(name)
    if name.startswith("q") and name[1:].isdigit() and 1 <= int(name[1:]) <= arm.nq:
        return int(name[1:]) - 1
    near = difflib.get_close_matches(name, [n for n in names if n], n=1)
    hint = f"; did you mean {near[0]!r}?" if near else ""
    raise CertifyError(
        f"{where}: unknown joint {name!r}{hint} (q1 ... q{arm.nq}, q1 the header's q[0], or a joint name)"
    )


def _label(j: int, arm) -> str:
    from ..analysis.certify import joint_label

    return joint_label(arm, j)


def _separated_by_commas(text: str, option: str) -> None:
    """';' separates --selection's selections; in --box and --at it read as part of a number."""
    if ";" in text:
        raise CertifyError(
            f"{option}: joints are separated by commas (or give {option} again), not ';' (which "
            f"separates --selection's selections): got {text!r}"
        )


def parse_box(text: str, arm) -> dict[int, tuple[float, float]]:
    _separated_by_commas(text, "--box")
    out = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        name, _, rng = item.partition("=")
        lo, sep, hi = rng.partition(":")
        if not sep:
            raise CertifyError(f"--box: expected JOINT=LOW:HIGH, got {item!r}")
        j = _joint(name, arm, "--box")
        if j in out:  # the later one would replace the earlier silently
            raise CertifyError(f"--box: {_label(j, arm)} is given twice")
        a, b = _value(lo, "--box"), _value(hi, "--box")
        if not a < b:
            raise CertifyError(f"--box: {item!r} is empty (LOW must be < HIGH)")
        out[j] = (a, b)
    if not out:
        raise CertifyError("--box: name at least one joint, e.g. q2=1deg:179deg")
    return out


def _held(text: str, arm) -> dict[int, float]:
    """The joints --at names, by index."""
    _separated_by_commas(text or "", "--at")
    out = {}
    for item in filter(None, (s.strip() for s in (text or "").split(","))):
        name, sep, value = item.partition("=")
        if not sep:
            raise CertifyError(f"--at: expected JOINT=VALUE, got {item!r}")
        j = _joint(name, arm, "--at")
        if j in out:
            raise CertifyError(f"--at: {_label(j, arm)} is given twice")
        out[j] = _value(value, "--at")
    return out


# A limit as a URDF writes it (11 or 12 digits: -2.44346095279 rad for -140 deg) and the same
# angle typed in degrees differ by rounding: a bound or value beyond a limit by at most
# LIMIT_ROUNDING is that limit (1e-9 rad or m: far above a 12-digit rounding, far below any
# motion of an arm). Without it, --box 'q3=-140deg:-20deg' at a leg's limits was refused as
# '-2.44346:-0.349066 is outside its joint limits -2.44346:-0.349066'.
LIMIT_ROUNDING = 1e-9


def _into(value: float, limits) -> float:
    """``value``, or the limit it lies beyond by at most LIMIT_ROUNDING."""
    lo, hi = limits
    if lo - LIMIT_ROUNDING <= value < lo:
        return lo
    if hi < value <= hi + LIMIT_ROUNDING:
        return hi
    return value


def _values(joint, *values: float) -> str:
    """Values of a joint with their unit, 12 digits, and for a revolute joint the same in degrees
    (a bound typed as '-10deg' is refused in rad: 'q5 = -0.174532925199 rad (-10 deg)')."""
    text = ":".join(f"{v:.12g}" for v in values)
    if joint.type == "prismatic":
        return f"{text} m"
    return f"{text} rad ({':'.join(f'{math.degrees(v):.6g}' for v in values)} deg)"


def _joined(text: str | list[str] | None) -> str:
    """A repeated --box or --at (argparse's list of them) as one comma-separated list."""
    return ",".join(text) if isinstance(text, list) else text or ""


def parse_box_at(
    box_text: str | list[str], at_text: str | list[str], arm
) -> tuple[dict[int, tuple[float, float]], np.ndarray]:
    """--box and --at as certify and tune take them, every joint within its limits (to
    LIMIT_ROUNDING): a boxed one's interval, a held one's value, given or the default 0 (then
    said to be the default, with a value inside to give instead). A refusal gives 12 digits, so
    that a value just outside does not read as the limit itself."""
    box, given = parse_box(_joined(box_text), arm), _held(_joined(at_text), arm)
    both = [j for j in given if j in box]
    if both:  # the box's interval wins: the value held would be dropped without a word
        raise CertifyError(f"--at: {_label(both[0], arm)} is boxed by --box too: box it or hold it, not both")
    for j, (lo, hi) in box.items():
        limits = arm.joints[j].limits
        if not limits:
            continue
        lo, hi = box[j] = _into(lo, limits), _into(hi, limits)
        if lo < limits[0] or hi > limits[1]:
            raise CertifyError(
                f"--box: {_label(j, arm)} = {_values(arm.joints[j], lo, hi)} is outside its joint limits "
                f"{_values(arm.joints[j], *limits)}"
            )
    q = np.zeros(arm.nq)
    for j in range(arm.nq):
        limits, value = arm.joints[j].limits, given.get(j, 0.0)
        if limits:
            value = _into(value, limits)
        q[j] = value
        if j in box or not limits or limits[0] <= value <= limits[1]:
            continue
        if j in given:
            raise CertifyError(
                f"--at: {_label(j, arm)} = {_values(arm.joints[j], value)} is outside its joint limits "
                f"{_values(arm.joints[j], *limits)}"
            )
        raise CertifyError(
            f"--at: {_label(j, arm)} is not boxed and held at 0, the default, which is outside its joint "
            f"limits {_values(arm.joints[j], *limits)}: give it a value, e.g. "
            f"--at q{j + 1}={sum(limits) / 2:g}"
        )
    return box, q


def parse_selection(text: str | None, arm) -> tuple:
    if text is None:
        if arm.name == PAPER_ARM:
            return (0.0, 1.0)
        raise CertifyError(
            f"--selection: name the position-controlled task rows of {arm.name} ({' '.join(arm.task)})"
        )
    # tune's POS:FORCE form is taken too, so one --selection works in both commands; the force
    # rows are every other row here, so a FORCE part must name exactly those.
    pos_text, colon, force_text = text.partition(":")
    rows = pos_text.replace(",", " ").split()
    force = force_text.replace(",", " ").split()
    unknown = [r for r in rows + force if r not in arm.task]
    if unknown or not rows:
        raise CertifyError(
            f"--selection: the position-controlled rows (POS, or POS:FORCE) must be among "
            f"{' '.join(arm.task)}, got {text!r}"
        )
    others = [r for r in arm.task if r not in rows]
    if colon and sorted(force) != sorted(others):
        raise CertifyError(
            f"--selection {text!r}: the force-controlled rows are every other row "
            f"({','.join(others) or 'none'}); name them so, or leave ':FORCE' out"
        )
    return tuple(1.0 if r in rows else 0.0 for r in arm.task)


def parse_values(text: str, n: int, what: str, positive_only: bool) -> tuple:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) == 1:
        values *= n
    ok = len(values) == n and all(math.isfinite(v) and (v > 0 if positive_only else v >= 0) for v in values)
    if not ok:
        raise CertifyError(
            f"{what}: expected 1 or {n} finite values {'> 0' if positive_only else '>= 0'}, got {text!r}"
        )
    return tuple(values)


CONTINUOUS_CERTIFICATE = (
    "P in the coordinates (C dq, C dq' / omega), C the Jacobian rows `rows`: P > 0 and "
    "-(Ar^T P + P Ar) > 0 for Ar = [[0, omega I], [Kr / omega, Dr]] over the box; with a stiffness "
    "interval P is {k_lo, k_hi, dq}: P(q, k) = P_end + sum_j (q_j - c_j) dq[j] at each k-end (c the "
    "box's midpoint), linear in k between, both inequalities proven at the two k-ends (docs: "
    "hybridgen docs certify, step 5); or {method: hurwitz}: every coefficient of det(s I - Ar) and "
    "the Hurwitz determinants Delta_(n-1), Delta_(n-3), ... proven > 0 over the box for every k of "
    "its interval (Lienard-Chipart; docs: hybridgen docs certify, the Hurwitz test), which "
    "hybridgen.analysis.certify.recheck runs again"
)
SAMPLED_CERTIFICATE = (
    "P in the joint coordinates (dq, dq' / omega, tau_(k-1) / sigma) (the last for delay 1; `omega` "
    "is [omega, sigma]) as {P, slopes}: P(x) = P + sum_x (x - c) dP/dx over the box (x a boxed joint "
    "index or k, c the box's midpoint), P > 0 and P(x) - Phi^T P(x) Phi > 0 for the sampled loop's Phi "
    "over the box, k as one ball (docs: hybridgen docs certify, the sampled-data loop); or {method: "
    "hurwitz}: the Hurwitz test of det(w (I + Phi) - (Phi - I)) over the box (the Moebius map; "
    "docs: the refutation by the Moebius map), which hybridgen.analysis.certify.recheck runs again"
)


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _cross_check(lib, spec, leaves) -> None:
    """The C library's margin at each counterexample, beside the verified poles."""
    S = np.diag(spec.S)
    for leaf in leaves:
        c = leaf.get("counterexample")
        if not c:
            continue
        q = np.array(c["q"])
        kp, kv = np.array(spec.kp), np.array(spec.kv)
        if spec.loop == "sampled":
            Ke = np.zeros((len(S), len(S))) if spec.stiffness is None else c["k"] * spec.spring
            radius = lib.poles_sampled(
                q, S, kp, kv, np.array(spec.kf), Ke, spec.formulation, spec.period, spec.delay
            )[4]
            leaf["library_radius"] = float(radius)
            continue
        if spec.stiffness is None:
            margin = lib.poles(q, S, kp, kv, spec.formulation)[3]
        else:
            Ke = c["k"] * spec.spring
            margin = lib.poles_contact(q, S, kp, kv, np.array(spec.kf), Ke, spec.formulation)[3]
        leaf["library_margin"] = float(margin)


def _certify(args) -> int:
    from ..analysis import balls

    try:
        balls.require()
        import dask.distributed  # noqa: F401
        import scipy.linalg  # noqa: F401
    except (balls.MissingDependency, ImportError):
        print(
            f"hybridgen: error: certify needs {balls.INSTALL}",
            file=sys.stderr,
        )
        return 2
    require_plotting("certify")
    from ..analysis import certify

    started = time.perf_counter()
    arm = load_arm(args, warnings=False)
    file = gains_file(args, arm, {"--kp": args.kp, "--kv": args.kv, "--kf": args.kf})
    try:
        box, at = parse_box_at(args.box, args.at, arm)
        S = parse_selection(args.selection, arm)
        paper = arm.name == PAPER_ARM
        if file is None:
            kp = parse_values(args.kp or ("2500,400" if paper else "400"), arm.nq, "--kp", True)
            kv = parse_values(args.kv or ("300,30" if paper else "40"), arm.nq, "--kv", True)
            kf = parse_values(args.kf or "0", arm.nt, "--kf", False)
        else:
            kp, kv, kf = (tuple(getattr(file, k).tolist()) for k in ("kp", "kv", "kf"))
        if args.formulation not in ("original", "min_norm"):
            raise CertifyError(f"--formulation: {args.formulation} is not enclosed (original, min_norm)")
        if args.delay is not None and args.rate is None:
            raise CertifyError("--delay: give --rate too (the delay is of the sampled loop)")
        if args.stiffness is not None and all(x == 1.0 for x in S):
            raise CertifyError(
                "--stiffness: K_e = k diag(1 - S) is 0 when every task row is position-controlled; "
                "give --selection with a force-controlled row, or leave --stiffness out (free space)"
            )
        if args.formulation == "original" and arm.nq < arm.nt:
            raise CertifyError(
                "--formulation original: J^+ of an arm with fewer joints than task rows is not enclosed"
            )
    except CertifyError as exc:
        print(f"hybridgen: error: {exc}", file=sys.stderr)
        return 2
    joints = tuple(sorted(box))
    spec = certify.Spec(
        arm,
        args.formulation,
        S,
        kp,
        kv,
        kf,
        joints,
        tuple(box[j][0] for j in joints),
        tuple(box[j][1] for j in joints),
        tuple(float(v) for v in at),
        args.stiffness,
        args.min_width,
        "continuous" if args.rate is None else "sampled",
        args.rate,
        args.delay or 0,
    )
    try:
        certify.structural(spec)
    except certify.Refused as exc:
        print(f"hybridgen: error: --rate: {exc}", file=sys.stderr)
        return 2
    warn_arm(arm)  # once the arm and the options are accepted: a refusal stays one line
    if file is not None and file.force_damping.any():
        warn(
            f"hybridgen: note: --gains {file.path}: its force_damping is not certified "
            "(the enclosed law has kd = 0)"
        )
    if file is not None and file.force_filter:
        warn(
            f"hybridgen: note: --gains {file.path}: its force_filter is not certified "
            "(the enclosed law has no force filter)"
        )
    # per arm, as in stability and tune: one build/certify let an arm replace the last certificate
    out = Path(args.out) if args.out else Path("build/certify") / arm.name
    outdir.check(out, certify.KIND, args.force)
    hidden = out.parent / f".{out.name}.certify-journal.jsonl"
    journal = certify.Journal(hidden, spec.key())
    if not hidden.exists() and (out / "journal.jsonl").exists():
        try:  # a finished run of the same arguments: its journal is the state to resume from
            certify.Journal(out / "journal.jsonl", spec.key()).load()
            outdir.make_parent(out)
            shutil.copyfile(out / "journal.jsonl", hidden)
        except certify.JournalError:
            pass  # of other arguments: this run starts afresh and replaces it
    try:
        journal.load()
    except certify.JournalError as exc:
        print(f"hybridgen: error: {exc}", file=sys.stderr)
        return 2
    outdir.make_parent(out)  # the journal is written beside OUT from the first box on
    with tempfile.TemporaryDirectory() as tmp:
        try:
            lib, folder = library(
                args,
                arm,
                Path(tmp) / arm.name,
                CertifyError,
                "poles_sampled" if spec.loop == "sampled" else "poles_contact",
                arm_options(args),
            )
            lib_sha = _sha256(folder / f"{arm.name}.c")
        except CertifyError as exc:
            print(f"hybridgen: error: {exc}", file=sys.stderr)
            return 2
        gains = json.dumps({"kp": kp, "kv": kv, "kf": kf}, sort_keys=True).encode()
        hashes = {
            "arm": arm.sha256,
            "library (C source)": lib_sha,
            "gains": hashlib.sha256(gains).hexdigest(),
        }
        if file is not None:
            verdict = "" if file.status == "feasible" else f"; tune's verdict: {file.status}"
            hashes[f"gains file {file.path} ({file.uses(USES, FILTER_USE)}{verdict})"] = file.sha256
        client, cluster = certify.client_for(args.scheduler, args.workers)
        try:
            result = certify.run(spec, client, journal, progress.bar(), args.max_boxes, args.time_limit)
        except KeyboardInterrupt as exc:
            print(
                f"hybridgen: interrupted; {len(journal.records)} boxes are in {hidden}: rerun the same "
                "command to resume",
                file=sys.stderr,
            )
            return signals.exit_status(exc)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
        _cross_check(lib, spec, result["leaves"])
    wall = time.perf_counter() - started
    text = certify.report(spec, result, hashes, wall)
    boxes = [
        {
            key: leaf[key]
            for key in (
                "lower",
                "upper",
                "k",
                "status",
                "P",
                "omega",
                "rows",
                "reason",
                "counterexample",
                "library_margin",
                "library_radius",
            )
            if key in leaf
        }
        for leaf in result["leaves"]
    ]
    summary = {
        "arm": arm.name,
        "formulation": spec.formulation,
        "selection": list(S),
        "kp": kp,
        "kv": kv,
        "kf": kf,
        "gains_file": None if file is None else file.as_dict(file.uses(USES, FILTER_USE)),
        "joints": [f"q{j + 1}" for j in joints],
        "lower": list(spec.lower),
        "upper": list(spec.upper),
        "at": list(spec.at),
        "stiffness": spec.stiffness,
        "loop": spec.loop,
        "rate": spec.rate,
        "delay": spec.delay if spec.loop == "sampled" else None,
        "spring": None if spec.stiffness is None else "k diag(1 - S)",
        "min_width": spec.min_width,
        "fractions": certify.fractions(spec, result["leaves"]),
        "hashes": hashes,
        "wall_seconds": wall,
        "evaluated": result["evaluated"],
        "resumed": result["resumed"],
        "workers": result["workers"],
        "certificate": SAMPLED_CERTIFICATE if spec.loop == "sampled" else CONTINUOUS_CERTIFICATE,
        "boxes": boxes,
    }
    with outdir.replacing(out, certify.KIND, args.force) as staging:
        (staging / "report.md").write_text(text)
        (staging / "certify.json").write_text(json.dumps(summary, indent=1) + "\n")
        certify.figure(spec, result["leaves"], staging / "certify.png")
        shutil.copyfile(hidden, staging / "journal.jsonl")
    hidden.unlink(missing_ok=True)
    print(text, end="")
    print(f"hybridgen: wrote {out}/report.md, certify.json, certify.png, journal.jsonl")
    return 0


def _positive_int(text: str) -> int:
    return count(text)


def register(commands) -> None:
    cert = commands.add_parser(
        "certify",
        help="prove the frozen closed loop stable (or unstable) over a box of configurations, "
        "by branch and bound in ball arithmetic on Dask (hybridgen docs certify)",
    )
    add_arm(cert)
    cert.add_argument(
        "--formulation",
        required=True,
        type=str.lower,
        choices=["original", "min_norm"],
        help="the projection map (any case, as tune takes it)",
    )
    cert.add_argument(
        "--selection",
        default=None,
        help="the position-controlled task rows, e.g. 'y' or 'x,y,z', or as tune takes it, POS:FORCE "
        "('y:x'; FORCE: every other row) [default for an_hollerbach_2r: y]",
    )
    cert.add_argument(
        "--box",
        required=True,
        action="append",
        help="boxed joints, JOINT=LOW:HIGH, e.g. 'q2=1deg:179deg,q1=-10deg:10deg' (rad without a unit; "
        f"{JOINT_HELP}), within the joint limits; repeatable",
    )
    cert.add_argument(
        "--at",
        default=[],
        action="append",
        help=f"the other joints' values, JOINT=VALUE, e.g. 'q1=0,q3=20deg' ({JOINT_HELP}); repeatable "
        "[default: 0]",
    )
    cert.add_argument(
        "--stiffness",
        default=None,
        type=interval("N/m"),
        help="contact: k interval LO:HI (N/m), K_e = k diag(1 - S)",
    )
    cert.add_argument(
        "--rate",
        type=positive,
        default=None,
        help="control rate (Hz): certify the sampled-data loop at the period 1/rate (poles_sampled's, "
        "zero-order hold) instead of the continuous one [default: continuous time]",
    )
    cert.add_argument(
        "--delay",
        type=int,
        choices=[0, 1],
        default=None,
        help="with --rate: computation delay in periods (1: tau from the sample at kT acts over "
        "[(k+1)T, (k+2)T)) [default: 0]",
    )
    cert.add_argument("--kf", default=None, help="force gains (1 or NT values >= 0), in contact [default: 0]")
    cert.add_argument(
        "--kp",
        default=None,
        help="position gains, 1 or NQ values > 0 [default: the paper's for an_hollerbach_2r, else 400]",
    )
    cert.add_argument(
        "--kv",
        default=None,
        help="velocity gains, 1 or NQ values > 0 [default: the paper's for an_hollerbach_2r, else 40]",
    )
    add_gains(cert, "kp, kv and kf; its force_damping is not enclosed", "--kp, --kv, --kf")
    cert.add_argument(
        "--min-width",
        type=positive,
        default=2.0**-10,
        help="boxes whose widest normalized side is at most this are not split: undecided",
    )
    cert.add_argument(
        "--max-boxes", type=_positive_int, default=None, help="stop after this many boxes in all"
    )
    cert.add_argument(
        "--time-limit", type=positive, default=None, help="stop submitting boxes after this many seconds"
    )
    cert.add_argument(
        "--scheduler", default=None, help="ADDRESS of a running Dask scheduler [default: a LocalCluster]"
    )
    cert.add_argument("--workers", type=_positive_int, default=2, help="worker processes of the LocalCluster")
    cert.add_argument(
        "--library", default=None, help="an already generated folder of this arm (default: generate one)"
    )
    cert.add_argument(
        "--out",
        default=None,
        help=OUT_HELP
        + ": report.md, certify.json, certify.png and journal.jsonl [default: build/certify/<name>]",
    )
    add_force(cert)
    cert.set_defaults(run=_certify)
