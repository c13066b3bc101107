"""URDF -> the equivalent arm file (``convention: urdf``) -> :class:`~hybridgen.arm.armfile.Arm`.

The serial chain from ``base`` to ``tip`` becomes the arm:
- revolute, continuous and prismatic joints on the chain are the arm's joints, with their
  origin, axis, position limits, effort and velocity;
- fixed joints on the chain are folded: their origins into the next joint's origin (or into
  the tool, after the last joint), their child links' inertials lumped into the moving body
  before them by the parallel-axis theorem;
- every link hanging off a moving body (a hand, a flange, a sensor; through fixed joints, or
  through movable ones, which are held at zero with a warning naming them) is lumped too;
- links before the first joint are part of the fixed base and play no role.
Gravity is taken as [0, 0, -9.81] m/s^2 in the base link's frame. Meshes, visuals,
collisions, transmissions and Gazebo tags are ignored, and nothing is ever fetched.

The file is read with defusedxml, which refuses DTDs, entities and external references;
every defect of the file is an :class:`~hybridgen.arm.armfile.ArmFileError` naming the file
and the element. The arm is built by writing the equivalent arm file and loading it, so
``hybridgen import`` output and ``hybridgen codegen ROBOT.urdf`` give the same model.
"""

from __future__ import annotations

import difflib
import hashlib
import json
import keyword
import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from xml.etree.ElementTree import Element, ParseError

import defusedxml.ElementTree as safe_xml
import numpy as np
from defusedxml import DefusedXmlException

from ..base import outdir
from ..base.version import __version__
from . import armfile

MOVABLE = ("revolute", "continuous", "prismatic")
URDF_JOINT_TYPES = (*MOVABLE, "fixed", "floating", "planar")
GRAVITY = (0.0, 0.0, -9.81)
# A revolute limit beyond a full turn (and a rounding of 2 pi) is not a real stop: a placeholder.
TURN = 2 * math.pi + 1e-3
MAX_BYTES = 64 << 20  # a URDF with meshes referenced, not inlined, is far smaller


@dataclass
class _Joint:
    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray  # 4x4 parent link frame -> joint frame
    element: Element
    axis: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))  # URDF's default


@dataclass
class _Inertial:
    mass: float
    com: np.ndarray  # link frame
    inertia: np.ndarray  # 3x3 about com, link axes


class _Robot:
    """The parsed links and joints, with every reference checked."""

    def __init__(self, file: str, root: Element):
        self.file = file
        if root.tag != "robot":
            self.fail(f"<{root.tag}>", "the root element must be <robot>")
        self.name = root.get("name") or ""
        self.links: dict[str, Element] = {}
        for link in root.findall("link"):
            name = self.attribute(link, "name", "<link>")
            if name in self.links:
                self.fail(f"link '{name}'", "defined twice")
            self.links[name] = link
        self.joints: dict[str, _Joint] = {}
        self.parent_joint: dict[str, _Joint] = {}  # child link -> the joint above it
        self.children: dict[str, list[_Joint]] = {name: [] for name in self.links}
        for element in root.findall("joint"):
            joint = self.joint(element)
            if joint.child in self.parent_joint:
                self.fail(
                    f"link '{joint.child}'",
                    f"has two parents (joints '{self.parent_joint[joint.child].name}' "
                    f"and '{joint.name}'); a URDF is a tree",
                )
            self.parent_joint[joint.child] = joint
            self.children[joint.parent].append(joint)
        self.check_no_loop()

    def fail(self, element: str, message: str):
        raise armfile.ArmFileError(self.file, element, message)

    def attribute(self, element: Element, name: str, where: str) -> str:
        value = element.get(name)
        if value is None or not value.strip():
            self.fail(where, f"missing attribute '{name}'")
        return value.strip()

    def numbers(self, element: Element | None, name: str, n: int, where: str, default=None) -> np.ndarray:
        text = None if element is None else element.get(name)
        if text is None:
            if default is None:
                self.fail(where, f"missing attribute '{name}'")
            return np.array(default, dtype=float)
        parts = text.split()
        if len(parts) != n:
            self.fail(where, f'{name}="{text}": expected {n} numbers')
        try:
            values = np.array([float(p) for p in parts])
        except ValueError:
            self.fail(where, f'{name}="{text}" is not a list of numbers')
        if not np.all(np.isfinite(values)):
            self.fail(where, f'{name}="{text}" is not finite')
        return values

    def origin(self, parent: Element, where: str) -> np.ndarray:
        element = parent.find("origin")
        xyz = self.numbers(element, "xyz", 3, f"{where} <origin>", (0.0, 0.0, 0.0))
        rpy = self.numbers(element, "rpy", 3, f"{where} <origin>", (0.0, 0.0, 0.0))
        return armfile.frame_matrix(armfile.Frame(tuple(xyz), tuple(rpy)))

    def joint(self, element: Element) -> _Joint:
        name = self.attribute(element, "name", "<joint>")
        where = f"joint '{name}'"
        if name in self.joints:
            self.fail(where, "defined twice")
        kind = self.attribute(element, "type", where)
        if kind not in URDF_JOINT_TYPES:
            self.fail(where, f"type '{kind}' is not one of: {', '.join(URDF_JOINT_TYPES)}")
        ends = []
        for end in ("parent", "child"):
            tag = element.find(end)
            if tag is None:
                self.fail(where, f"missing <{end}>")
            link = self.attribute(tag, "link", f"{where} <{end}>")
            if link not in self.links:
                self.fail(f"{where} <{end}>", f"no link named '{link}'")
            ends.append(link)
        joint = _Joint(name, kind, ends[0], ends[1], self.origin(element, where), element)
        if element.find("axis") is not None:
            joint.axis = self.numbers(element.find("axis"), "xyz", 3, f"{where} <axis>")
        if kind in MOVABLE:
            norm = float(np.linalg.norm(joint.axis))
            if norm == 0.0:
                self.fail(f"{where} <axis>", "the axis is zero")
            joint.axis = joint.axis / norm
        self.joints[name] = joint
        return joint

    def check_no_loop(self):
        """With one parent per link, a loop is a walk up that comes back to itself. Each walk
        stops at a link already known to reach a root, so this is linear in the links."""
        rooted: set[str] = set()
        for start in self.links:
            walk, link = [start], start
            while link in self.parent_joint and link not in rooted:
                link = self.parent_joint[link].parent
                if link in walk:
                    self.fail(f"link '{link}'", "is its own ancestor (a loop of joints)")
                walk.append(link)
            rooted.update(walk)

    def chain(self, base: str, tip: str) -> list[_Joint]:
        """The joints from base down to tip."""
        for role, link in (("--base", base), ("--tip", tip)):
            if link not in self.links:
                # a typo (l_gripper_tool_fram) gets the nearest name; the list is cut at 20 names
                near = difflib.get_close_matches(link, list(self.links), n=1, cutoff=0.6)
                first = sorted(self.links)[:20]
                self.fail(
                    f"{role} {link}",
                    f"no link of that name{f'; did you mean {near[0]!r}?' if near else ''} (links: "
                    f"{', '.join(first)}{', ...' if len(self.links) > 20 else ''})",
                )
        joints, link = [], tip
        while link != base:
            if link not in self.parent_joint:
                swapped = self.is_below(base, tip)
                self.fail(
                    f"--tip {tip}",
                    f"is not below the base link '{base}'"
                    + (f"; '{base}' is below '{tip}': swap --base and --tip" if swapped else ""),
                )
            joints.append(self.parent_joint[link])
            link = joints[-1].parent
        if not joints:
            self.fail(f"--tip {tip}", "is the base link itself")
        return joints[::-1]

    def is_below(self, link: str, ancestor: str) -> bool:
        while link in self.parent_joint:
            link = self.parent_joint[link].parent
            if link == ancestor:
                return True
        return False

    def unit_inertia(self, link: str) -> bool:
        """The link's <inertia> is exactly ixx = iyy = izz = 1 with no products (absent ones are
        0): the value URDF exporters and hand-written models put where none was measured."""
        tag = self.links[link].find("inertial/inertia")
        if tag is None:
            return False
        given = {n: tag.get(n, "0") for n in ("ixx", "iyy", "izz", "ixy", "iyz", "ixz")}
        try:
            values = [float(v) for v in given.values()]
        except ValueError:
            return False  # inertial() refuses it with the line
        return values == [1.0, 1.0, 1.0, 0.0, 0.0, 0.0]

    def inertial(self, link: str) -> _Inertial | None:
        element = self.links[link].find("inertial")
        if element is None:
            return None
        where = f"link '{link}' <inertial>"
        mass_tag = element.find("mass")
        mass = (
            float(self.numbers(mass_tag, "value", 1, f"{where} <mass>")[0]) if mass_tag is not None else 0.0
        )
        if mass < 0:
            self.fail(f"{where} <mass>", f"negative mass {mass}")
        frame = self.origin(element, where)
        tag = element.find("inertia")
        names = ("ixx", "iyy", "izz", "ixy", "iyz", "ixz")
        xx, yy, zz, xy, yz, xz = (
            float(self.numbers(tag, n, 1, f"{where} <inertia>", (0.0,))[0]) if tag is not None else 0.0
            for n in names
        )
        tensor = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        rotation = frame[:3, :3]
        return _Inertial(mass, frame[:3, 3], rotation @ tensor @ rotation.T)


def _lump(parts: list[tuple[np.ndarray, _Inertial]]) -> _Inertial:
    """One rigid body from inertials placed by 4x4 transforms into a common frame: masses
    add, the centre of mass is the mass-weighted mean, and each tensor is moved to it by the
    parallel-axis theorem, I + m (|d|^2 E - d d^T)."""
    if len(parts) == 1 and np.array_equal(parts[0][0], np.eye(4)):
        return parts[0][1]  # a link alone: its numbers as written
    mass = sum(p.mass for _, p in parts)
    placed = [(x[:3, :3] @ p.com + x[:3, 3], x[:3, :3] @ p.inertia @ x[:3, :3].T, p.mass) for x, p in parts]
    com = sum(m * c for c, _, m in placed) / mass if mass > 0 else np.zeros(3)
    inertia = np.zeros((3, 3))
    for c, tensor, m in placed:
        d = c - com
        inertia += tensor + m * (d @ d * np.eye(3) - np.outer(d, d))
    return _Inertial(mass, com, inertia)


def c_identifier(name: str) -> str:
    """A robot's name made a C identifier: other characters become '_', a leading digit gets
    'arm_' before it, and a C or Python keyword gets '_arm' after it."""
    out = re.sub(r"[^A-Za-z0-9_]", "_", name) or "arm"
    if out[0].isdigit():
        out = "arm_" + out
    if out in armfile.C_KEYWORDS or keyword.iskeyword(out):
        out += "_arm"
    return out


def default_name(robot: str, tip: str) -> str:
    """The C prefix of the chain ending at ``tip`` of ``robot``: both names, lower case, made a C
    identifier (the tip alone when it starts with the robot's name: panda + panda_hand -> panda_hand),
    so one arm of a robot with several (baxter's left arm, a leg of solo) is told from the others.
    A robot named as its ROS package (z1_description, b1_description) is named without the
    suffix: z1_gripperstator, not z1_description_gripperstator."""
    robot, tip = robot.lower().removesuffix("_description"), tip.lower()
    return c_identifier(tip if tip.startswith(robot) else f"{robot}_{tip}")


def _rpy(rotation: np.ndarray) -> tuple[float, float, float]:
    """Roll, pitch, yaw of R = Rz(yaw) Ry(pitch) Rx(roll) (URDF's fixed axes)."""
    pitch = math.atan2(-rotation[2, 0], math.hypot(rotation[0, 0], rotation[1, 0]))
    if math.hypot(rotation[0, 0], rotation[1, 0]) < 1e-12:  # pitch = +-pi/2: roll and yaw share an axis
        return 0.0, pitch, math.atan2(-rotation[0, 1], rotation[1, 1])
    return math.atan2(rotation[2, 1], rotation[2, 2]), pitch, math.atan2(rotation[1, 0], rotation[0, 0])


def _text(value: str) -> str:
    """A name from the URDF as a YAML double-quoted scalar (JSON's escapes are YAML's), so no
    character of it can end the scalar or start a field."""
    return json.dumps(value)


def _num(value: float) -> str:
    value = float(value)
    if value == 0.0:
        return "0"  # also -0.0
    if value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    return repr(value)


def _vec(values) -> str:
    return "[" + ", ".join(_num(v) for v in values) + "]"


def _frame(matrix: np.ndarray) -> str:
    return f"{{xyz: {_vec(matrix[:3, 3])}, rpy: {_vec(_rpy(matrix[:3, :3]))}}}"


def _read(path: Path) -> Element:
    file = str(path)
    try:
        with open(path, "rb") as handle:
            data = handle.read(MAX_BYTES + 1)
    except OSError as exc:
        raise armfile.ArmFileError(file, "", f"cannot read: {exc.strerror}") from exc
    if len(data) > MAX_BYTES:
        raise armfile.ArmFileError(file, "", f"larger than {MAX_BYTES >> 20} MiB")
    try:
        return safe_xml.fromstring(data, forbid_dtd=True, forbid_entities=True, forbid_external=True)
    except DefusedXmlException as exc:
        raise armfile.ArmFileError(
            file,
            "<!DOCTYPE>",
            f"refused: {type(exc).__name__} (DTDs, entities and "
            "external references are not allowed in a URDF read by hybridgen)",
        ) from exc
    except ParseError as exc:
        line = exc.position[0] if getattr(exc, "position", None) else None
        raise armfile.ArmFileError(file, "", f"not well-formed XML: {exc}", line) from exc


def _parse(path: Path) -> _Robot:
    """The URDF's links and joints; xacro, and an .xml file that is no URDF, refused."""
    root = _read(path)
    if path.suffix.lower() == ".xacro" or any(e.tag.startswith(XACRO) for e in root.iter()):
        stem = path.stem.removesuffix(".urdf")
        expanded = f"{stem}.urdf" if path.suffix.lower() == ".xacro" else f"{stem}_expanded.urdf"
        raise armfile.ArmFileError(
            str(path), "", f"is xacro, not URDF: run xacro first (xacro {path.name} > {expanded})"
        )
    if root.tag == "mujoco":
        refuse_model(path)
    if root.tag != "robot" and path.suffix.lower() == ".xml":
        raise armfile.ArmFileError(str(path), f"<{root.tag}>", "not a URDF: its root element is not <robot>")
    return _Robot(str(path), root)


def chain_ends(path: str | Path, most: int = 10) -> str:
    """Where a chain of the URDF can start and end, for a refusal that asks for --base and
    --tip: its root links, and the links no joint hangs from, the deepest first (an arm's tool
    before a camera on the torso), at most ``most`` of them."""
    robot = _parse(Path(path))

    def depth(link: str) -> int:
        joints = 0
        while link in robot.parent_joint:
            link, joints = robot.parent_joint[link].parent, joints + 1
        return joints

    roots = sorted(link for link in robot.links if link not in robot.parent_joint)
    leaves = sorted((link for link in robot.links if not robot.children[link]), key=lambda k: (-depth(k), k))
    more = ", ..." if len(leaves) > most else ""
    return (
        f"its root link{'s' * (len(roots) > 1)} {', '.join(roots)}; links ending a chain: "
        f"{', '.join(leaves[:most])}{more}"
    )


def to_arm_file(
    path: str | Path,
    base: str | None,
    tip: str | None,
    task: tuple[str, ...] | None = None,
    name: str | None = None,
) -> tuple[str, list[str]]:
    """(text of the equivalent arm file, warnings) for the chain base -> tip of a URDF: the
    file ``hybridgen import`` writes, its stamp line included, so that an arm read from the URDF
    has the sha256 of that file (a gains.yaml tuned on either is taken by the other) and its
    messages name that file's lines. Every command reads a URDF here, so a missing --base or
    --tip gets the same refusal in each (import too), naming where the file's chains start and
    end."""
    path = Path(path)
    for option, value in (("--base", base), ("--tip", tip)):
        if not value:
            raise armfile.ArmFileError(
                str(path), option, f"a URDF needs --base LINK and --tip LINK ({chain_ends(path)})"
            )
    robot = _parse(path)
    warnings: list[str] = []

    def warn(element: str, message: str):
        warnings.append(f"{path}: {element}: warning: {message}")

    chain = robot.chain(base, tip)
    for joint in chain:
        if joint.type in ("floating", "planar"):
            robot.fail(
                f"joint '{joint.name}'",
                f"a {joint.type} joint cannot be part of the arm (only revolute, "
                "continuous, prismatic and fixed joints between base and tip)",
            )
        if joint.element.find("mimic") is not None:
            robot.fail(
                f"joint '{joint.name}' <mimic>",
                "a mimic joint cannot be part of the arm (its motion is " "another joint's)",
            )
    movable = [j for j in chain if j.type in MOVABLE]
    if not movable:
        robot.fail(f"--tip {tip}", f"no revolute, continuous or prismatic joint between '{base}' and '{tip}'")
    if len(movable) > armfile.MAX_JOINTS:
        robot.fail(
            f"--tip {tip}",
            f"{len(movable)} joints between base and tip; an arm has at most {armfile.MAX_JOINTS}",
        )
    on_chain = {base} | {j.child for j in chain}

    def body(link: str, until: _Joint | None) -> list[tuple[np.ndarray, str]]:
        """The links moving rigidly with ``link`` (4x4 placed in its frame): along the chain
        through fixed joints up to the next movable one, and every subtree off the chain."""
        out, stack = [], [(np.eye(4), link)]
        while stack:
            placement, current = stack.pop()
            out.append((placement, current))
            for child in robot.children[current]:
                if child is until or (child.child in on_chain and child.type in MOVABLE):
                    continue
                if child.child not in on_chain and child.type != "fixed":
                    held.setdefault(link, []).append(f"joint '{child.name}'")
                stack.append((placement @ child.origin, child.child))
        return out

    # One line for each kind below, not one per link: a robot's URDF (a PR2's, a Tiago's) has
    # dozens of massless frames and held joints, and every command that reads it prints these.
    held: dict[str, list[str]] = {}  # body link -> the movable joints off the chain lumped into it
    massless: list[str] = []
    unit: list[str] = []  # links whose inertia is the unit placeholder
    joints_yaml = []
    placeholders: dict[str, list[str]] = {}  # what looks like a placeholder -> the joints it is in
    fixed = np.eye(4)  # the folded fixed origins since the last movable joint (or the base)
    for joint in chain:
        if joint.type not in MOVABLE:
            fixed = fixed @ joint.origin
            continue
        origin, fixed = fixed @ joint.origin, np.eye(4)
        following = chain[chain.index(joint) + 1 :]
        until = next((j for j in following if j.type in MOVABLE), None)
        parts = []
        for placement, link in body(joint.child, until):
            inertial = robot.inertial(link)
            if inertial is None:
                massless.append(f"link '{link}'")
            else:
                parts.append((placement, inertial))
                if robot.unit_inertia(link):
                    unit.append(f"link '{link}' ({inertial.mass:g} kg)")
        lumped = _lump(parts) if parts else _Inertial(0.0, np.zeros(3), np.zeros((3, 3)))
        joints_yaml.append(_joint_yaml(robot, joint, origin, lumped))
        for why in _placeholder_limits(robot, joint):
            placeholders.setdefault(why, []).append(f"'{joint.name}'")
    if held:
        count = sum(map(len, held.values()))
        warn(
            "off the chain",
            f"{count} movable joint{'s' if count > 1 else ''} held at zero, their links lumped into the "
            "body they hang from: "
            + "; ".join(f"into link '{body}': {', '.join(joints)}" for body, joints in held.items()),
        )
    if massless:
        warn(
            "<inertial>",
            f"{len(massless)} link{'s' if len(massless) > 1 else ''} with no <inertial>, mass and inertia "
            f"taken as zero (right for a frame; check a moving link's): {', '.join(massless)}",
        )
    if unit:
        warn(
            "<inertia>",
            f"{len(unit)} link{'s' if len(unit) > 1 else ''} with the inertia tensor diag(1, 1, 1) kg m^2, "
            "a common placeholder, not a measured inertia (1 kg m^2 is a 1 kg mass 1 m from the axis); "
            f"M, and the gains tuned on it, are only as right as these values: {', '.join(unit)} "
            "(edit them in the arm file of hybridgen import if the robot has real ones)",
        )
    if placeholders:
        warnings.append(
            f"{path}: <limit>: warning: limits that look like placeholders, not the robot's: "
            + "; ".join(f"{', '.join(joints)} {why}" for why, joints in placeholders.items())
            + " (edit them in the arm file of hybridgen import if the robot has real ones)"
        )
    # tool: the fixed joints after the last movable one, up to the tip
    tool = np.eye(4)
    for joint in chain[chain.index(movable[-1]) + 1 :]:
        tool = tool @ joint.origin
    task = tuple(task) if task else armfile.TASK_ROWS
    for row in task:
        if row not in armfile.TASK_ROWS:
            robot.fail("--task", f"{row!r} is not one of: {', '.join(armfile.TASK_ROWS)}")
    ordered = tuple(sorted(set(task), key=armfile.TASK_ROWS.index))
    if task != ordered:
        robot.fail(
            "--task",
            f"each row once, in the order {','.join(armfile.TASK_ROWS)}: write {','.join(ordered)} "
            f"(got {','.join(task)})",
        )
    if not name:
        name = default_name(robot.name or path.stem, tip)
        warnings.append(
            f"{path}: --name: note: the arm is named {name} (robot {_text(robot.name)}, tip {_text(tip)}); "
            "--name NAME to choose"
        )
    if not armfile.valid_name(name):
        robot.fail("--name", f"{name!r} is not a valid C identifier (or is a keyword)")
    sha = hashlib.sha256(path.read_bytes()).hexdigest()
    header = [
        f"# Imported by hybridgen {__version__} from {_text(path.name)} (robot {_text(robot.name)}, "
        f"sha256 {sha[:16]}...),",
        f"# chain {_text(base)} -> {_text(tip)}. Gravity is -9.81 m/s^2 along z of the base link.",
        "# Each joint's origin has the fixed joints before it folded in; its inertials are its",
        "# child link's with every rigidly attached link lumped in (link frame, about the centre of mass).",
        # A URDF has no rotor inertia, and on a geared arm the reflected one (rotor inertia times
        # the gear ratio squared) can outweigh a wrist link's: without it stability's "too fast
        # for the rate" and tune's gains are those of a far lighter arm than the real one.
        "# A URDF has no rotor inertia: every armature is 0. On a geared arm add each joint's",
        "# reflected rotor inertia, armature: (rotor inertia) x (gear ratio)^2, kg m^2.",
    ]
    lines = [
        *header,
        f"name: {name}",
        "convention: urdf",
        f"gravity: {_vec(GRAVITY)}",
        f"task: [{', '.join(task)}]",
        f"imported_from: {{urdf: {_text(path.name)}, sha256: {_text(sha)}, base_link: {_text(base)}, "
        f"tip_link: {_text(tip)}}}",
    ]
    if not np.allclose(tool, np.eye(4), rtol=0, atol=0):
        lines.append(f"tool: {_frame(tool)}")
    lines.append("joints:")
    lines.extend(joints_yaml)
    return outdir.stamped("\n".join(lines) + "\n", outdir.IMPORT_STAMP), warnings


def _placeholder_limits(robot: _Robot, joint: _Joint) -> list[str]:
    """What looks like a placeholder in a joint's <limit>, and what the import uses instead of a
    real limit: position limits beyond a full turn or of zero range, an effort of 0 (URDF's "not
    given") or a round power of ten >= 1000."""
    limit = joint.element.find("limit")
    if limit is None:
        return []
    where, found = f"joint '{joint.name}' <limit>", []

    def number(key):
        value = limit.get(key)
        return None if value is None else float(robot.numbers(limit, key, 1, where)[0])

    lower, upper, effort = number("lower"), number("upper"), number("effort")
    if joint.type != "continuous" and lower is not None and upper is not None:
        if lower == upper:
            found.append(f"position {_num(lower)}..{_num(upper)}: no range, so no position limit is used")
        elif joint.type == "revolute" and max(abs(lower), abs(upper)) > TURN:
            found.append(
                f"position [{_num(lower)}, {_num(upper)}] rad, beyond a full turn: used as given "
                "(stability samples over it)"
            )
    if effort == 0:
        found.append("effort 0: no effort limit is used (saturate passes the joint through)")
    elif effort is not None and effort >= 1000 and math.log10(effort).is_integer():
        unit = "N m" if joint.type != "prismatic" else "N"
        found.append(f"effort {_num(effort)} {unit}, a round number: used as given (saturate's limit)")
    return found


def _joint_yaml(robot: _Robot, joint: _Joint, origin: np.ndarray, inertial: _Inertial) -> str:
    kind = joint.type
    rows = [
        f"  - name: {_text(joint.name)}",
        f"    type: {kind}",
        f"    origin: {_frame(origin)}",
        f"    axis: {_vec(joint.axis)}",
    ]
    limit = joint.element.find("limit")
    where = f"joint '{joint.name}' <limit>"
    if limit is not None:
        if kind != "continuous" and limit.get("lower") is not None and limit.get("upper") is not None:
            lower = float(robot.numbers(limit, "lower", 1, where)[0])
            upper = float(robot.numbers(limit, "upper", 1, where)[0])
            if lower < upper:
                # Beyond a turn, an angle needs its unit written (armfile.MAX_RADIANS: else it reads as
                # degrees).
                unit = (
                    " rad" if kind == "revolute" and max(abs(lower), abs(upper)) > armfile.MAX_RADIANS else ""
                )
                rows.append(f"    limits: [{_num(lower)}{unit}, {_num(upper)}{unit}]")
        for key in ("effort", "velocity"):
            if limit.get(key) is not None:
                value = float(robot.numbers(limit, key, 1, where)[0])
                if value < 0:
                    robot.fail(where, f'{key}="{limit.get(key)}" is negative')
                if value > 0:  # URDF files write 0 for a limit they do not give
                    rows.append(f"    {key}: {_num(value)}")
    m = inertial.inertia
    rows += [
        f"    mass: {_num(inertial.mass)}",
        f"    com: {_vec(inertial.com)}",
        f"    inertia: {_vec((m[0, 0], m[1, 1], m[2, 2], m[0, 1], m[1, 2], m[0, 2]))}",
    ]
    return "\n".join(rows)


def load(
    path: str | Path,
    base: str,
    tip: str,
    task: tuple[str, ...] | None = None,
    name: str | None = None,
    strict_inertia: bool = False,
) -> armfile.Arm:
    """The arm of the chain base -> tip; its warnings (URDF and inertia) in ``Arm.warnings``.
    Inertia messages name the line of the equivalent arm file (``hybridgen import`` prints it)."""
    text, warnings = to_arm_file(path, base, tip, task, name)
    arm = armfile.parse(text.encode(), f"{path} [as arm file]", strict_inertia, task_origin(path, task))
    options = (
        *("--base", base, "--tip", tip),
        *(("--task", ",".join(task)) if task else ()),
        *(("--name", name) if name else ()),
        *(("--strict-inertia",) if strict_inertia else ()),
    )
    sha = hashlib.sha256(Path(path).read_bytes()).hexdigest()
    source = armfile.Source(Path(path).name, sha, base, tip, options)
    return replace(arm, warnings=(*warnings, *arm.warnings), source=source)


def task_origin(path: str | Path, task: tuple[str, ...] | None) -> str:
    """Where an imported arm's task rows come from, for armfile's notes: --task, or its default."""
    given = f"--task {','.join(task)}" if task else "task (all six rows: --task not given)"
    return f"{path}: {given}"


XACRO = "{http://www.ros.org/wiki/xacro}"  # the namespace of xacro's macros


def robot_root(path: str | Path) -> bool:
    """Whether an XML file's root element is <robot>, as a URDF's (an MJCF model's is <mujoco>);
    False for a file that cannot be read as XML."""
    try:
        return _read(Path(path)).tag == "robot"
    except armfile.ArmFileError:
        return False


def refuse_model(path: Path) -> None:
    """Refuse a MuJoCo model handed over as an arm (``hybridgen mjcf``'s output, whatever its
    name), naming the file it was made from when its provenance comment gives it."""
    made = outdir.mjcf_origin(path)
    if made is not None:
        raise armfile.ArmFileError(
            str(path),
            "<mujoco>",
            "a MuJoCo model (MJCF), not an arm file or a URDF, which is what hybridgen reads"
            + (f"; hybridgen mjcf made it from {made}: give that instead" if made else ""),
        )


def is_urdf(path: str | Path) -> bool:
    """A URDF by its name: ``.urdf``, ``.xacro`` (refused with "run xacro first") or ``.xml`` (an
    arm file is YAML; an .xml whose root is not <robot> is refused as not a URDF)."""
    return Path(path).suffix.lower() in (".urdf", ".xacro", ".xml")
