"""What every command family shares: argument types, the arm argument and the URDF options."""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..analysis.stability import GainError
from ..base.resources import bundled_arm, bundled_arms, bundled_name

# --out DIR in every command that writes a folder: the folder itself (never OUT/<name>/). Only
# import and mjcf write one file, and say so: --out FILE (out_file). app.py names the metavars.
OUT_HELP = "the output folder itself: new, empty or an earlier output of this command"
FILE_OUT_HELP = "the one file to write (not a folder), whole or not at all"


def out_file(example: str):
    """argparse type of --out FILE: a file's path, never a folder (one may think --out is one,
    as in the other commands); the refusal suggests ``example`` (``model.xml``) inside it."""

    def path_of_a_file(text: str) -> Path:
        path = Path(text)
        if text.endswith(("/", "\\")) or path.is_dir():
            raise argparse.ArgumentTypeError(
                f"{text!r} is a folder; this command writes one file: name it (e.g. {path / example})"
            )
        return path

    return path_of_a_file


class MissingDependency(RuntimeError):
    """An optional dependency a command needs is not installed (one line: how to install it)."""


def extra_requirement(extra: str | None, module: str) -> str:
    """The requirement of ``module`` in the ``extra`` of hybridgen's metadata (``mujoco>=3.3,<5``;
    extra None: the core requirements), so the install command said is the one pyproject.toml
    declares."""
    from importlib import metadata

    try:
        for line in metadata.requires("hybridgen") or ():
            requirement, _, marker = line.partition(";")
            wanted = f'extra == "{extra}"' in marker if extra else not marker.strip()
            if wanted and requirement.strip().lower().startswith(module):
                name, _, spec = requirement.strip().partition(" ")
                return name + spec.strip("() ").replace(" ", "")
    except metadata.PackageNotFoundError:
        pass
    return module


def require(extra: str | None, module: str, command: str, purpose: str, system: str = "") -> None:
    """Refuse (:class:`MissingDependency`) before any work when ``module`` cannot be imported.
    extra None: a core requirement, missing only from an install made without its dependencies
    (pip's --no-deps) or changed since; the line says the requirement to install."""
    import importlib

    try:
        importlib.import_module(module)
    except ImportError:
        how = f"pip install 'hybridgen[{extra}]' (or pip install '{extra_requirement(extra, module)}')"
        if extra is None:
            how = f"pip install '{extra_requirement(None, module)}' (a dependency of hybridgen, missing here)"
        raise MissingDependency(f"{command} needs {purpose}: {how}{system}") from None


def require_plotting(command: str) -> None:
    """Every command that draws a figure calls this first: matplotlib is a core requirement, but an
    environment without it would otherwise end the whole run in a traceback at its first figure."""
    require(None, "matplotlib", command, "matplotlib (its figures)")


def offscreen_rendering_missing() -> str | None:
    """Why MuJoCo cannot render offscreen here (contact's frame.png), or None. MUJOCO_GL=osmesa
    (the default hybridgen sets) needs the OSMesa library; egl and glfw are left to MuJoCo."""
    import ctypes.util
    import os

    if os.environ.get("MUJOCO_GL", "osmesa") != "osmesa" or ctypes.util.find_library("OSMesa"):
        return None
    return "OSMesa is not installed (Debian: apt-get install libosmesa6; or set MUJOCO_GL=egl)"


def add_force(parser) -> None:
    parser.add_argument(
        "--force",
        action="store_true",
        help="replace an earlier output even where a file of it was edited by hand (the edit is lost)",
    )


def whole(minimum: int):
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


count, seed = whole(1), whole(0)


def real(text: str, minimum: float, strict: bool) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (value > minimum if strict else value >= minimum) or value == float("inf"):
        raise argparse.ArgumentTypeError(
            f"expected a finite number {'>' if strict else '>='} {minimum:g}, got {text!r}"
        )
    return value


def positive(text: str) -> float:
    return real(text, 0.0, strict=True)


def nonnegative(text: str) -> float:
    return real(text, 0.0, strict=False)


# What a local file that a bare bundled name could be mistaken for ends in: an arm file or a URDF.
ARM_SUFFIXES = (".yaml", ".yml", ".urdf", ".xml", ".xacro")


def _mistakable(path: Path) -> bool:
    """Whether a local file could be the arm a bare name was meant for: an arm file or a URDF by
    its suffix, an .xml only if its root is <robot> (mjcf's own output, <mujoco>, is no arm)."""
    if path.suffix.lower() not in ARM_SUFFIXES:
        return False
    if path.suffix.lower() != ".xml":
        return True
    from ..arm.urdf import robot_root

    return robot_root(path)


def _local_files_hint(path: Path) -> str:
    """'; did you mean ./x.yaml?' for an arm file or URDF beside ``path`` with its name and a
    suffix (``codegen pr2_l`` for pr2_l.yaml, the more so when a folder pr2_l/ is there), else ''."""
    local = sorted(p.name for p in path.parent.glob(f"{path.name}.*") if p.is_file() and _mistakable(p))
    return f"; did you mean {' or '.join(str(path.parent / name) for name in local)}?" if local else ""


def arm_path(text: str) -> Path:
    """An arm file's path, or the name of a bundled arm (``panda``): one rule for every command.

    A bare word (no folder separator, no suffix) that names a bundled arm is the bundled arm; a
    folder of that name never hides it (``codegen panda --out panda`` makes one), but a *file*
    of that name is ambiguous and refused with both readings; a local ``panda.yaml`` (or .urdf)
    is named in a note. Anything else is a path, and a folder is never an arm file.
    """
    path = Path(text)
    bare = "/" not in text and not path.suffix and text not in (".", "..")
    bundled = bundled_arm(text) if bare else None
    if bundled is not None:
        if path.is_file():
            raise argparse.ArgumentTypeError(
                f"{text!r} is both the file ./{text} and the bundled arm {text}: "
                f"write ./{text} for the file, or {bundled} for the bundled arm"
            )
        local = sorted(p.name for p in Path().glob(f"{text}.*") if _mistakable(p))
        if local:
            warn(
                f"hybridgen: note: {text} is the bundled arm {text}; for the local file write "
                + " or ".join(f"./{name}" for name in local)
            )
        return bundled
    if path.is_dir():
        hint = ""
        if (path / "manifest.json").is_file():
            hint = "; a generated kit is not an arm: give the arm file or URDF it was made from"
            made = _made_from(path / "manifest.json")
            hint += f" ({made})" if made else ""
        elif bundled_arm(path.name) is not None:
            hint = f"; the bundled arm is written {path.name} (without a folder)"
        else:
            hint = _local_files_hint(path)
        raise argparse.ArgumentTypeError(f"{text!r} is a folder, not an arm file{hint}")
    if path.exists() or not bare:
        return path
    names = [p.stem for p in bundled_arms()]
    same = [n for n in names if n.lower() == text.lower()]  # `mjcf Panda`: the names are lower case
    hint = f"; did you mean {same[0]}?" if same else _local_files_hint(path)
    raise argparse.ArgumentTypeError(
        f"{text!r} is neither a file nor a bundled arm ({', '.join(names)}){hint}"
    )


def typed_arm(args, arm=None) -> str:
    """The arm argument as a user types it again in another command: a bundled arm by its name
    (args.arm is its file inside the installed package by then), anything else as given; with
    ``arm``, followed by the options that read it (a URDF's --base, --tip, ...), without which
    a suggested command would fail on a URDF."""
    import shlex

    words = [bundled_name(args.arm) or str(args.arm)]
    if arm is not None and arm.source is not None:
        words += arm.source.options
    return shlex.join(words)


def _made_from(manifest: Path) -> str | None:
    """The arm argument a kit was generated from, as its manifest records the codegen command
    (``tiago.urdf --base base_link --tip tool``), or None if it does not say."""
    import json
    import shlex

    try:
        command = json.loads(manifest.read_text())["source"]["command"]
        words = shlex.split(command)[2:]  # after "hybridgen codegen"
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    return f"this one: {shlex.join(words)}" if words else None


def interval(unit: str):
    """argparse type of 'LO:HI' (or one value, LO = HI) with 0 < LO <= HI < inf, in ``unit``."""

    def parse(text: str) -> tuple[float, float]:
        lo, sep, hi = text.partition(":")
        try:
            k = (float(lo), float(hi if sep else lo))
        except ValueError:
            k = (float("nan"),) * 2
        if not (0 < k[0] <= k[1] < math.inf):
            why = " (inverted: LO > HI)" if k[0] > k[1] > 0 else ""
            raise argparse.ArgumentTypeError(f"expected LO:HI with 0 < LO <= HI ({unit}), got {text!r}{why}")
        return k

    return parse


def library(args, arm, into: Path, error: type[Exception], needs: str, options: dict | None = None):
    """(Library, its folder) a command works on: ``--library``, checked to be a generated folder
    of this arm that has the function ``needs`` (an older kit may not), or a fresh codegen of the
    arm into ``into`` with codegen's ``options`` (arm_options). Every refusal is one ``error`` line."""
    from ..kit.codegen import codegen
    from ..library.loader import load, other_output, read_manifest

    if not args.library:
        folder = codegen(args.arm, into, **(options or {}))
        return load(folder), folder
    folder = Path(args.library)
    try:
        manifest = read_manifest(folder)
    except (OSError, ValueError) as exc:
        raise error(f"--library {folder}: not a generated library folder ({exc})") from None
    other = other_output(folder)
    if other is not None:  # its manifest has no arm: 'generated from None' said nothing
        text, inner = other
        raise error(f"--library {text}" + (f"; the library it ran is {inner}: give that" if inner else ""))
    if manifest.get("arm_sha256") != arm.sha256:
        made_from = manifest.get("source", {}).get("file")
        if made_from != Path(args.arm).name:
            raise error(f"--library {folder} was generated from {made_from}, not from {typed_arm(args)}")
        # the same file name: most often the arm file reviewed and edited after that codegen
        recorded = str(manifest.get("arm_sha256"))[:12]
        raise error(
            f"--library {folder} was generated from another version of {made_from} (sha256 {recorded}..., "
            f"the file's now is {arm.sha256[:12]}...; edited since?): codegen it again into {folder}, "
            "or leave --library out to generate a fresh one"
        )
    if not any(f["name"] == needs for f in manifest["functions"]):
        raise error(f"--library {folder} has no {needs} (generated by an older hybridgen): run codegen again")
    try:
        return load(folder), folder
    except (OSError, ValueError) as exc:
        raise error(f"--library {folder}: {exc}") from None


def warn(line: str) -> None:
    print(line, file=sys.stderr)


def task_rows(text: str) -> tuple[str, ...]:
    """argparse type of --task: comma-separated rows of x,y,z,rx,ry,rz, at least one."""
    from ..arm.armfile import TASK_ROWS

    rows = tuple(row.strip() for row in text.split(","))
    if not all(rows) or not set(rows) <= set(TASK_ROWS):
        raise argparse.ArgumentTypeError(
            f"expected task rows from {','.join(TASK_ROWS)}, comma-separated, got {text!r}"
            + (" (leave --task out for all six)" if not text.strip() else "")
        )
    # as the arm file's task: each row once, in the order of x,y,z,rx,ry,rz (pass 17: a duplicate
    # or a swap was refused only by the arm file made from the URDF, "[as arm file]:11: task")
    ordered = tuple(sorted(set(rows), key=TASK_ROWS.index))
    if rows != ordered:
        raise argparse.ArgumentTypeError(
            f"each row once, in the order {','.join(TASK_ROWS)}: "
            f"write --task {','.join(ordered)} (got {text!r})"
        )
    return rows


def arm_options(args) -> dict:
    """--strict-inertia, and for a URDF --base/--tip/--task/--name (see hybridgen.arm.urdf)."""
    return {
        "strict_inertia": args.strict_inertia,
        "base": args.base,
        "tip": args.tip,
        "task": args.task,
        "name": args.name,
    }


def add_arm_options(parser) -> None:
    parser.add_argument(
        "--strict-inertia",
        action="store_true",
        help="make doubtful inertials (triangle inequality, rotational inertia without mass) errors",
    )
    parser.add_argument("--base", default=None, help="URDF: the base link of the arm")
    parser.add_argument("--tip", default=None, help="URDF: the tip link (the tool frame)")
    parser.add_argument(
        "--task",
        type=task_rows,
        default=None,
        help="URDF: task rows, comma-separated [default: x,y,z,rx,ry,rz]",
    )
    parser.add_argument(
        "--name", default=None, help="URDF: the C prefix [default: the robot's and the tip's names]"
    )


def arm_help() -> str:
    return (
        "arm file (YAML; hybridgen docs arm-file), a URDF (.urdf, with --base and --tip), or the name of "
        "a bundled arm (" + ", ".join(p.stem for p in bundled_arms()) + ")"
    )


def add_arm(parser, help: str | None = None) -> None:
    """The arm argument and its options, the same in every command that takes one arm."""
    parser.add_argument("arm", type=arm_path, help=help or arm_help())
    add_arm_options(parser)


def load_arm(args, warnings: bool = True):
    """The :class:`~hybridgen.arm.armfile.Arm` of ``args.arm`` with the shared options (a URDF's
    chain, task and name); its warnings go to stderr (unless ``warnings`` is false: a command
    that may still refuse the arm prints them with :func:`warn_arm` once it accepts it)."""
    from ..kit.codegen import load_arm as load

    arm = load(args.arm, **arm_options(args))
    if warnings:
        warn_arm(arm)
    return arm


def warn_arm(arm) -> None:
    for line in arm.warnings:
        warn(line)


@dataclass(frozen=True, eq=False)
class GainsFile:
    """The gains of a ``--gains FILE`` (the gains.yaml hybridgen tune writes, docs/tune.md), checked
    against the arm: kp, kv per joint (> 0), kf, force_damping per task row (>= 0), and where tune
    searched it (--force-filter) force_filter, the force filter's time constant (>= 0)."""

    path: Path
    sha256: str  # of the file's bytes
    status: str  # tune's verdict: feasible or infeasible
    kp: np.ndarray  # N m/rad or N/m
    kv: np.ndarray  # N m s/rad or N s/m
    kf: np.ndarray  # dimensionless
    force_damping: np.ndarray  # N s/m or N m s/rad
    tuned_for: tuple[float, int] | None  # tune's loop (rate in Hz, delay in periods), if recorded
    force_filter: float | None = None  # s, the controller's tau_f; None: the file gives none

    def describe(self, used: str, loop: tuple[float, int] | None, options: bool = True) -> str:
        """One line for a report: the file, its hash, what the command took from it and, where
        this run's ``loop`` (rate, delay; None: continuous time) is not the one tune chose the
        gains for, which that was (``options``: the command has --rate and --delay to run it):
        the same gains can be stable on one loop and not on the other."""
        verdict = "" if self.status == "feasible" else f", tune's verdict: {self.status}"
        line = f"gains from {self.path} (sha256 {self.sha256}{verdict}): {used}"
        if self.tuned_for is None or loop == self.tuned_for:
            return line
        rate, delay = self.tuned_for
        this = "continuous time" if loop is None else f"{loop[0]:g} Hz, delay {loop[1]}"
        how = f" (--rate {rate:g} --delay {delay})" if options else ""
        tuned = f"the loop sampled at {rate:g} Hz, delay {delay}{how}"
        return f"{line}; note: tuned for {tuned}, not this run's ({this})"

    def uses(self, used: str, filter_use: str) -> str:
        """``used`` (what a command takes from the file) and, where the file gives a force_filter,
        ``filter_use`` (what the command does with it)."""
        return used if self.force_filter is None else f"{used}; {filter_use}"

    def as_dict(self, used: str) -> dict:
        return {
            "file": str(self.path),
            "sha256": self.sha256,
            "status": self.status,
            "used": used,
            **{k: getattr(self, k).tolist() for k in GAINS_FILE_KEYS},
            **({} if self.force_filter is None else {FILTER_KEY: self.force_filter}),
        }


# The gains of the file, their length (per joint or per task row) and the least value each takes.
GAINS_FILE_KEYS = {
    "kp": ("nq", 0.0, True),
    "kv": ("nq", 0.0, True),
    "kf": ("nt", 0.0, False),
    "force_damping": ("nt", 0.0, False),
}
# tune --force-filter's one more key: the force filter's time constant tau_f (s, >= 0; 0: off).
FILTER_KEY = "force_filter"


def add_gains(parser, uses: str, instead: str = "") -> None:
    """--gains FILE, the same on every command that takes one; ``uses``: what it takes from the
    file, ``instead``: the options it replaces (given together: refused)."""
    parser.add_argument(
        "--gains",
        type=Path,
        default=None,
        metavar="FILE",
        help=f"a gains.yaml of hybridgen tune for this arm: its {uses}"
        + (f" (not with {instead})" if instead else ""),
    )


def _gain_values(data: dict, key: str, n: int, least: float, strict: bool, where: str) -> np.ndarray:
    value = data[key]
    values = value if isinstance(value, list) else [value]
    if len(values) == 1:
        values = values * n  # a scalar (or one value) is every joint's or row's, as --kp 400 is
    sign = ">" if strict else ">="
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        raise GainError(f"{where}: {key} must be numbers, got {value!r}")
    if len(values) != n:
        raise GainError(f"{where}: {key} has {len(values)} values, expected 1 or {n}")
    bad = [v for v in values if not (math.isfinite(v) and (v > least if strict else v >= least))]
    if bad:
        raise GainError(f"{where}: {key} must be finite and {sign} {least:g}, got {bad[0]!r}")
    return np.array(values, float)


def _filter_value(data: dict, where: str) -> float | None:
    """The file's force_filter (s), None where it has none; a number >= 0, finite, or refused."""
    if FILTER_KEY not in data:
        return None
    value = data[FILTER_KEY]
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not (0 <= value < math.inf):
        raise GainError(f"{where}: {FILTER_KEY} must be one finite number >= 0 (s), got {value!r}")
    return float(value)


def gains_file(
    args, arm, given: dict[str, object], given_filter: dict[str, object] | None = None
) -> GainsFile | None:
    """The ``--gains`` file of ``args`` for ``arm`` (None without one), refused in one
    :class:`GainError` line when it is unreadable, made for another arm (name and sha256 of the
    arm file, which tune records), of the wrong length, sign or not finite, or when one of the
    options ``given`` (option -> its value, None if not given) is given too, or one of
    ``given_filter`` where the file gives a force_filter."""
    import hashlib

    import yaml

    if args.gains is None:
        return None
    path = Path(args.gains)
    where = f"--gains {path}"
    clash = [option for option, value in given.items() if value is not None]
    if clash:
        raise GainError(f"{where}: not with {' and '.join(clash)} (the file gives the gains)")
    try:
        raw = path.read_bytes()
        data = yaml.safe_load(raw.decode("utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise GainError(f"{where}: cannot read it ({str(exc).splitlines()[0]})") from None
    if not isinstance(data, dict) or not all(key in data for key in GAINS_FILE_KEYS):
        keys = ", ".join(GAINS_FILE_KEYS)
        raise GainError(f"{where}: not a gains file (needs {keys}; see hybridgen docs tune)")
    if "arm_sha256" not in data:
        raise GainError(f"{where}: records no arm_sha256 (an older hybridgen tune): run tune again")
    if data.get("arm") != arm.name:
        raise GainError(
            f"{where} was made for the arm {data.get('arm')!r}, not {arm.name}: run tune on this arm"
        )
    if data["arm_sha256"] != arm.sha256:
        raise GainError(
            f"{where} was made for another arm file of {arm.name} (sha256 {str(data['arm_sha256'])[:12]}..., "
            f"this one's {arm.sha256[:12]}...): run tune on this arm"
        )
    values = {
        key: _gain_values(data, key, getattr(arm, n), least, strict, where)
        for key, (n, least, strict) in GAINS_FILE_KEYS.items()
    }
    force_filter = _filter_value(data, where)
    clash = [option for option, value in (given_filter or {}).items() if value is not None]
    if clash and force_filter is not None:
        raise GainError(f"{where}: not with {' and '.join(clash)} (the file gives the {FILTER_KEY})")
    status = str(data.get("status", "unknown"))
    settings = data.get("settings") if isinstance(data.get("settings"), dict) else {}
    rate, delay = settings.get("rate"), settings.get("delay")
    tuned_for = (float(rate), int(delay)) if isinstance(rate, (int, float)) and delay in (0, 1) else None
    return GainsFile(
        path,
        hashlib.sha256(raw).hexdigest(),
        status,
        **values,
        tuned_for=tuned_for,
        force_filter=force_filter,
    )
