"""An arm file the project does not ship, through the public CLI: modified DH, a prismatic
joint, base and tool frames with rotations, expressions; then the massless-arm error."""

import subprocess
import sys

import numpy as np
import pytest

from hybridgen import HybridgenError, load
from hybridgen.arm import armfile
from hybridgen.evidence import verify

NEW_ARM = """
name: scara_like
convention: modified
gravity: [0, 0, -9.81]
task: [x, y, z, rz]
base: {xyz: [0.1, -0.2, 0.3], rpy: [0.1, -0.2, pi/6]}
tool: {xyz: [0, 0.05, 0.12], rpy: [pi/2, 0, -pi/4]}
joints:
  - {type: revolute, a: 0, alpha: 0, d: 0.4, theta: 0, limits: [-2.5, 2.5],
     mass: 5, com: [0.1, 0, -0.05], inertia: [0.05, 0.06, 0.04, 0.001, 0.002, -0.001], armature: 0.3}
  - {type: revolute, a: 0.35, alpha: pi/12, d: 0, theta: -pi/8, limits: [-2.5, 2.5],
     mass: 3, com: [0.15, 0.01, 0], inertia: [0.02, 0.03, 0.03, 0, 0.001, 0], armature: 0.2}
  - {type: prismatic, a: 0.3, alpha: pi, d: 0.1, theta: 0.2, limits: [0.0, 0.3],
     mass: 1, com: [0, 0, 0.1], inertia: [0.01, 0.01, 0.001, 0, 0, 0], armature: 0.5}
  - {type: revolute, a: 0, alpha: 0, d: 0.05, theta: 0, limits: [-3, 3],
     mass: 0.5, com: [0, 0, 0.02], inertia: [0.001, 0.001, 0.0005, 0, 0, 0]}
"""


def codegen(tmp_path, text, name):
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    out = tmp_path / "out" / name
    result = subprocess.run(
        [sys.executable, "-m", "hybridgen", "codegen", str(path), "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    return armfile.load(path), load(out)


def test_new_arm_matches_reference(tmp_path):
    arm, lib = codegen(tmp_path, NEW_ARM, "scara_like")
    assert (lib.nq, lib.nt) == (4, 4)
    rng = np.random.default_rng(5)
    for _ in range(300):
        verify.check_case(arm, lib, verify.random_case(arm, rng), 1e-10, lib.manifest["numerics"])


def test_massless_arm_has_no_forward_dynamics(tmp_path):
    text = NEW_ARM.replace("scara_like", "massless")
    for field in ("mass: 5", "mass: 3", "mass: 1", "mass: 0.5"):
        text = text.replace(field, "mass: 0")
    text = text.replace("armature: 0.3", "armature: 0").replace("armature: 0.2", "armature: 0")
    text = text.replace("armature: 0.5", "armature: 0")
    text = text.replace("inertia: [0.05, 0.06, 0.04, 0.001, 0.002, -0.001]", "inertia: [0, 0, 0, 0, 0, 0]")
    text = text.replace("inertia: [0.02, 0.03, 0.03, 0, 0.001, 0]", "inertia: [0, 0, 0, 0, 0, 0]")
    text = text.replace("inertia: [0.01, 0.01, 0.001, 0, 0, 0]", "inertia: [0, 0, 0, 0, 0, 0]")
    text = text.replace("inertia: [0.001, 0.001, 0.0005, 0, 0, 0]", "inertia: [0, 0, 0, 0, 0, 0]")
    arm, lib = codegen(tmp_path, text, "massless")
    assert all(j.mass == 0 for j in arm.joints)
    q = np.array([0.1, 0.2, 0.1, 0.3])
    assert np.all(lib.inertia(q) == 0)
    with pytest.raises(HybridgenError, match="ERR_SINGULAR"):
        lib.forward_dynamics(q, np.zeros(4), np.ones(4))
