"""Stage 1 of the pipeline: an arm file (YAML) -> a validated, immutable :class:`Arm`.

Every other stage reads only the :class:`Arm` returned here. The file format,
units and conventions are documented in README.md ("The arm file").
"""
from __future__ import annotations

import difflib
import hashlib
import keyword
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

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
_TOP_FIELDS = {"name", "convention", "gravity", "task", "base", "tool", "joints", "damping"}
_TOP_REQUIRED = {"name", "convention", "gravity", "task", "joints"}
_JOINT_FIELDS = {"type", "a", "alpha", "d", "theta", "limits", "mass", "com", "inertia", "armature", "effort"}
_JOINT_REQUIRED = {"type", "a", "alpha", "d", "theta"}
_FRAME_FIELDS = {"xyz", "rpy"}
_DAMPING_FIELDS = {"lambda_max", "threshold"}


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


@dataclass(frozen=True)
class Joint:
    type: str  # "revolute" | "prismatic"
    a: float
    alpha: float
    d: float
    theta: float
    limits: tuple[float, float] | None
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]  # Ixx Iyy Izz Ixy Iyz Ixz
    armature: float
    effort: float | None = None  # largest |torque| (N m) or |force| (N) the joint may get; None: no limit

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


@dataclass(frozen=True)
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

    @property
    def nq(self) -> int:
        return len(self.joints)

    @property
    def nt(self) -> int:
        return len(self.task)

    @property
    def task_indices(self) -> tuple[int, ...]:
        """Rows of the full 6-row ``[v; w]`` twist kept by ``task``."""
        return tuple(TASK_ROWS.index(row) for row in self.task)


def load(path: str | Path) -> Arm:
    """Read and validate an arm file; raises :class:`ArmFileError` on any defect."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ArmFileError(str(path), "", f"cannot read: {exc.strerror}") from exc
    return parse(data, str(path))


def parse(data: bytes, file: str = "<arm>") -> Arm:
    """Validate the bytes of an arm file; ``file`` only names it in messages."""
    reader = _Reader(file)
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

    def __init__(self, file: str):
        self.file = file
        self.seen: set[int] = set()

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
            self.fail(field, f"{value!r} is more than 2 pi radians and looks like degrees: write "
                             f"'{value} deg', or radians ({math.radians(number):.6g}); angles are in radians "
                             "unless they end with 'deg'", node)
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

    def arm(self, root, sha256) -> Arm:
        top = self.mapping(root, "", _TOP_FIELDS, _TOP_REQUIRED)
        name = self.string(top["name"], "name")
        if not _IDENTIFIER.match(name) or name in C_KEYWORDS or keyword.iskeyword(name):
            self.fail("name", f"{name!r} is not a valid C identifier (or is a keyword)", top["name"])
        convention = self.string(top["convention"], "convention", ("standard", "modified"))
        gravity = self.vector(top["gravity"], "gravity", 3)
        task = self.task(top["task"])
        joint_nodes = self.sequence(top["joints"], "joints")
        if not 1 <= len(joint_nodes) <= MAX_JOINTS:
            self.fail("joints", f"an arm has 1 to {MAX_JOINTS} joints, got {len(joint_nodes)}", top["joints"])
        joints = tuple(self.joint(node, f"joints[{i}]") for i, node in enumerate(joint_nodes))
        base = self.frame(top["base"], "base") if "base" in top else Frame()
        tool = self.frame(top["tool"], "tool") if "tool" in top else Frame()
        damping = self.damping(top["damping"]) if "damping" in top else Damping()
        return Arm(name, convention, gravity, task, base, tool, joints, sha256, damping)

    def damping(self, node) -> Damping:
        f = self.mapping(node, "damping", _DAMPING_FIELDS, set())
        values = {}
        for key in sorted(f):
            values[key] = self.number(f[key], f"damping.{key}")
            if not values[key] > 0:
                self.fail(f"damping.{key}", f"must be > 0, got {values[key]!r}", f[key])
        return Damping(**values)

    def task(self, node) -> tuple[str, ...]:
        rows = tuple(self.string(item, f"task[{i}]", TASK_ROWS) for i, item in enumerate(self.sequence(node, "task")))
        if not rows:
            self.fail("task", "at least one task row is needed", node)
        if len(set(rows)) != len(rows):
            self.fail("task", f"duplicate rows in {list(rows)}", node)
        if list(rows) != sorted(rows, key=TASK_ROWS.index):
            self.fail("task", f"rows must follow the order {' '.join(TASK_ROWS)}, got {list(rows)}", node)
        return rows

    def joint(self, node, field) -> Joint:
        f = self.mapping(node, field, _JOINT_FIELDS, _JOINT_REQUIRED)
        kind = self.string(f["type"], f"{field}.type", ("revolute", "prismatic"))
        values = {key: self.number(f[key], f"{field}.{key}", angle=key in ("alpha", "theta"))
                  for key in ("a", "alpha", "d", "theta")}
        limits = None
        if "limits" in f:
            limits = self.vector(f["limits"], f"{field}.limits", 2, angle=kind == "revolute")
            if limits[0] >= limits[1]:
                self.fail(f"{field}.limits", f"min must be below max, got {list(limits)}", f["limits"])
        mass = self.number(f["mass"], f"{field}.mass", 0.0) if "mass" in f else 0.0
        com = self.vector(f["com"], f"{field}.com", 3) if "com" in f else (0.0,) * 3
        inertia = self.vector(f["inertia"], f"{field}.inertia", 6) if "inertia" in f else (0.0,) * 6
        armature = self.number(f["armature"], f"{field}.armature", 0.0) if "armature" in f else 0.0
        effort = self.number(f["effort"], f"{field}.effort") if "effort" in f else None
        if effort is not None and not effort > 0:
            self.fail(f"{field}.effort", f"must be > 0, got {effort!r}", f["effort"])
        joint = Joint(kind, limits=limits, mass=mass, com=com, inertia=inertia, armature=armature, effort=effort,
                      **values)
        self.check_inertia(joint, f"{field}.inertia", f.get("inertia"))
        return joint

    def check_inertia(self, joint: Joint, field, node):
        """A rigid body's inertia about its centre of mass is positive semidefinite and its
        principal moments obey the triangle inequality (each <= the sum of the other two)."""
        moments = np.linalg.eigvalsh(joint.inertia_matrix())
        scale = max(1.0, float(np.max(np.abs(moments))))
        slack = 1e-12 * scale  # rounding of the eigenvalue solver, relative to the largest moment
        if moments[0] < -slack:
            self.fail(field, f"not positive semidefinite (principal moments {moments.tolist()})", node)
        if moments[2] > moments[0] + moments[1] + slack:
            self.fail(field, f"principal moments {moments.tolist()} violate the triangle inequality", node)
