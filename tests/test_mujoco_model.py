"""MuJoCo as a third independent reference: the MJCF that `hybridgen mjcf` writes, loaded by
MuJoCo, has the generated library's inertia, gravity and Coriolis torques and its tool pose.

MuJoCo shares nothing with either path but the arm file: its own kinematic tree, the composite
rigid body algorithm for M (mj_fullM after mj_forward) and recursive Newton-Euler for the bias
forces qfrc_bias = c + g (gravity on and qd = 0: g; gravity off: c). The model has no joint
damping nor friction loss, the arm file's armature, and contacts are disabled here.

Tolerance 1e-9, normwise as in gen/evidence/verify.py (M against |M|, g against sum m_i |gravity|
|com_i|, c against max(|c|, |M| |qd|^2)). Both sides are backward-stable double computations
(~1e-15); MuJoCo's compiler re-expresses each inertia in its principal axes and each pose as a
quaternion, a few ulps each, and raises singular inertias and zero masses to 1e-12
(gen/analysis/mjcf.py), which moves M and g by ~1e-12 of their scale at most. 1e-9 is 1000 times
that and 1e6 times the agreement measured (~1e-15).
"""

import os
import subprocess
import sys

os.environ.setdefault(
    "MUJOCO_GL", "osmesa"
)  # before mujoco loads: offscreen rendering in gen/analysis/contact.py

import mujoco  # noqa: E402
import numpy as np
import pytest

from conftest import BUNDLED, ROOT, sample_q
from hybridgen import load
from hybridgen.analysis import mjcf
from hybridgen.arm import armfile
from hybridgen.evidence import reference as ref
from hybridgen.evidence.verify import check, norm
from hybridgen.kit import build
from hybridgen.kit.codegen import generate

RTOL = 1e-9
N_CONFIGURATIONS = 1000
PLANAR = ("an_hollerbach_2r", "planar_3r")  # every joint axis along the world z


def test_adjustments_are_reported_and_only_where_needed():
    """The paper's Izz-only links and the Puma's published link 3 are not rigid bodies: the
    model raises their two smaller principal moments to a + b = c and says so."""
    assert len(mjcf.adjustments(armfile.load(ROOT / "arms" / "an_hollerbach_2r.yaml"))) == 2
    assert mjcf.adjustments(armfile.load(ROOT / "arms" / "panda.yaml")) == []
    inertia = np.diag([0.0125, 0.066, 0.086])
    moments = np.linalg.eigvalsh(mjcf.physical_inertia(inertia))
    assert moments == pytest.approx([0.0125 + 0.00375, 0.066 + 0.00375, 0.086], rel=1e-12)


def mujoco_model(arm):
    model = mujoco.MjModel.from_xml_string(mjcf.model_xml(arm))
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    return model, mujoco.MjData(model)


@pytest.mark.parametrize("name", BUNDLED)
def test_model_has_the_arm_data(name):
    arm = armfile.load(ROOT / "arms" / f"{name}.yaml")
    model, _ = mujoco_model(arm)
    assert model.nq == model.nv == arm.nq
    assert np.all(model.dof_damping == 0) and np.all(model.dof_frictionloss == 0)
    assert np.array_equal(model.dof_armature, [j.armature for j in arm.joints])
    for i, joint in enumerate(arm.joints):
        assert model.jnt_type[i] == (
            mujoco.mjtJoint.mjJNT_HINGE if joint.revolute else mujoco.mjtJoint.mjJNT_SLIDE
        )
        assert bool(model.jnt_limited[i]) == (joint.limits is not None)
        if joint.limits:
            assert tuple(model.jnt_range[i]) == joint.limits


def physical_library(arm, folder):
    """The library of ``arm`` with the inertias the MuJoCo model holds (mjcf.physical_arm)."""
    physical = mjcf.physical_arm(arm)
    for file, text in generate(physical).items():
        (folder / file).write_text(text)
    build.compile_library(folder, arm.name)
    return physical, load(folder)


@pytest.mark.parametrize("name", BUNDLED)
def test_mujoco_dynamics_match_the_library(compiled, tmp_path, name):
    """Against the bundled library itself where the MuJoCo model could take the arm file's
    inertias (or the arm is planar, where raising the moments about the in-plane axes changes
    nothing: the paper's arm); else against the library of the same arm with MuJoCo's."""
    arm, lib = compiled(name)
    if mjcf.adjustments(arm) and name not in PLANAR:
        arm, lib = physical_library(arm, tmp_path)
    model, data = mujoco_model(arm)
    gravity = model.opt.gravity.copy()
    rng = np.random.default_rng(2024)
    M_mj = np.zeros((arm.nq, arm.nq))
    site = model.site("tool").id
    for q in sample_q(arm, rng, N_CONFIGURATIONS):
        qd = rng.normal(size=arm.nq)
        frames = ref.link_frames(arm, q)
        g_scale = max(
            sum(j.mass * norm(arm.gravity) * norm(f[:3, 3]) for j, f in zip(arm.joints, frames[1:])), 1e-300
        )
        model.opt.gravity[:] = gravity
        data.qpos[:], data.qvel[:] = q, 0
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, M_mj)
        M = lib.inertia(q)
        check("inertia", lib.inertia(q), M_mj, norm(M_mj), RTOL)
        check("gravity", lib.gravity(q), data.qfrc_bias, g_scale, RTOL)
        T = lib.fk(q)
        check("tool position", T[:3, 3], data.site_xpos[site], max(1.0, norm(T[:3, 3])), RTOL)
        check("tool rotation", T[:3, :3], data.site_xmat[site].reshape(3, 3), 1.0, RTOL)
        model.opt.gravity[:] = 0
        data.qvel[:] = qd
        mujoco.mj_forward(model, data)
        c = lib.coriolis(q, qd)
        check("coriolis", c, data.qfrc_bias, max(norm(c), norm(M) * norm(qd) ** 2), RTOL)


def test_mjcf_command(tmp_path):
    out = tmp_path / "panda.xml"
    ran = subprocess.run(
        [sys.executable, "-m", "hybridgen", "mjcf", str(ROOT / "arms" / "panda.yaml"), "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert ran.returncode == 0, ran.stderr
    assert mujoco.MjModel.from_xml_path(str(out)).nv == 7
    (tmp_path / "notes.xml").write_text("<mine/>")
    refused = subprocess.run(
        [sys.executable, "-m", "hybridgen", "mjcf", "panda", "--out", str(tmp_path / "notes.xml")],
        capture_output=True,
        text=True,
    )
    assert refused.returncode == 2 and "not written by hybridgen" in refused.stderr
    assert (tmp_path / "notes.xml").read_text() == "<mine/>"
    again = subprocess.run(
        [sys.executable, "-m", "hybridgen", "mjcf", "panda", "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert again.returncode == 0, again.stderr  # its own earlier output
    edited = out.read_text() + "<!-- a floor added by hand -->\n"
    out.write_text(edited)
    kept = subprocess.run(
        [sys.executable, "-m", "hybridgen", "mjcf", "panda", "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert kept.returncode == 2 and "was edited since hybridgen mjcf wrote it" in kept.stderr, kept.stderr
    assert out.read_text() == edited  # the hand edit survives; --force would replace it
    bad = subprocess.run(
        [sys.executable, "-m", "hybridgen", "mjcf", str(tmp_path / "missing.yaml"), "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert (
        bad.returncode == 2
        and bad.stderr.startswith("hybridgen: error:")
        and len(bad.stderr.splitlines()) == 1
    )
