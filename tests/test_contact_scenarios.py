"""`hybridgen contact`: the generated controller driving MuJoCo (gen/analysis/contact.py), short runs.

Wall (the paper's arm, k = 1e4 N/m, theta2 = 60 and 120 deg, both formulations): the rate of
the least stable mode measured in the simulation agrees with poles_contact in sign and within
RATE_RTOL = 5 %. The simulation differs from the linearization by the 1 kHz sampling (the
controller holds its torque for 1 ms: a phase lag of omega dt / 2 = 5 % of a radian for the
wall mode at ~100 rad/s), MuJoCo's soft-contact added mass (0.1 %) and the fit; the largest
deviation measured is 1.3 %.

Table and tilted surface (the Panda, 10 N): 0.3 s, which covers the contact transient; the
bounds are sanity limits, stated: contact kept, nothing diverged, the force error at the end
within 5 % of the 10 N asked, penetration within twice the static 1 mm, the position error
below 20 % of the circle's 5 cm radius.
"""

import ctypes.util
import json
import os
import subprocess
import sys

os.environ.setdefault("MUJOCO_GL", "osmesa")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from conftest import ROOT  # noqa: E402
from hybridgen.analysis import contact  # noqa: E402


def rendering_available():
    if ctypes.util.find_library("OSMesa") is None:
        message = "missing libOSMesa: apt-get install libosmesa6"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)


def test_wall_agrees_with_the_linearization(compiled, tmp_path):
    arm, lib = compiled("an_hollerbach_2r")
    results = contact.run(arm, lib, "wall", tmp_path)
    runs = {(r["setup"], r["formulation"]): r for r in results["runs"]}
    assert len(runs) == 4
    for run in runs.values():
        assert run["agrees"], run
        assert abs(run["measured_rate"] - run["predicted_rate"]) <= contact.RATE_RTOL * abs(
            run["predicted_rate"]
        )
    # theta2 = 60 deg: the original grows (and leaves the wall), the minimum-norm decays
    grows = runs[("theta2=60deg", "original")]
    assert grows["predicted_rate"] > 0 and grows["measured_rate"] > 0 and grows["contact_lost"]
    for key in (("theta2=60deg", "min_norm"), ("theta2=120deg", "original"), ("theta2=120deg", "min_norm")):
        assert runs[key]["measured_rate"] < 0 and not runs[key]["contact_lost"] and not runs[key]["diverged"]
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["runs"] == results["runs"]
    assert (tmp_path / "force_position.png").stat().st_size > 0


@pytest.mark.parametrize("scenario", ["table", "tilted"])
def test_panda_presses_and_traces(compiled, tmp_path, scenario):
    arm, lib = compiled("panda")
    results = contact.run(arm, lib, scenario, tmp_path, duration=0.3)
    assert len(results["runs"]) == 2
    for run in results["runs"]:
        assert not run["contact_lost"] and not run["diverged"], run
        assert run["force_error_steady_N"] <= 0.05 * contact.FORCE
        assert run["peak_penetration_m"] <= 2 * contact.FORCE / 1e4
        assert run["position_error_rms_m"] <= 0.2 * 0.05
    assert set(json.loads((tmp_path / "metrics.json").read_text())) >= {"runs", "plot", "frame"}


def test_tilted_compliance_frame_is_a_projector(compiled):
    _, lib = compiled("panda")
    setup = contact.surface_setups(lib, 20.0, 0.1)[0]
    assert np.allclose(setup.S @ setup.S, setup.S, atol=1e-15) and np.allclose(setup.S, setup.S.T, atol=1e-15)
    free = np.eye(6) - setup.S
    assert np.allclose(
        free[:3, :3], np.outer(setup.normal, setup.normal), atol=1e-15
    )  # only the normal force row
    assert abs(setup.normal[2] - np.cos(np.deg2rad(20.0))) < 1e-15


def test_contact_command_renders_a_frame(tmp_path):
    rendering_available()
    ran = subprocess.run(
        [
            sys.executable,
            "-m",
            "hybridgen",
            "contact",
            str(ROOT / "arms" / "an_hollerbach_2r.yaml"),
            "--scenario",
            "wall",
            "--out",
            str(tmp_path),
            "--duration",
            "0.05",
        ],
        capture_output=True,
        text=True,
    )
    assert ran.returncode == 0, ran.stderr
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["frame"] == "frame.png" and (tmp_path / "frame.png").stat().st_size > 0


def test_contact_command_errors(tmp_path):
    for args in (
        ["--scenario", "table"],
        ["--scenario", "wall", "--library", str(ROOT / "generated" / "panda")],
    ):
        ran = subprocess.run(
            [
                sys.executable,
                "-m",
                "hybridgen",
                "contact",
                str(ROOT / "arms" / "an_hollerbach_2r.yaml"),
                "--out",
                str(tmp_path),
                *args,
            ],
            capture_output=True,
            text=True,
        )
        assert ran.returncode == 2 and ran.stderr.startswith("hybridgen: error:"), ran.stderr
        assert len(ran.stderr.strip().splitlines()) == 1
