"""Angles: radians by default, an explicit `deg` unit, and values that can only be degrees
refused with file:line:field."""

import math

import pytest

from conftest import ROOT
from hybridgen.arm import armfile
from hybridgen.arm.expr import ExpressionError, evaluate

BASE = (ROOT / "arms" / "an_hollerbach_2r.yaml").read_text()


@pytest.mark.parametrize(
    "text, value, unit",
    [
        ("-90 deg", -math.pi / 2, "deg"),
        ("(180 - 30) deg", 5 * math.pi / 6, "deg"),
        ("45deg", math.pi / 4, "deg"),
        ("pi/2 rad", math.pi / 2, "rad"),
        ("0.5", 0.5, None),
    ],
)
def test_units(text, value, unit):
    got, got_unit = evaluate(text, units=True)
    assert got_unit == unit and got == pytest.approx(value, rel=2e-16, abs=0)


@pytest.mark.parametrize("text", ["90 deg + 1", "deg", "90 degrees", "1 m"])
def test_bad_units_refused(text):
    with pytest.raises(ExpressionError):
        evaluate(text, units=True)


def test_unit_only_on_angles():
    with pytest.raises(ExpressionError, match="only on angles"):
        evaluate("3 deg")


def arm_with(*changes):
    text = BASE
    for old, new in changes:
        assert old in text
        text = text.replace(old, new, 1)
    return text


@pytest.mark.parametrize(
    "change, field",
    [
        (("alpha: 0\n", "alpha: 90\n"), "joints[0].alpha"),
        (("theta: 0\n", "theta: -180\n"), "joints[0].theta"),
        (("limits: [-pi, pi]", "limits: [-170, 170]"), "joints[0].limits[0]"),
        (("gravity: [0, 0, 0]", "gravity: [0, 0, 0]\nbase: {rpy: [0, 0, 90]}"), "base.rpy[2]"),
        (("gravity: [0, 0, 0]", "gravity: [0, 0, 0]\ntool: {rpy: [7, 0, 0]}"), "tool.rpy[0]"),
    ],
)
def test_degrees_without_unit_refused(change, field):
    text = arm_with(change)
    with pytest.raises(armfile.ArmFileError) as info:
        armfile.parse(text.encode(), "arm.yaml")
    message = str(info.value)
    assert info.value.field == field and "looks like degrees" in message and "deg'" in message
    assert message.startswith(f"arm.yaml:{info.value.line}: {field}: ")
    assert text.splitlines()[info.value.line - 1].strip() == change[1].strip().splitlines()[-1]


def test_degrees_with_unit_give_the_same_arm():
    radians = armfile.parse(arm_with(("limits: [-pi, pi]", "limits: [-2.5, 2.5]")).encode())
    degrees = armfile.parse(
        arm_with(
            ("limits: [-pi, pi]", "limits: [-2.5 rad, 143.2394487827058 deg]"),
            ("alpha: 0\n", "alpha: 0 deg\n"),
        ).encode()
    )
    assert degrees.joints[0].limits == pytest.approx(radians.joints[0].limits, rel=1e-15)
    assert degrees.joints[0].dh[1] == 0.0  # alpha


def test_full_turn_limits_accepted():
    """2 pi written as a rounded decimal (a UR arm's +-6.2832) is within the tolerance."""
    arm = armfile.parse(arm_with(("limits: [-pi, pi]", "limits: [-6.2832, 6.2832]")).encode())
    assert arm.joints[0].limits == (-6.2832, 6.2832)


def test_prismatic_limits_are_lengths():
    """A prismatic joint's limits are metres: a unit is refused there, large values are not angles."""
    text = arm_with(("type: revolute", "type: prismatic"), ("limits: [-pi, pi]", "limits: [0, 10]"))
    assert armfile.parse(text.encode()).joints[0].limits == (0.0, 10.0)
    bad = arm_with(("type: revolute", "type: prismatic"), ("limits: [-pi, pi]", "limits: [0, 10 deg]"))
    with pytest.raises(armfile.ArmFileError, match="only on angles"):
        armfile.parse(bad.encode())


MULTI_TURN_URDF = """<robot name="turner">
  <link name="base"/>
  <link name="rotor"><inertial><mass value="1"/>
    <inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="spin" type="revolute"><parent link="base"/><child link="rotor"/><axis xyz="0 0 1"/>
    <limit lower="-12.566370614359172" upper="12.566370614359172" effort="5" velocity="1"/></joint>
</robot>
"""


def test_urdf_multi_turn_limits_keep_their_unit(tmp_path):
    """A URDF's limits are radians; beyond a turn the imported arm file says so ('rad'), so
    the degree check does not refuse it."""
    from hybridgen.arm import urdf

    path = tmp_path / "turner.urdf"
    path.write_text(MULTI_TURN_URDF)
    text, _ = urdf.to_arm_file(path, "base", "rotor", None, None)
    assert "limits: [-12.566370614359172 rad, 12.566370614359172 rad]" in text
    arm = armfile.parse(text.encode(), "turner.yaml")
    assert arm.joints[0].limits == (-4 * math.pi, 4 * math.pi)
