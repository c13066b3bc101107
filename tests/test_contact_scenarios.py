"""`hybridgen contact`: the generated controller driving MuJoCo (gen/analysis/contact.py), short runs.

Wall (the paper's arm, k = 1e4 N/m, theta2 = 60 and 120 deg, both formulations, the defaults:
1 kHz, delay 0, 100 semi-implicit Euler substeps per period): the rate of the least stable mode
measured in the simulation agrees with the sampled loop's ln(radius) / T (poles_sampled) in sign
and within RATE_RTOL = 5 % plus contact.rate_floor() (0.04 1/s here); the tolerance's reasons and
the cases on both sides of the stability boundary are in test_sampled_mujoco.py. The command's
flags (--rate, --delay, --stiffness, --kf, --substeps, --integrator) reach the runs, and bad
values get one line and exit 2.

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

from pathlib import Path  # noqa: E402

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


def test_wall_agrees_with_the_sampled_loop(compiled, tmp_path):
    arm, lib = compiled("an_hollerbach_2r")
    results = contact.run(arm, lib, "wall", tmp_path)
    assert results["loop"] == contact.Loop().as_dict() and results["loop"]["timestep_s"] == 1e-5
    runs = {(r["setup"], r["formulation"]): r for r in results["runs"]}
    assert len(runs) == 4
    for run in runs.values():
        assert run["reference"].startswith("sampled") and run["stiffness_N_per_m"] == 1e4
        assert run["agrees"] and run["contact_kept"], run
        assert abs(run["measured_rate"] - run["predicted_rate"]) <= run["rate_tolerance"]
        assert run["rate_tolerance"] <= contact.RATE_RTOL * abs(run["predicted_rate"]) + 0.05
    # theta2 = 60 deg: the original grows (radius 1.0226), the others decay
    grows = runs[("theta2=60deg", "original")]
    assert grows["radius"] > 1 and grows["measured_rate"] > 0
    for key in (("theta2=60deg", "min_norm"), ("theta2=120deg", "original"), ("theta2=120deg", "min_norm")):
        assert runs[key]["radius"] < 1 and runs[key]["measured_rate"] < 0, runs[key]
        assert not runs[key]["contact_lost"] and not runs[key]["diverged"]
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["runs"] == results["runs"]
    assert (tmp_path / "force_position.png").stat().st_size > 0


@pytest.mark.parametrize("scenario", ["table", "tilted"])
def test_panda_presses_and_traces(compiled, tmp_path, scenario, monkeypatch):
    import matplotlib.figure

    arm, lib = compiled("panda")
    titles = []  # force_position.png says which run it is of (new-user pass 14: only "table")
    save = matplotlib.figure.Figure.savefig
    monkeypatch.setattr(
        matplotlib.figure.Figure,
        "savefig",
        lambda fig, *a, **k: (titles.append(fig._suptitle and fig._suptitle.get_text()), save(fig, *a, **k)),
    )
    results = contact.run(arm, lib, scenario, tmp_path, duration=0.3)
    assert f"panda, scenario {scenario}, 1000 Hz, delay 0" in titles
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


def test_circle_velocity_is_the_targets_derivative(compiled):
    """The fed-forward velocity is d/dt of the target's position (central differences, error
    O(h^2 r w^3) ~ 1e-12 m/s at h = 1e-5 s, roundoff ~ 1e-16 m / h = 1e-11 m/s: 1e-9 is safe),
    inside the speed ramp, across its end and after it; it starts from rest, and once at speed it
    is r w = 0.05 m * 2 pi / 4 s along the surface."""
    _, lib = compiled("panda")
    for tilt in (0.0, 20.0):
        setup = contact.surface_setups(lib, tilt, 6.0)[0]
        h = 1e-5
        for t in (0.0 + h, 0.3, contact.RAMP - h, contact.RAMP, contact.RAMP + h, 2.7):
            numeric = (setup.target(t + h)[:3, 3] - setup.target(t - h)[:3, 3]) / (2 * h)
            assert np.allclose(setup.velocity(t)[:3], numeric, atol=1e-9, rtol=0), (tilt, t)
            assert np.all(setup.velocity(t)[3:] == 0)
        assert np.all(setup.velocity(0.0) == 0)
        assert abs(np.linalg.norm(setup.velocity(3.0)[:3]) - 0.05 * 2 * np.pi / 4) < 1e-15
        assert abs(setup.normal @ setup.velocity(3.0)[:3]) < 1e-15


def test_circle_acceleration_is_the_velocitys_derivative(compiled):
    """The fed-forward acceleration is d/dt of the fed-forward velocity (central differences,
    error h^2 / 6 times the third derivative, ~ 2e-10 m/s^2 at h = 1e-5 s for the ramp's
    <~ 10 m/s^4, roundoff ~ 1e-16 m/s / h = 1e-11 m/s^2: 1e-8 is safe), inside the speed ramp,
    across its end and after it; it starts from rest, and once at speed it is the centripetal
    r w^2 = 0.05 m (2 pi / 4 s)^2, in the surface plane, towards one fixed centre."""
    _, lib = compiled("panda")
    for tilt in (0.0, 20.0):
        setup = contact.surface_setups(lib, tilt, 6.0)[0]
        h = 1e-5
        for t in (0.0 + h, 0.3, contact.RAMP - h, contact.RAMP, contact.RAMP + h, 2.7):
            numeric = (setup.velocity(t + h) - setup.velocity(t - h)) / (2 * h)
            assert np.allclose(setup.acceleration(t), numeric, atol=1e-8, rtol=0), (tilt, t)
            assert np.all(setup.acceleration(t)[3:] == 0)
        assert np.all(setup.acceleration(0.0) == 0)
        centres = []
        for t in (3.0, 4.1):
            a = setup.acceleration(t)[:3]
            assert abs(np.linalg.norm(a) - 0.05 * (2 * np.pi / 4) ** 2) < 1e-15
            assert abs(setup.normal @ a) < 1e-15
            centres.append(setup.target(t)[:3, 3] + 0.05 * a / np.linalg.norm(a))
        assert np.allclose(centres[0], centres[1], atol=1e-15, rtol=0)


def test_acceleration_feed_forward_halves_the_circle_error(compiled, tmp_path):
    """Issue 21: with xd_des and xdd_des fed forward the table circle's position error RMS is at
    most half the paper's law's (docs/contact.md: 27-131x at 100 substeps over 6 s). A cheap
    version: 2.5 s (the ramp and 1.5 s at speed), one Euler step per period."""
    arm, lib = compiled("panda")
    loop = contact.Loop(substeps=1)
    rms = {}
    for fed in ("none", "acceleration"):
        results = contact.run(arm, lib, "table", tmp_path / fed, duration=2.5, feed_forward=fed, loop=loop)
        for run in results["runs"]:
            assert run["acceleration_feed_forward"] == (fed == "acceleration")
            rms[fed, run["formulation"]] = run["position_error_rms_m"]
    for formulation in ("original", "min_norm"):
        assert rms["acceleration", formulation] <= 0.5 * rms["none", formulation], rms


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


def contact_command(*args):
    return subprocess.run(
        [sys.executable, "-m", "hybridgen", "contact", *map(str, args)], capture_output=True, text=True
    )


def library_folder(lib):
    """The folder of a compiled fixture's library (the shared object's), for --library."""
    return Path(lib._dll._name).parent


def test_contact_command_takes_the_loop(compiled, tmp_path):
    """The flags reach the runs: metrics.json's loop and wall, and the printed prediction."""
    _, lib = compiled("an_hollerbach_2r")
    ran = contact_command(
        ROOT / "arms" / "an_hollerbach_2r.yaml", "--scenario", "wall", "--library", library_folder(lib),
        "--out", tmp_path, "--duration", "0.1", "--rate", "500", "--delay", "1", "--stiffness", "3e4",
        "--kf", "0.5", "--substeps", "20", "--integrator", "rk4",
    )  # fmt: skip
    assert ran.returncode == 0, ran.stderr
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["loop"] == {
        "rate": 500.0, "delay": 1, "substeps": 20, "integrator": "rk4", "period_s": 0.002, "timestep_s": 1e-4,
    }  # fmt: skip
    assert len(metrics["runs"]) == 4
    for run in metrics["runs"]:
        assert run["stiffness_N_per_m"] == 3e4 and run["kf"] == 0.5 and run["loop"] == metrics["loop"]
        assert (
            f"predicted radius {run['radius']:.6f}, ln(radius)/T {run['sampled_rate']:.3f} 1/s" in ran.stdout
        )
        assert f"measured rate {run['measured_rate']:.3f} 1/s" in ran.stdout
    # each run says whether the simulation blew up, and a growing loop is called unstable: a
    # run that did not blow up printed 'diverged False' beside a positive rate (new-user pass 13)
    lines = ran.stdout.splitlines()
    growing = [r["measured_rate"] > 0 for r in metrics["runs"]]  # 60 deg grows here, 120 deg decays
    assert sum("no blow-up (|qd| <= 1000 rad/s, m/s) to the end" in line for line in lines) == sum(
        not r["diverged"] for r in metrics["runs"]
    )
    assert sum("(growing: the loop is unstable)" in line for line in lines) == sum(growing) == 2
    assert "diverged False" not in ran.stdout


def test_panda_scenarios_take_rate_delay_substeps(compiled, tmp_path):
    _, lib = compiled("panda")
    ran = contact_command(
        "panda", "--scenario", "table", "--library", library_folder(lib), "--out", tmp_path,
        "--duration", "0.02", "--rate", "500", "--delay", "1", "--substeps", "5",
    )  # fmt: skip
    assert ran.returncode == 0, ran.stderr
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert (
        metrics["loop"]["rate"] == 500 and metrics["loop"]["delay"] == 1 and metrics["loop"]["substeps"] == 5
    )
    assert all("measured_rate" not in run for run in metrics["runs"])  # no measured rate for the Panda


def test_contact_command_errors(compiled, tmp_path):
    _, lib = compiled("an_hollerbach_2r")
    wall = [ROOT / "arms" / "an_hollerbach_2r.yaml", "--scenario", "wall"]
    for args in (
        [ROOT / "arms" / "an_hollerbach_2r.yaml", "--scenario", "table"],
        [*wall, "--library", ROOT / "generated" / "panda"],
        [*wall, "--rate", "0"],
        [*wall, "--delay", "2"],
        [*wall, "--stiffness", "-1e4"],
        [*wall, "--kf", "-1"],
        [*wall, "--substeps", "0"],
        [*wall, "--integrator", "rk45"],
        ["panda", "--scenario", "tilted", "--kf", "0.5"],  # kf: the wall's parameter only
        ["panda", "--scenario", "table", "--stiffness", "0"],
        [*wall, "--library", library_folder(lib), "--rate", "10", "--duration", "0.1"],  # < 2 periods
    ):
        ran = contact_command(*args, "--out", tmp_path / "out")
        assert ran.returncode == 2 and "error:" in ran.stderr.splitlines()[0], (args, ran.stderr)
        assert len(ran.stderr.strip().splitlines()) == 1, (args, ran.stderr)
        assert "Traceback" not in ran.stderr


def test_contact_without_scipy_says_how_to_install_it(tmp_path):
    """scipy made unimportable (a module of that name that raises ImportError, first on the path):
    refused at once with the sim extra's install command (the sampled loop's full_loop needs it)."""
    shadow = tmp_path / "no_scipy"
    shadow.mkdir()
    (shadow / "scipy.py").write_text("raise ImportError('simulated: scipy is not installed')\n")
    ran = subprocess.run(
        [sys.executable, "-m", "hybridgen", "contact", "an_hollerbach_2r", "--scenario", "wall", "--out",
         str(tmp_path / "out")],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(shadow)},
    )  # fmt: skip
    assert ran.returncode == 2 and len(ran.stderr.strip().splitlines()) == 1, ran.stderr
    assert (
        ran.stderr.startswith("hybridgen: error: contact needs scipy")
        and "pip install 'hybridgen[sim]'" in ran.stderr
    )
    assert not (tmp_path / "out").exists()
