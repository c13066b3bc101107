"""Section 6 reproduced from the generated C library (gen/analysis/paper.py): the numbers the paper
states, and the time-domain behaviour the issue describes, with stated thresholds."""

import subprocess
import sys

import numpy as np
import pytest

from hybridgen.analysis import paper


@pytest.fixture(scope="module")
def results(compiled):
    return paper.reproduce(compiled("an_hollerbach_2r")[1])


def test_crossing_near_79_degrees(results):
    """An & Hollerbach: the transition is at approximately 79 deg (read off a root locus
    over 70-90 deg, so we allow 1 deg), symmetric in theta2."""
    crossings = sorted(results["crossings_original"])
    assert len(crossings) == 2
    assert crossings[0] == pytest.approx(-crossings[1], abs=1e-9)
    assert abs(crossings[1] - 79.0) < 1.0


def test_original_unstable_exactly_inside_the_crossing(results):
    deg = np.abs(np.rad2deg(results["theta2"]))
    unstable = results["margin_original"] > 0
    assert np.array_equal(unstable, deg < results["crossings_original"][-1])


def test_min_norm_never_has_a_right_half_plane_pole(results):
    assert np.max(results["margin_min_norm"]) < 0
    re, _, n_structural = results["poles_min_norm"]
    assert np.all(n_structural == 2)  # rank(SJ) = 1: two structural zeros, two real poles


def test_figure3_signs(results):
    """Figure 3: the original's inner product is negative for 0 < |theta2| < 90 deg and
    within [0, 1] beyond; the minimum-norm one is within [0, 1] everywhere (eq. 13)."""
    tol = results["condition_tol"]
    deg = np.abs(np.rad2deg(results["theta2"]))
    for sign in "+-":
        original, min_norm = results[f"fig3_original_{sign}"], results[f"fig3_min_norm_{sign}"]
        assert np.all(original[deg < 89.9] < -tol)
        assert np.all((original[deg > 90.1] >= -tol) & (original[deg > 90.1] <= 1 + tol))
        assert np.all((min_norm >= -tol) & (min_norm <= 1 + tol))
    assert np.array_equal(results["fig3_original_+"], results["fig3_original_-"])  # quadratic in theta_e


def test_time_domain_original_diverges_at_the_pole_rate(results):
    response = results["response_original"]
    assert results["growth_rate_original"] == pytest.approx(results["unstable_pole_at_equilibrium"], rel=0.01)
    assert np.max(np.abs(np.rad2deg(response.q - paper.EQUILIBRIUM))) > 20  # folds away by tens of degrees


def test_time_domain_min_norm_converges_in_y_and_drifts_freely_in_x(results):
    response = results["response_min_norm"]
    assert abs(response.y_error[-1]) < 1e-3 * abs(response.y_error[0])
    # The drift is uniform motion along x (no stiffness or damping without contact): the joint
    # velocity changes by less than 5% over the last second, and stays below 0.1 rad/s.
    last_second = response.t > paper.DURATION - 1.0
    qd = response.qd[last_second]
    assert np.max(np.abs(qd - qd[-1])) < 0.05 * np.max(np.abs(qd[-1]))
    assert np.max(np.abs(qd)) < 0.1
    assert np.max(np.abs(np.rad2deg(response.q - paper.EQUILIBRIUM))) < 10


def test_make_paper_writes_figures_and_report(tmp_path, results):
    out = tmp_path / "paper"
    result = subprocess.run(
        [sys.executable, "-m", "hybridgen", "paper", "--out", str(out)], capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr
    for name in (
        "fig3_sufficient_condition.png",
        "fig4_root_locus_original.png",
        "fig5_root_locus_min_norm.png",
        "fig6_time_response.png",
        "fig7_contact_margin.png",
        "fig8_root_locus_damped.png",
        "fig9_sampled_intervals.png",
        "report.md",
    ):
        assert (out / name).stat().st_size > 0
    report = (out / "report.md").read_text()
    assert "## The sampled loop at 1 kHz" in report and "### Remedies: min_norm" in report
    for formulation in ("original", "min_norm"):  # the printed summary: one line per formulation and delay
        for delay in (0, 1):
            assert result.stdout.count(f"1000 Hz, delay {delay}, {formulation} (kf = 1): stable k (N/m)") == 1
    assert f"{results['crossings_original'][-1]:.4f} deg" in report
    assert "## In contact with a wall" in report
    assert (
        "| damped (not in the paper): eq. 13 and no right-half-plane pole | - | eq. 13 everywhere" in report
    )
