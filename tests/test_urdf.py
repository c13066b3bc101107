"""URDF import checked against Pinocchio's own URDF parser on real robots (example-robot-data),
and the DH and URDF paths of one arm against each other.

Reference: ``pinocchio.buildModelFromUrdf`` (fixed base), reduced by ``buildReducedModel`` to
the joints of the chain with every other joint locked at zero -- exactly what the importer
does when it lumps the links off the chain. Quantities compared on 1000 configurations per
robot (uniform within the limits; qd, qdd standard normal):
fk of the tip frame, its LOCAL_WORLD_ALIGNED Jacobian (the library's geometric Jacobian of the
tool origin, world frame, rows [v; w]), crba, computeGeneralizedGravity, and rnea against
M qdd + c + g from the library. The world of the library is the base link's frame with gravity
-9.81 along its z, so Pinocchio's results are expressed in the base frame and its gravity set
to that vector.

Tolerance: RTOL = 1e-9 of the largest magnitude of each quantity over the batch. Both sides
evaluate the same rigid-body model in double precision by different algorithms (CasADi's
expanded expressions, Pinocchio's recursive ones); their rounding differences stay below
1e-12 relative here, so 1e-9 leaves a wide margin for cancellation, while any modelling error
(a lost offset, a wrongly lumped 1 g sensor, a sign of an axis) is orders of magnitude larger.

The generated C library is compared for the robots in COMPILED (each codegen and compile takes
seconds); for the others the numpy reference (hybridgen.evidence.reference, which the C matches for every
arm, see test_random_cases_vs_reference and the COMPILED cases) evaluates the imported Arm, so the
importer is checked on every robot at a modest test time.

Needs pin and example-robot-data (the `test` extra); without them the tests skip, except
under CI (CI=true), where they fail.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import importlib.util
import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT
from hybridgen import load
from hybridgen.arm import armfile, urdf
from hybridgen.evidence.verify import sample_q
from hybridgen.kit import codegen

N_CONFIGURATIONS = 1000
COMPILED = ("panda", "ur5")
N_DH_CONFIGURATIONS = 250  # two numpy evaluations of our own model: a consistency check, kept short
RTOL = 1e-9

# (id, URDF under example-robot-data's robots/, base link, tip link, what the case exercises)
ROBOTS = [
    (
        "panda",
        "panda_description/urdf/panda.urdf",
        "panda_link0",
        "panda_hand_tcp",
        "fixed joints after the last joint folded into the tool, hand lumped, prismatic fingers held at zero",
    ),
    (
        "ur5",
        "ur_description/urdf/ur5_robot.urdf",
        "base_link",
        "tool0",
        "offsets and rpy origins, axes along y, base below a fixed world link",
    ),
    (
        "kinova",
        "kinova_description/robots/kinova.urdf",
        "base",
        "j2s6s200_end_effector",
        "continuous joints, pi rotations in every origin, a fixed mounting block before joint 1",
    ),
    (
        "talos_left_arm",
        "talos_data/robots/talos_left_arm.urdf",
        "arm_left_1_link",
        "gripper_left_motor_double_link",
        "three fixed joints inside the chain (force sensor, tool, gripper base) before the gripper joint, "
        "axes x/y/z",
    ),
    (
        "tiago",
        "tiago_description/robots/tiago_no_hand.urdf",
        "base_footprint",
        "arm_tool_link",
        "a prismatic torso then 7 revolute joints; head joints held at zero and lumped; many fixed links",
    ),
    (
        "double_pendulum",
        "double_pendulum_description/urdf/double_pendulum_continuous.urdf",
        "base_link",
        "link2",
        "two continuous joints about x",
    ),
]


def _require_packages():
    missing = [
        p
        for p, module in (("pin", "pinocchio"), ("example-robot-data", None))
        if (importlib.util.find_spec(module) is None if module else not _distribution_found(p))
    ]
    if missing:
        message = f"missing {', '.join(missing)}: pip install {' '.join(missing)} (the `test` extra)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)


def _distribution_found(name: str) -> bool:
    try:
        importlib.metadata.distribution(name)
    except importlib.metadata.PackageNotFoundError:
        return False
    return True


def robots_folder() -> Path:
    """example-robot-data's robots/ folder (the wheel installs it under cmeel.prefix/share)."""
    dist = importlib.metadata.distribution("example-robot-data")
    marker = next(f for f in dist.files if str(f).endswith("panda_description/urdf/panda.urdf"))
    return Path(dist.locate_file(marker)).parents[2]


class Reference:
    """The numpy reference of an Arm with the Library's call signatures."""

    def __init__(self, arm: armfile.Arm):
        from hybridgen.evidence import reference

        self.fk = lambda q: reference.fk(arm, q)
        self.jacobian = lambda q: reference.jacobian(arm, q)
        self.inertia = lambda q: reference.inertia(arm, q)
        self.gravity = lambda q: reference.gravity(arm, q)
        self.coriolis = lambda q, qd: reference.coriolis(arm, q, qd)


@pytest.fixture(scope="module")
def libraries(tmp_path_factory):
    """id -> (Arm, Library or Reference): the COMPILED robots generated and compiled once
    (two at a time), the others through the numpy reference."""
    _require_packages()
    folder, out = robots_folder(), tmp_path_factory.mktemp("urdf")

    def build(case):
        key, path, base, tip, _ = case
        arm = urdf.load(folder / path, base, tip)
        if key not in COMPILED:
            return key, (arm, Reference(arm))
        return key, (arm, load(codegen.codegen(folder / path, out / key, base=base, tip=tip)))

    with ThreadPoolExecutor(max_workers=2) as pool:
        return dict(pool.map(build, ROBOTS))


def pinocchio_reduced(path: Path, arm: armfile.Arm, base: str):
    """Pinocchio's model of the URDF with every joint off the chain locked at zero, gravity
    -9.81 along z of the base link, and the base link's world placement."""
    import pinocchio as pin

    full = pin.buildModelFromUrdf(str(path))
    names = {j.name for j in arm.joints}
    locked = [i for i in range(1, full.njoints) if full.names[i] not in names]
    model = pin.buildReducedModel(full, locked, pin.neutral(full))
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    base_pose = data.oMf[model.getFrameId(base)].homogeneous.copy()
    model.gravity.linear = base_pose[:3, :3] @ np.array(urdf.GRAVITY)
    return model, model.createData(), base_pose


def pinocchio_q(model, arm: armfile.Arm, q: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """Pinocchio's configuration of angles q (a continuous joint is stored as cos, sin), and
    the velocity index of each of the arm's joints."""
    out, columns = np.zeros(model.nq), []
    for joint, value in zip(arm.joints, q):
        index = model.getJointId(joint.name)
        iq, iv = model.idx_qs[index], model.idx_vs[index]
        if model.nqs[index] == 2:
            out[iq : iq + 2] = np.cos(value), np.sin(value)
        else:
            out[iq] = value
        columns.append(iv)
    return out, columns


def _relative_error(got: np.ndarray, expected: np.ndarray) -> float:
    return float(np.max(np.abs(got - expected)) / max(np.max(np.abs(expected)), 1e-300))


@pytest.mark.parametrize("case", ROBOTS, ids=[r[0] for r in ROBOTS])
def test_imported_urdf_matches_pinocchio(libraries, case):
    import pinocchio as pin

    key, path, base, tip, _ = case
    arm, lib = libraries[key]
    path = robots_folder() / path
    model, data, base_pose = pinocchio_reduced(path, arm, base)
    assert model.nv == arm.nq
    tip_frame, world_to_base = model.getFrameId(tip), np.linalg.inv(base_pose)
    rotation = np.kron(np.eye(2), world_to_base[:3, :3])  # [v; w] from world to base axes
    rng = np.random.default_rng(13)
    qs = sample_q(arm, rng, N_CONFIGURATIONS)
    qds, qdds = rng.normal(size=qs.shape), rng.normal(size=qs.shape)
    ours = {name: [] for name in ("fk", "jacobian", "crba", "gravity", "rnea")}
    theirs = {name: [] for name in ours}
    for q, qd, qdd in zip(qs, qds, qdds):
        pq, columns = pinocchio_q(model, arm, q)
        v, a = np.zeros(model.nv), np.zeros(model.nv)
        v[columns], a[columns] = qd, qdd
        pin.framesForwardKinematics(model, data, pq)
        theirs["fk"].append(world_to_base @ data.oMf[tip_frame].homogeneous)
        J = pin.computeFrameJacobian(model, data, pq, tip_frame, pin.LOCAL_WORLD_ALIGNED)
        theirs["jacobian"].append((rotation @ J)[:, columns])
        M = pin.crba(model, data, pq)
        theirs["crba"].append((np.triu(M) + np.triu(M, 1).T)[np.ix_(columns, columns)])
        theirs["gravity"].append(pin.computeGeneralizedGravity(model, data, pq)[columns])
        theirs["rnea"].append(pin.rnea(model, data, pq, v, a)[columns])
        ours["fk"].append(lib.fk(q))
        ours["jacobian"].append(lib.jacobian(q))
        inertia = lib.inertia(q)
        ours["crba"].append(inertia)
        ours["gravity"].append(lib.gravity(q))
        ours["rnea"].append(inertia @ qdd + lib.coriolis(q, qd) + ours["gravity"][-1])
    errors = {name: _relative_error(np.array(ours[name]), np.array(theirs[name])) for name in ours}
    assert max(errors.values()) <= RTOL, errors


def _dh_urdf(arm: armfile.Arm) -> str:
    """A URDF of a standard-DH arm written from its table, by this test's own rule: joint i
    (parent L{i-1}, child M{i}) has origin xyz (0, 0, d), rpy (0, 0, theta) and axis z; a fixed
    joint (parent M{i}, child L{i}) adds Tx(a) Rx(alpha) (URDF translates, then rotates: the same
    here, as Tx and Rx commute). L{i} is DH link frame i and carries the table's inertials."""
    rows = ['<robot name="dh_arm">', '<link name="L0"/>']
    for i, joint in enumerate(arm.joints, start=1):
        a, alpha, d, theta = joint.dh
        xx, yy, zz, xy, yz, xz = joint.inertia
        kind = "revolute" if joint.revolute else "prismatic"
        lo, hi = joint.limits
        xyz, rpy = f"0 0 {d!r}", f"0 0 {theta!r}"  # prismatic: q adds to d, along the same z
        rows += [
            f'<link name="M{i}"/>',
            f'<joint name="q{i}" type="{kind}"><parent link="L{i - 1}"/><child link="M{i}"/>'
            f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="0 0 1"/>'
            f'<limit lower="{lo!r}" upper="{hi!r}" effort="100" velocity="2"/></joint>',
            f'<link name="L{i}"><inertial><origin xyz="{" ".join(repr(c) for c in joint.com)}"/>'
            f'<mass value="{joint.mass!r}"/><inertia ixx="{xx!r}" iyy="{yy!r}" izz="{zz!r}" ixy="{xy!r}" '
            f'iyz="{yz!r}" ixz="{xz!r}"/></inertial></link>',
            f'<joint name="f{i}" type="fixed"><parent link="M{i}"/><child link="L{i}"/>'
            f'<origin xyz="{a!r} 0 0" rpy="{alpha!r} 0 0"/></joint>',
        ]
    return "\n".join(rows + ["</robot>"]) + "\n"


@pytest.mark.parametrize("name", ["puma560", "stanford"])
def test_dh_and_urdf_paths_of_one_arm_agree(tmp_path, name):
    """The bundled DH arm and the URDF written from its table (imported: fixed joints folded,
    each DH link's inertials moved into the joint's frame by the lumping) agree on
    N_DH_CONFIGURATIONS configurations, both evaluated by the numpy reference. The URDF has no
    armature, so it is subtracted from the DH arm's M. Tolerance as above (1e-9 relative); N_DH_CONFIGURATIONS
    configurations, as the numpy reference is slow and Pinocchio's checks above carry the 1000."""
    dh_arm = armfile.load(ROOT / "arms" / f"{name}.yaml")
    path = tmp_path / f"{name}.urdf"
    path.write_text(_dh_urdf(dh_arm))
    arm = urdf.load(path, "L0", f"L{dh_arm.nq}", dh_arm.task)
    assert [j.type for j in arm.joints] == [j.type for j in dh_arm.joints]
    lib, dh_lib = Reference(arm), Reference(dh_arm)
    rng = np.random.default_rng(7)
    qs = sample_q(dh_arm, rng, N_DH_CONFIGURATIONS)
    qds = rng.normal(size=qs.shape)
    armature = np.diag([j.armature for j in dh_arm.joints])
    for function, args, correction in (
        ("fk", (), 0),
        ("jacobian", (), 0),
        ("inertia", (), armature),
        ("gravity", (), 0),
        ("coriolis", ("qd",), 0),
    ):
        got, expected = [], []
        for q, qd in zip(qs, qds):
            inputs = (q, qd) if args else (q,)
            got.append(getattr(lib, function)(*inputs))
            expected.append(getattr(dh_lib, function)(*inputs) - correction)
        assert _relative_error(np.array(got), np.array(expected)) <= RTOL, function


def test_import_writes_the_arm_file_that_loads_to_the_same_model(tmp_path, capsys):
    """`hybridgen import` output, saved and loaded as an arm file, is the model codegen uses."""
    _require_packages()
    from hybridgen.cli import app as cli
    from hybridgen.evidence import reference

    path = robots_folder() / ROBOTS[0][1]
    assert cli.main(["import", str(path), "--base", "panda_link0", "--tip", "panda_hand_tcp"]) == 0
    captured = capsys.readouterr()
    assert "panda_finger_joint1" in captured.err and "held at zero" in captured.err  # the warning names it
    saved = tmp_path / "panda_imported.yaml"
    saved.write_text(captured.out)
    from_file, from_urdf = armfile.load(saved), urdf.load(path, "panda_link0", "panda_hand_tcp")
    assert from_file.convention == "urdf" and from_file.nq == 7
    q = sample_q(from_file, np.random.default_rng(1))
    for f in (reference.fk, reference.jacobian, reference.inertia, reference.gravity):
        np.testing.assert_array_equal(f(from_file, q), f(from_urdf, q))
    assert [(j.name, j.limits, j.effort, j.velocity) for j in from_file.joints][0] == (
        "panda_joint1",
        (-2.8973, 2.8973),
        87.0,
        2.175,
    )  # as in the URDF's <limit>


SKEWED = """<robot name="skewed 3-axis">
  <link name="base"/>
  <link name="a"><inertial><origin xyz="0.1 0.02 -0.03" rpy="0.3 -0.2 0.5"/><mass value="2.0"/>
    <inertia ixx="0.02" iyy="0.03" izz="0.025" ixy="0.001" iyz="-0.002" ixz="0.0005"/></inertial></link>
  <link name="b"><inertial><origin xyz="0 0.1 0.05"/><mass value="1.0"/>
    <inertia ixx="0.01" iyy="0.012" izz="0.008" ixy="0" iyz="0" ixz="0"/></inertial></link>
  <link name="c"><inertial><origin xyz="0.05 0 0"/><mass value="0.5"/>
    <inertia ixx="0.002" iyy="0.002" izz="0.001" ixy="0" iyz="0" ixz="0"/></inertial></link>
  <link name="flange"><inertial><origin xyz="0 0 0.02"/><mass value="0.2"/>
    <inertia ixx="0.0001" iyy="0.0001" izz="0.0001" ixy="0" iyz="0" ixz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
    <origin xyz="0.1 -0.05 0.3" rpy="0.2 0.1 -0.4"/><axis xyz="0.6 0 0.8"/>
    <limit lower="-2" upper="2" effort="50" velocity="3"/></joint>
  <joint name="j2" type="prismatic"><parent link="a"/><child link="b"/>
    <origin xyz="0.3 0 0" rpy="0 0.5 0"/><axis xyz="0 0.70710678118654752 0.70710678118654752"/>
    <limit lower="-0.2" upper="0.3" effort="200" velocity="1"/></joint>
  <joint name="j3" type="continuous"><parent link="b"/><child link="c"/>
    <origin xyz="0 0.2 0.1" rpy="-0.3 0 1.1"/><axis xyz="0.48 0.6 0.64"/></joint>
  <joint name="tool" type="fixed"><parent link="c"/><child link="flange"/>
    <origin xyz="0.1 0 0.05" rpy="0 0.3 0"/></joint>
</robot>
"""


def test_skewed_axes_match_pinocchio(tmp_path):
    """Axes off the coordinate axes (Rodrigues in the model, Pinocchio's unaligned joints), a
    rotated inertial frame, a prismatic joint along a diagonal, a flange lumped into the last
    link; a name that is not a C identifier. Same comparison and tolerance as above."""
    _require_packages()
    import pinocchio as pin

    path = tmp_path / "skewed.urdf"
    path.write_text(SKEWED)
    arm = urdf.load(path, "base", "flange")
    assert arm.name == "skewed_3_axis_flange"  # robot + tip (urdf.default_name)
    folder = codegen.codegen(path, tmp_path / "out", base="base", tip="flange")
    # the header's joint list says which joint has no limits (pass 15: a continuous joint read
    # as a plain "(revolute)")
    header = (folder / f"{arm.name}.h").read_text()
    assert " *   [0] j1 (revolute)\n *   [1] j2 (prismatic)\n *   [2] j3 (revolute, no limits)\n" in header
    lib = load(folder)
    model, data, _ = pinocchio_reduced(path, arm, "base")
    tip = model.getFrameId("flange")
    rng = np.random.default_rng(3)
    for q, qd in zip(sample_q(arm, rng, 200), rng.normal(size=(200, 3))):
        pq, columns = pinocchio_q(model, arm, q)
        pin.framesForwardKinematics(model, data, pq)
        np.testing.assert_allclose(lib.fk(q), data.oMf[tip].homogeneous, rtol=0, atol=1e-12)
        J = pin.computeFrameJacobian(model, data, pq, tip, pin.LOCAL_WORLD_ALIGNED)[:, columns]
        np.testing.assert_allclose(lib.jacobian(q), J, rtol=0, atol=1e-12)
        M = pin.crba(model, data, pq)
        np.testing.assert_allclose(
            lib.inertia(q), (np.triu(M) + np.triu(M, 1).T)[np.ix_(columns, columns)], rtol=0, atol=1e-12
        )
        v = np.zeros(model.nv)
        v[columns] = qd
        np.testing.assert_allclose(
            lib.coriolis(q, qd) + lib.gravity(q),
            pin.rnea(model, data, pq, v, 0 * v)[columns],
            rtol=0,
            atol=1e-11,
        )


def test_bundled_arms_give_their_warnings_and_strict_refuses(capsys):
    """The published Puma 560 data load with a warning per doubtful link; --strict-inertia refuses."""
    arm = armfile.load(ROOT / "arms" / "puma560.yaml")
    assert len(arm.warnings) == 3 and all(": joints[" in w and "warning" in w for w in arm.warnings)
    assert "joints[0].inertia" in arm.warnings[1] and "without mass" in arm.warnings[1]
    with pytest.raises(armfile.ArmFileError, match="triangle inequality"):
        armfile.load(ROOT / "arms" / "puma560.yaml", strict_inertia=True)
    text = (
        (ROOT / "arms" / "an_hollerbach_2r.yaml")
        .read_text()
        .replace("joints:", "strict_inertia: true\njoints:")
    )
    with pytest.raises(armfile.ArmFileError, match="an error with strict_inertia"):
        armfile.parse(text.encode(), "paper.yaml")


def test_urdf_warnings_name_the_link_and_the_joint(tmp_path):
    """A moving link without <inertial> and a movable joint off the chain each give one warning
    line naming them; the held joint's link is lumped (its mass counted)."""
    from hybridgen.evidence import robustness

    base = (robustness.BAD_INPUTS / "urdf" / "base.urdf").read_text()
    text = base.replace(
        '<link name="lower"><inertial><mass value="1"/>\n    <inertia ixx="0.01" iyy="0.01" izz="0.005" '
        'ixy="0" '
        'iyz="0" ixz="0"/></inertial></link>',
        '<link name="lower"/>\n  <link name="finger"><inertial><mass value="0.25"/></inertial></link>\n'
        '  <joint name="grip" type="prismatic"><parent link="upper"/><child link="finger"/><axis xyz="1 0 '
        '0"/>'
        '<limit lower="0" upper="0.04" effort="5" velocity="0.1"/></joint>\n'
        '  <link name="tcp"/><joint name="tcp_joint" type="fixed"><parent link="lower"/><child link="tcp"/>'
        "</joint>",
    )
    assert text != base
    path = tmp_path / "probe.urdf"
    path.write_text(text)
    arm = urdf.load(path, "base", "lower")
    # one line for the two massless links (a URDF has dozens of frames: one line each drowned the rest)
    massless = [w for w in arm.warnings if "no <inertial>" in w]
    assert len(massless) == 1 and "link 'lower', link 'tcp'" in massless[0], arm.warnings
    assert any("joint 'grip'" in w and "held at zero" in w for w in arm.warnings), arm.warnings
    # each line names the file: the URDF's own lines, or the arm file made from it (the task note)
    assert all(w.startswith((f"{path}: ", f"{path} [as arm file]:")) for w in arm.warnings), arm.warnings
    assert arm.joints[0].mass == 1.5 + 0.25 and arm.joints[1].mass == 0


MASSLESS_LINK = """<?xml version="1.0"?>
<robot name="massless">
  <link name="base"/>
  <link name="upper"><inertial><origin xyz="0.4 0 0"/><mass value="2"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" iyz="0" ixz="0"/></inertial></link>
  <link name="lower"><inertial><origin xyz="0.3 0 0"/><mass value="0"/>
    <inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" iyz="0" ixz="0"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="50" velocity="2"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="lower"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="30" velocity="2"/></joint>
</robot>
"""


def test_an_arm_read_from_a_urdf_is_the_file_import_writes(tmp_path, capsys):
    """Read from the URDF, the arm has the sha256 of the file `hybridgen import --out` writes
    (hashlib of its bytes), so a gains.yaml tuned on either is taken by the other (it was
    refused: the file's stamp line made the hashes differ), and an inertia warning names the
    line of that file where the link's inertia is (it named the line above: the stamp was not
    counted)."""
    from hybridgen.cli.app import main

    (tmp_path / "massless.urdf").write_text(MASSLESS_LINK)
    chain = ["--base", "base", "--tip", "lower", "--task", "x,y"]
    arm = urdf.load(tmp_path / "massless.urdf", "base", "lower", ("x", "y"))
    capsys.readouterr()
    assert main(["import", str(tmp_path / "massless.urdf"), *chain, "--out", str(tmp_path / "arm.yaml")]) == 0
    written = (tmp_path / "arm.yaml").read_bytes()
    assert arm.sha256 == hashlib.sha256(written).hexdigest()
    (warning,) = [w for w in arm.warnings if "without mass" in w]
    line = int(warning.split("[as arm file]:")[1].split(":")[0])
    lines = written.decode().splitlines()
    assert lines[line - 1].strip().startswith("inertia:") and "0.001" in lines[line - 1], lines[line - 1]
    assert warning.split("[as arm file]")[1] in capsys.readouterr().err  # import names the same line
