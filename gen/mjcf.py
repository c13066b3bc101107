"""An :class:`~hybridgen.armfile.Arm` -> a MuJoCo model (MJCF XML) of the same arm.

One body per joint, so that MuJoCo's joint sits at the body origin and moves along or about
the body's z axis:
- standard DH, ``T_i = Rz(theta + q) Tz(d) Tx(a) Rx(alpha) = Rz(q) F_i`` (``Tz(q) F_i`` for a
  prismatic joint), ``F_i`` the transform at q = 0: body i is frame i-1 moved by the joint,
  placed at ``F_{i-1}`` in body i-1 (at the base for i = 1), and link frame i is ``F_i`` in it.
- modified DH, ``T_i = F_i Rz(q)`` (``F_i Tz(q)``): body i is link frame i, placed at ``F_i``
  in body i-1.
Each body's inertial is the link's centre of mass and inertia expressed in the body frame;
armature and limits are copied, there is no damping nor friction loss. The tool is a
massless body ``tool`` fixed to the last link at the tool frame, with a site ``tool`` and a
sphere ``tool_tip`` (the only geom that collides: the links' capsules are for pictures).
Numbers are written with ``repr`` (shortest exact decimal), so MuJoCo reads the arm file's
values exactly.
"""
from __future__ import annotations

import numpy as np

from . import reference
from .armfile import Arm

TIP_RADIUS = 0.01  # m, the tool-tip sphere
LINK_RADIUS = 0.02  # m, the links' (visual) capsules
MIN_MOMENT = 1e-12  # kg m^2, see _positive
MIN_MASS = 1e-12  # kg: MuJoCo refuses a massless moving body; the change is as small as MIN_MOMENT's


def _numbers(values) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(values))


def _pose(transform: np.ndarray) -> str:
    """pos and xyaxes attributes of a 4x4 transform (xyaxes: the first two columns of R)."""
    return f'pos="{_numbers(transform[:3, 3])}" xyaxes="{_numbers(transform[:3, :2].T)}"'


def _fixed_part(arm: Arm, i: int) -> np.ndarray:
    """F_i: link i's DH transform at q = 0."""
    j = arm.joints[i]
    return reference.dh_transform(arm.convention, j.a, j.alpha, j.d, j.theta)


def _positive(inertia: np.ndarray) -> np.ndarray:
    """MuJoCo refuses a singular inertia (a slender rod's zero moment about its axis, a link
    with no rotational inertia): principal moments below MIN_MOMENT are raised to it, which
    changes M(q) by at most MIN_MOMENT per entry (far below the 1e-9 relative agreement the
    tests ask for). A non-singular inertia is written unchanged."""
    moments, axes = np.linalg.eigh(inertia)
    if moments[0] >= MIN_MOMENT:
        return inertia
    return axes @ np.diag(np.maximum(moments, MIN_MOMENT)) @ axes.T


def _inertial(arm: Arm, i: int, link_frame: np.ndarray) -> str:
    """Link i's mass, centre of mass and inertia (about the centre of mass) in the body frame."""
    joint, rotation = arm.joints[i], link_frame[:3, :3]
    com = link_frame[:3, :3] @ np.asarray(joint.com) + link_frame[:3, 3]
    I = rotation @ _positive(joint.inertia_matrix()) @ rotation.T
    full = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]  # MuJoCo's order: xx yy zz xy xz yz
    return f'<inertial pos="{_numbers(com)}" mass="{max(float(joint.mass), MIN_MASS)!r}" fullinertia="{_numbers(full)}"/>'


def _joint(arm: Arm, i: int) -> str:
    joint = arm.joints[i]
    kind = "hinge" if joint.revolute else "slide"
    limits = (f' limited="true" range="{_numbers(joint.limits)}"' if joint.limits else ' limited="false"')
    return (f'<joint name="q{i + 1}" type="{kind}" pos="0 0 0" axis="0 0 1"{limits} '
            f'armature="{float(joint.armature)!r}" damping="0" frictionloss="0"/>')


def _capsule(end: np.ndarray) -> str:
    if np.linalg.norm(end) < 1e-6:
        return f'<geom type="sphere" size="{LINK_RADIUS!r}" contype="0" conaffinity="0" group="1"/>'
    return (f'<geom type="capsule" fromto="0 0 0 {_numbers(end)}" size="{LINK_RADIUS!r}" contype="0" '
            'conaffinity="0" group="1"/>')


def body_tree(arm: Arm, indent: str = "    ") -> list[str]:
    """The arm's nested <body> elements, for a <worldbody>."""
    standard = arm.convention == "standard"
    base = reference.fixed_transform(arm.base)
    tool = reference.fixed_transform(arm.tool)
    lines, depth = [], 0
    for i in range(arm.nq):
        if standard:
            placement = base if i == 0 else _fixed_part(arm, i - 1)
            link_frame = _fixed_part(arm, i)
        else:
            placement = (base if i == 0 else np.eye(4)) @ _fixed_part(arm, i)
            link_frame = np.eye(4)
        pad = indent * (depth + 1)
        lines.append(f'{indent * depth}<body name="link{i + 1}" {_pose(placement)}>')
        lines.append(pad + _joint(arm, i))
        lines.append(pad + _inertial(arm, i, link_frame))
        # the capsule runs to the next joint's origin (standard: link frame i's)
        end = link_frame if standard else (_fixed_part(arm, i + 1) if i + 1 < arm.nq else tool)
        lines.append(pad + _capsule(end[:3, 3]))
        depth += 1
    tip = (_fixed_part(arm, arm.nq - 1) if standard else np.eye(4)) @ tool
    pad = indent * (depth + 1)
    lines += [f'{indent * depth}<body name="tool" {_pose(tip)}>',
              f'{pad}<site name="tool" size="{TIP_RADIUS / 2!r}"/>',
              f'{pad}<geom name="tool_tip" type="sphere" size="{TIP_RADIUS!r}" mass="0" rgba="0.9 0.3 0.2 1"/>',
              f'{indent * depth}</body>']
    for d in reversed(range(arm.nq)):
        lines.append(f'{indent * d}</body>')
    return lines


def model_xml(arm: Arm, world: str = "", timestep: float = 1e-3, extra: str = "") -> str:
    """The MJCF text of the arm. ``world`` is inserted into <worldbody> (a table, a wall) and
    ``extra`` after it (sensors, contact settings)."""
    body = "\n".join("    " + line for line in body_tree(arm))
    return f"""<mujoco model="{arm.name}">
  <!-- GENERATED by hybridgen from an arm file with sha256 {arm.sha256} -->
  <compiler angle="radian" inertiafromgeom="false" autolimits="false"/>
  <option timestep="{timestep!r}" gravity="{_numbers(arm.gravity)}"/>
  <visual><global offwidth="640" offheight="480"/></visual>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
{world}{body}
  </worldbody>
  <sensor>
    <force name="tool_force" site="tool"/>
  </sensor>
{extra}</mujoco>
"""
