"""Stage 1 of the pipeline: an arm file (YAML) -> a validated, immutable :class:`Arm`.

Every other stage reads only the :class:`Arm` returned here. The file format,
units and conventions are documented in docs/arm-file.md.

One joint model serves every convention: joint i is a fixed ``origin`` (parent link
frame -> joint frame), a motion about (revolute) or along (prismatic) the unit ``axis`` of
the joint frame, then a fixed ``link`` transform to the link frame in which the inertials
are given. ``convention: urdf`` files give ``origin`` and ``axis`` (``link`` is the
identity); a DH table is turned into the same three pieces here, at load time:
- standard: Rz(theta+q) Tz(d+q) Tx(a) Rx(alpha) = [Rz(theta) Tz(d)] motion [Tx(a) Rx(alpha)],
- modified: Rx(alpha) Tx(a) Rz(theta+q) Tz(d+q) = [Rx(alpha) Tx(a) Rz(theta) Tz(d)] motion,
both with axis z (Rz and Tz commute, so the motion can be moved past the fixed Rz Tz).
"""

from __future__ import annotations

import difflib
import hashlib
import keyword
import math
import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import yaml

from ..base.resources import bundled_name
from .expr import ExpressionError, evaluate

TASK_ROWS = ("x", "y", "z", "rx", "ry", "rz")
MAX_JOINTS = 12
# An angle written without a unit is refused above this (2 pi and a margin for rounded
# values such as 6.2832): no joint offset, twist or limit needs more, and 7 or 90 are degrees.
MAX_RADIANS = 2 * math.pi + 1e-3
C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if "
    "inline int long register restrict return short signed sizeof static struct switch typedef "
    "union unsigned void volatile while _Bool _Complex _Imaginary".split()
)
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
CONVENTIONS = ("standard", "modified", "urdf")
_TOP_FIELDS = {
    "name",
    "convention",
    "gravity",
    "task",
    "base",
    "tool",
    "joints",
    "strict_inertia",
    "damping",
    "inertia_data",
    "imported_from",
}
# imported_from: the URDF chain hybridgen import read (the file's base name and sha256, the base
# and tip links), so that a kit generated from the arm file still says which robot it is.
_IMPORTED_FIELDS = {"urdf", "sha256", "base_link", "tip_link"}
# inertia_data: "rigid" (the default: full tensors of rigid bodies) or "planar" (only Izz of
# each link, as a planar arm's published data gives it: exact for motion about z alone).
INERTIA_DATA = ("rigid", "planar")
_TOP_REQUIRED = {"name", "convention", "gravity", "task", "joints"}
_COMMON_JOINT_FIELDS = {
    "type",
    "name",
    "limits",
    "effort",
    "velocity",
    "mass",
    "com",
    "inertia",
    "inertia_rpy",
    "armature",
}
_JOINT_FIELDS = {
    "dh": _COMMON_JOINT_FIELDS | {"a", "alpha", "d", "theta"},
    "urdf": _COMMON_JOINT_FIELDS | {"origin", "axis"},
}
_JOINT_REQUIRED = {"dh": {"type", "a", "alpha", "d", "theta"}, "urdf": {"type", "axis"}}
_JOINT_TYPES = {"dh": ("revolute", "prismatic"), "urdf": ("revolute", "continuous", "prismatic")}
_FRAME_FIELDS = {"xyz", "rpy"}
_DAMPING_FIELDS = {"lambda_max", "threshold"}
# An axis is accepted as unit when its norm is within this of 1 (URDF files print axes with
# a few digits, e.g. 0.7071); it is then normalised.
AXIS_UNIT_TOL = 1e-6


def valid_name(name: str) -> bool:
    """A C identifier that is neither a C nor a Python keyword (the ctypes loader uses it)."""
    return bool(_IDENTIFIER.match(name)) and name not in C_KEYWORDS and not keyword.iskeyword(name)


class ArmFileError(ValueError):
    """A malformed arm file: names the file, the field path and, where known, the line."""

    def __init__(self, file: str, field: str, message: str, line: int | None = None):
        self.file, self.field, self.message, self.line = file, field, message, line
        where = f"{file}:{line}" if line is not None else file
        super().__init__(f"{where}: {field}: {message}" if field else f"{where}: {message}")


@dataclass(frozen=True)
class Frame:
    """A fixed transform: translation ``xyz`` (m), then URDF fixed-axis ``rpy`` (rad)."""

    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)


def cos_sin(angle: float) -> tuple[float, float]:
    """cos and sin of ``angle``; exact 0 and +-1 for a multiple of pi/2 (up to its rounding),
    where math.cos(pi/2) = 6.1e-17 would otherwise be kept as a factor in every expression of
    the chain built from the joints' fixed transforms (the Panda's kernels: a third of their
    operations)."""
    quarter = round(angle / (math.pi / 2))
    if abs(angle - quarter * math.pi / 2) <= 4 * 2.220446049250313e-16 * max(1.0, abs(angle)):
        return ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))[quarter % 4]
    return math.cos(angle), math.sin(angle)


def _rx(a):
    c, s = cos_sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = cos_sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def _rz(a):
    c, s = cos_sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def rpy_matrix(rpy) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return _rz(rpy[2]) @ _ry(rpy[1]) @ _rx(rpy[0])


def _homogeneous(rotation=None, xyz=(0.0, 0.0, 0.0)) -> np.ndarray:
    out = np.eye(4)
    if rotation is not None:
        out[:3, :3] = rotation
    out[:3, 3] = xyz
    return out


def frame_matrix(frame: Frame) -> np.ndarray:
    """The 4x4 transform of a :class:`Frame`: translate by ``xyz``, then rotate by ``rpy``."""
    return _homogeneous(rpy_matrix(frame.rpy), frame.xyz)


def _frozen(array) -> np.ndarray:
    array = np.array(array, dtype=float)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class Joint:
    type: str  # "revolute" | "prismatic" (a continuous joint is revolute without limits)
    origin: np.ndarray  # 4x4, parent link frame -> joint frame at q = 0
    axis: np.ndarray  # unit 3-vector in the joint frame: rotation axis or direction of travel
    link: np.ndarray  # 4x4, joint frame after the motion -> link frame (identity for urdf)
    limits: tuple[float, float] | None
    mass: float
    com: tuple[float, float, float]  # link frame (m)
    inertia: tuple[float, float, float, float, float, float]  # Ixx Iyy Izz Ixy Iyz Ixz about com, link axes
    armature: float
    name: str | None = None
    effort: float | None = (
        None  # N m or N, the largest |tau| the actuator gives (URDF <limit effort>); None: no limit
    )
    velocity: float | None = None  # rad/s or m/s, the largest |qd| (URDF <limit velocity>)
    dh: tuple[float, float, float, float] | None = (
        None  # (a, alpha, d, theta) of a DH file, for reference only
    )

    @property
    def revolute(self) -> bool:
        return self.type == "revolute"

    def inertia_matrix(self) -> np.ndarray:
        xx, yy, zz, xy, yz, xz = self.inertia
        return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


@dataclass(frozen=True)
class Damping:
    """Schedule of the damped formulation: lambda^2 = lambda_max^2 (1 - (sigma / threshold)^2)
    below the threshold on the smallest singular value sigma of the selected rows of J, else 0.

    Defaults: a threshold of 0.05 (m/rad for position rows, rad/rad for orientation rows)
    leaves the usual workspace of a ~1 m arm (sigma of order 0.1 to 1) undamped, i.e. exactly
    MIN_NORM, and lambda_max = threshold makes the gain sigma / (sigma^2 + lambda^2) = sigma /
    threshold^2 grow monotonically up to its value 1 / threshold at the threshold: the
    damped map never amplifies an error more than the undamped one does at the threshold
    (any lambda_max >= threshold does; a smaller one peaks above 1 / threshold).
    """

    lambda_max: float = 0.05
    threshold: float = 0.05


def dh_joint_frames(convention: str, a: float, alpha: float, d: float, theta: float):
    """(origin, link) of a DH row: the fixed parts before and after the motion about/along z."""
    if convention == "standard":
        return _homogeneous(_rz(theta), (0.0, 0.0, d)), _homogeneous(_rx(alpha), (a, 0.0, 0.0))
    rotation = _rx(alpha) @ _rz(theta)
    return _homogeneous(
        rotation, _rx(alpha) @ np.array([a, 0.0, 0.0]) + rotation @ np.array([0.0, 0.0, d])
    ), np.eye(4)


def _tensor6(matrix) -> tuple[float, ...]:
    return (matrix[0, 0], matrix[1, 1], matrix[2, 2], matrix[0, 1], matrix[1, 2], matrix[0, 2])


@dataclass(frozen=True)
class Source:
    """The file an arm was read from, as the generated files record it: its base name only (never
    its folder, so they are the same on every machine) and the sha256 of its bytes; for a URDF
    the chain's ``base_link`` and ``tip_link``. ``options``: the command-line options that read
    the arm from the file again (``--base``, ``--tip``, ``--task``, ``--name``,
    ``--strict-inertia``), as given."""

    file: str
    sha256: str
    base_link: str | None = None
    tip_link: str | None = None
    options: tuple[str, ...] = ()


@dataclass(frozen=True)
class Imported:
    """Where ``hybridgen import`` took an arm file from: the URDF (base name, sha256) and its chain."""

    urdf: str
    sha256: str
    base_link: str
    tip_link: str


@dataclass(frozen=True, eq=False)
class Arm:
    name: str
    convention: str  # "standard" | "modified"
    gravity: tuple[float, float, float]
    task: tuple[str, ...]
    base: Frame
    tool: Frame
    joints: tuple[Joint, ...]
    sha256: str  # of the file's bytes
    damping: Damping = Damping()
    warnings: tuple[str, ...] = ()  # one line each, ``file:line: field: warning: message``
    source: Source | None = None  # None: parsed from bytes without a file (:func:`parse`)
    imported_from: Imported | None = None  # the arm file's imported_from (hybridgen import's)

    @property
    def nq(self) -> int:
        return len(self.joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint i's name: the one the file gives (a URDF's joint name), else ``q<i+1>``; all
        ``q<i+1>`` if the names given are not unique once completed so (a model needs unique names)."""
        names = tuple(j.name or f"q{i + 1}" for i, j in enumerate(self.joints))
        return names if len(set(names)) == len(names) else tuple(f"q{i + 1}" for i in range(self.nq))

    @property
    def nt(self) -> int:
        return len(self.task)

    @property
    def task_indices(self) -> tuple[int, ...]:
        """Rows of the full 6-row ``[v; w]`` twist kept by ``task``."""
        return tuple(TASK_ROWS.index(row) for row in self.task)


_IDLE_SAMPLES = 8  # configurations of the idle-row check (a seeded sample: the same note every run)


def _idle_rows(joints, base: Frame, tool: Frame, task) -> list[str]:
    """The task rows whose row of the geometric Jacobian [v; w] is zero at every one of
    _IDLE_SAMPLES configurations (within the limits, else +-pi): rows no joint moves (a leg whose
    joints all turn about x has no x motion). Numeric forward kinematics, as hybridgen.symbolic
    builds it, here only to tell the user."""
    rng = np.random.default_rng(0)
    rows = np.zeros(6)
    for _ in range(_IDLE_SAMPLES):
        frame, axes, origins, kinds = frame_matrix(base), [], [], []
        for joint in joints:
            low, high = joint.limits if joint.limits is not None else (-math.pi, math.pi)
            qi = rng.uniform(max(low, -math.pi), min(high, math.pi)) if high > low else low
            frame = frame @ joint.origin
            axis = frame[:3, :3] @ joint.axis
            axes.append(axis)
            origins.append(frame[:3, 3].copy())
            kinds.append(joint.revolute)
            if joint.revolute:
                k = np.array(joint.axis, dtype=float)
                skew = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
                motion = _homogeneous(np.eye(3) + math.sin(qi) * skew + (1 - math.cos(qi)) * skew @ skew)
            else:
                motion = _homogeneous(None, qi * np.array(joint.axis, dtype=float))
            frame = frame @ motion @ joint.link
        tip = (frame @ frame_matrix(tool))[:3, 3]
        for axis, origin, revolute in zip(axes, origins, kinds):
            column = np.concatenate([np.cross(axis, tip - origin), axis] if revolute else [axis, np.zeros(3)])
            rows = np.maximum(rows, np.abs(column))
    scale = max(1.0, float(rows.max()))
    return [row for row in task if rows[TASK_ROWS.index(row)] <= 1e-12 * scale]


def load(path: str | Path, strict_inertia: bool = False) -> Arm:
    """Read and validate an arm file; raises :class:`ArmFileError` on any defect.

    Physically doubtful but usable inertials (see :meth:`_Reader.check_inertia`) are
    returned in ``Arm.warnings``; ``strict_inertia`` (or the file's ``strict_inertia: true``)
    makes them errors."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ArmFileError(str(path), "", f"cannot read: {exc.strerror}") from exc
    arm = parse(data, _shown(path), strict_inertia)
    options = ("--strict-inertia",) if strict_inertia else ()
    return replace(arm, source=Source(path.name, arm.sha256, options=options))


def _shown(path: Path) -> str:
    """How messages name the arm file: a bundled one as such (its path inside site-packages says
    nothing to a user who typed `panda`), any other by its path."""
    return f"bundled {path.name}" if bundled_name(path) else str(path)


def parse(
    data: bytes, file: str = "<arm>", strict_inertia: bool = False, task_origin: str | None = None
) -> Arm:
    """Validate the bytes of an arm file; ``file`` only names it in messages. ``task_origin``:
    where the task rows came from when not from the file's own line (a URDF's --task), for the
    note on more task rows than joints."""
    reader = _Reader(file, strict_inertia, task_origin)
    try:
        text = data.decode("utf-8")
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except UnicodeDecodeError as exc:
        raise ArmFileError(file, "", "not UTF-8 text") from exc
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        problem = getattr(exc, "problem", None) or str(exc)
        raise ArmFileError(file, "", f"not valid YAML: {problem}", line) from exc
    if root is None:
        raise ArmFileError(file, "", "the file is empty")
    return reader.arm(root, hashlib.sha256(data).hexdigest())


class _Reader:
    """Walks the composed YAML node tree, so every error can name its line."""

    def __init__(self, file: str, strict_inertia: bool = False, task_origin: str | None = None):
        self.file = file
        self.task_origin = task_origin
        self.seen: set[int] = set()
        self.strict_inertia = strict_inertia
        self.warnings: list[str] = []
        self.planar = False

    def doubt(self, field: str, message: str, node: yaml.Node | None = None):
        """A defect that real, published data has: an error only with strict_inertia."""
        if self.strict_inertia:
            self.fail(field, f"{message} (an error with strict_inertia)", node)
        where = f"{self.file}:{node.start_mark.line + 1}" if node is not None else self.file
        self.warnings.append(
            f"{where}: {field}: warning: {message} (kept as given; strict_inertia makes it an error)"
        )

    def fail(self, field: str, message: str, node: yaml.Node | None = None):
        line = node.start_mark.line + 1 if node is not None else None
        raise ArmFileError(self.file, field, message, line)

    def _visit(self, node: yaml.Node, field: str):
        # An alias re-uses a node; arm files never need one, and refusing them
        # stops "billion laughs" files from expanding without bound.
        if id(node) in self.seen:
            self.fail(field, "YAML aliases are not allowed in arm files", node)
        self.seen.add(id(node))

    def mapping(self, node, field, allowed, required) -> dict[str, yaml.Node]:
        self._visit(node, field)
        if not isinstance(node, yaml.MappingNode):
            self.fail(field, "expected a mapping of fields", node)
        out: dict[str, yaml.Node] = {}
        for key, value in node.value:
            name = self.scalar(key, field)
            where = f"{field}.{name}" if field else str(name)
            if not isinstance(name, str) or name not in allowed:
                hint = difflib.get_close_matches(str(name), sorted(allowed), n=1)
                extra = f" (did you mean '{hint[0]}'?)" if hint else ""
                self.fail(where, f"unknown field{extra}; allowed: {', '.join(sorted(allowed))}", key)
            if name in out:
                self.fail(where, "field given twice", key)
            out[name] = value
        for name in sorted(required - out.keys()):
            self.fail(f"{field}.{name}" if field else name, "missing required field", node)
        return out

    def sequence(self, node, field) -> list[yaml.Node]:
        self._visit(node, field)
        if not isinstance(node, yaml.SequenceNode):
            self.fail(field, "expected a list", node)
        return list(node.value)

    def scalar(self, node, field):
        self._visit(node, field)
        if not isinstance(node, yaml.ScalarNode):
            self.fail(field, "expected a single value", node)
        return yaml.SafeLoader("").construct_object(node)

    def string(self, node, field, choices=None) -> str:
        value = self.scalar(node, field)
        if not isinstance(value, str):
            self.fail(field, f"expected text, got {value!r}", node)
        if choices is not None and value not in choices:
            self.fail(field, f"{value!r} is not one of: {', '.join(choices)}", node)
        return value

    def number(self, node, field, minimum=None, angle=False) -> float:
        """A number or an expression; an ``angle`` may carry a unit (``-90 deg``) and, without
        one, must not exceed 2 pi in magnitude (a larger value is almost surely degrees)."""
        value = self.scalar(node, field)
        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            self.fail(field, f"expected a number or an expression of numbers and pi, got {value!r}", node)
        try:
            number, unit = evaluate(value, units=angle) if isinstance(value, str) else (float(value), None)
        except ExpressionError as exc:
            self.fail(field, str(exc), node)
        if not math.isfinite(number):
            self.fail(field, f"{value!r} is not finite", node)
        if minimum is not None and number < minimum:
            self.fail(field, f"must be >= {minimum}, got {number!r}", node)
        if angle and unit is None and abs(number) > MAX_RADIANS:
            self.fail(
                field,
                f"{value!r} is more than 2 pi radians and looks like degrees: write "
                f"'{value} deg', or radians ({math.radians(number):.6g}); angles are in radians "
                "unless they end with 'deg'",
                node,
            )
        return number

    def positive(self, node, field) -> float:
        number = self.number(node, field)
        if not number > 0:
            self.fail(field, f"must be > 0, got {number!r}", node)
        return number

    def vector(self, node, field, n, minimum=None, angle=False) -> tuple[float, ...]:
        items = self.sequence(node, field)
        if len(items) != n:
            self.fail(field, f"expected {n} numbers, got {len(items)}", node)
        return tuple(self.number(item, f"{field}[{i}]", minimum, angle) for i, item in enumerate(items))

    def frame(self, node, field) -> Frame:
        fields = self.mapping(node, field, _FRAME_FIELDS, set())
        xyz = self.vector(fields["xyz"], f"{field}.xyz", 3) if "xyz" in fields else (0.0,) * 3
        rpy = self.vector(fields["rpy"], f"{field}.rpy", 3, angle=True) if "rpy" in fields else (0.0,) * 3
        return Frame(xyz, rpy)

    def boolean(self, node, field) -> bool:
        value = self.scalar(node, field)
        if not isinstance(value, bool):
            self.fail(field, f"expected true or false, got {value!r}", node)
        return value

    def arm(self, root, sha256) -> Arm:
        top = self.mapping(root, "", _TOP_FIELDS, _TOP_REQUIRED)
        name = self.string(top["name"], "name")
        if not valid_name(name):
            self.fail("name", f"{name!r} is not a valid C identifier (or is a keyword)", top["name"])
        if "strict_inertia" in top:
            self.strict_inertia |= self.boolean(top["strict_inertia"], "strict_inertia")
        self.planar = "inertia_data" in top and (
            self.string(top["inertia_data"], "inertia_data", INERTIA_DATA) == "planar"
        )
        convention = self.string(top["convention"], "convention", CONVENTIONS)
        gravity = self.vector(top["gravity"], "gravity", 3)
        task = self.task(top["task"])
        joint_nodes = self.sequence(top["joints"], "joints")
        if not 1 <= len(joint_nodes) <= MAX_JOINTS:
            self.fail("joints", f"an arm has 1 to {MAX_JOINTS} joints, got {len(joint_nodes)}", top["joints"])
        joints = tuple(self.joint(node, f"joints[{i}]", convention) for i, node in enumerate(joint_nodes))
        base = self.frame(top["base"], "base") if "base" in top else Frame()
        tool = self.frame(top["tool"], "tool") if "tool" in top else Frame()
        damping = self.damping(top["damping"]) if "damping" in top else Damping()
        if self.planar:
            self.warnings.append(
                f"{self.file}:{top['inertia_data'].start_mark.line + 1}: inertia_data: note: planar data as "
                "the file says (only each link's Izz): exact for motion about z, not a rigid body's tensor "
                "in 3D"
            )
        if len(task) > len(joints):
            where = self.task_origin or f"{self.file}:{top['task'].start_mark.line + 1}: task"
            self.warnings.append(
                f"{where}: note: {len(task)} task rows for {len(joints)} joints: more task rows than "
                f"joints, so the task cannot be met everywhere (no configuration reaches every row's "
                f"target at once; at most {len(joints)} rows can be position-controlled independently)"
            )
        idle = _idle_rows(joints, base, tool, task)
        if idle:
            where = self.task_origin or f"{self.file}:{top['task'].start_mark.line + 1}: task"
            rows = ", ".join(idle)
            self.warnings.append(
                f"{where}: note: task row{'s' if len(idle) > 1 else ''} {rows}: no joint moves the tool "
                f"along {'them' if len(idle) > 1 else 'it'} at any of {_IDLE_SAMPLES} sampled "
                "configurations (its row of J is zero), so it can be neither position- nor "
                "force-controlled; leave it out of the task"
            )
        imported = None
        if "imported_from" in top:
            f = self.mapping(top["imported_from"], "imported_from", _IMPORTED_FIELDS, _IMPORTED_FIELDS)
            imported = Imported(**{key: self.string(f[key], f"imported_from.{key}") for key in sorted(f)})
        return Arm(
            name,
            convention,
            gravity,
            task,
            base,
            tool,
            joints,
            sha256,
            damping,
            tuple(self.warnings),
            imported_from=imported,
        )

    def damping(self, node) -> Damping:
        f = self.mapping(node, "damping", _DAMPING_FIELDS, set())
        return Damping(**{key: self.positive(f[key], f"damping.{key}") for key in sorted(f)})

    def task(self, node) -> tuple[str, ...]:
        rows = tuple(
            self.string(item, f"task[{i}]", TASK_ROWS) for i, item in enumerate(self.sequence(node, "task"))
        )
        if not rows:
            self.fail("task", "at least one task row is needed", node)
        if len(set(rows)) != len(rows):
            self.fail("task", f"duplicate rows in {list(rows)}", node)
        if list(rows) != sorted(rows, key=TASK_ROWS.index):
            self.fail("task", f"rows must follow the order {' '.join(TASK_ROWS)}, got {list(rows)}", node)
        return rows

    def joint(self, node, field, convention) -> Joint:
        style = "urdf" if convention == "urdf" else "dh"
        f = self.mapping(node, field, _JOINT_FIELDS[style], _JOINT_REQUIRED[style])
        kind = self.string(f["type"], f"{field}.type", _JOINT_TYPES[style])
        dh = None
        if style == "dh":
            dh = tuple(
                self.number(f[key], f"{field}.{key}", angle=key in ("alpha", "theta"))
                for key in ("a", "alpha", "d", "theta")
            )
            origin, link = dh_joint_frames(convention, *dh)
            axis = np.array([0.0, 0.0, 1.0])
        else:
            origin = frame_matrix(self.frame(f["origin"], f"{field}.origin")) if "origin" in f else np.eye(4)
            link, axis = np.eye(4), self.axis(f["axis"], f"{field}.axis")
        limits = None
        if "limits" in f:
            if kind == "continuous":
                self.fail(
                    f"{field}.limits", "a continuous joint has no limits (use type: revolute)", f["limits"]
                )
            limits = self.vector(f["limits"], f"{field}.limits", 2, angle=kind != "prismatic")
            if limits[0] >= limits[1]:
                self.fail(f"{field}.limits", f"min must be below max, got {list(limits)}", f["limits"])
        name = self.string(f["name"], f"{field}.name") if "name" in f else None
        effort, velocity = (
            self.positive(f[key], f"{field}.{key}") if key in f else None for key in ("effort", "velocity")
        )
        mass = self.number(f["mass"], f"{field}.mass", 0.0) if "mass" in f else 0.0
        com = self.vector(f["com"], f"{field}.com", 3) if "com" in f else (0.0,) * 3
        inertia = self.vector(f["inertia"], f"{field}.inertia", 6) if "inertia" in f else (0.0,) * 6
        if (
            "inertia_rpy" in f
        ):  # the tensor's axes, rotated from the link frame's (URDF <inertial><origin rpy>)
            rotation = rpy_matrix(self.vector(f["inertia_rpy"], f"{field}.inertia_rpy", 3))
            xx, yy, zz, xy, yz, xz = inertia
            inertia = _tensor6(rotation @ np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]) @ rotation.T)
        armature = self.number(f["armature"], f"{field}.armature", 0.0) if "armature" in f else 0.0
        joint = Joint(
            "prismatic" if kind == "prismatic" else "revolute",
            _frozen(origin),
            _frozen(axis),
            _frozen(link),
            limits,
            mass,
            com,
            tuple(float(v) for v in inertia),
            armature,
            name,
            effort,
            velocity,
            dh,
        )
        self.check_inertia(joint, field, f.get("inertia"))
        return joint

    def axis(self, node, field) -> np.ndarray:
        axis = np.array(self.vector(node, field, 3))
        norm = float(np.linalg.norm(axis))
        if abs(norm - 1.0) > AXIS_UNIT_TOL:
            self.fail(field, f"must be a unit vector, got {axis.tolist()} (norm {norm:.6g})", node)
        return axis / norm

    def check_inertia(self, joint: Joint, field, node):
        """A rigid body's inertia about its centre of mass is positive semidefinite (an error
        otherwise). Its principal moments obey the triangle inequality, and a body without mass
        has no rotational inertia; published reduced models break both on purpose (only the
        moment about the joint axis is identified, e.g. the Puma 560's link 1, or only Izz of a
        planar arm), so those two are warnings unless strict_inertia."""
        moments = np.linalg.eigvalsh(joint.inertia_matrix())
        scale = max(1.0, float(np.max(np.abs(moments))))
        slack = 1e-12 * scale  # rounding of the eigenvalue solver, relative to the largest moment
        where = f"{field}.inertia"
        if moments[0] < -slack:
            self.fail(where, f"not positive semidefinite (principal moments {moments.tolist()})", node)
        if self.planar:
            xx, yy, _, xy, yz, xz = joint.inertia
            if any((xx, yy, xy, yz, xz)):
                self.fail(where, "inertia_data: planar gives only Izz: [0, 0, Izz, 0, 0, 0]", node)
            if self.strict_inertia:
                self.fail(
                    where, "planar data (Izz only) is no rigid body's tensor (an error with strict_inertia)"
                )
        elif moments[2] > moments[0] + moments[1] + slack:
            self.doubt(
                where,
                f"principal moments {moments.tolist()} violate the triangle inequality "
                "(no rigid body has them)",
                node,
            )
        if joint.mass == 0 and moments[2] > 0:
            self.doubt(where, "a link without mass has rotational inertia", node)
