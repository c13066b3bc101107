"""Torque limits, the safe hold, damped self-motion, and the study of `hybridgen safety`.

References: numpy.clip for P_saturate, gen/evidence/reference.py for P_hold (g(q) - kv qd, g by
recursive Newton-Euler) and P_null_space (N = I - pinv(J) J from LAPACK's SVD); the limits
in the header and the manifest against the arm file."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest
from test_singular_configurations import SINGULAR

from conftest import BUNDLED, ROOT, sample_q
from hybridgen import HybridgenError
from hybridgen.analysis import safety
from hybridgen.arm import armfile
from hybridgen.evidence import reference as ref
from hybridgen.evidence.verify import check, norm, range_cond

RTOL = 1e-10  # double; see gen/evidence/verify.py


@pytest.mark.parametrize("name", BUNDLED)
def test_saturate_is_a_clip_to_the_effort_limits(compiled, name):
    """Exactly numpy.clip to +-effort (clamping is exact), joints without a limit unchanged,
    n_clamped the number of entries beyond their limit; non-finite input refused."""
    arm, lib = compiled(name)
    rng = np.random.default_rng(31)
    for scale in (1.0, 30.0, 300.0):
        tau = scale * rng.normal(size=arm.nq)
        got, n = lib.saturate(tau)
        want, n_want = ref.saturate(arm, tau)
        assert np.array_equal(got, want) and n == n_want
    if any(j.effort is not None for j in arm.joints):
        limit = np.array([j.effort or 0.0 for j in arm.joints])
        assert lib.saturate(10 * limit)[1] == sum(j.effort is not None for j in arm.joints)
    with pytest.raises(HybridgenError, match="ERR_NONFINITE"):
        lib.saturate(np.full(arm.nq, np.inf))


def _initializer(header: str, macro: str) -> list[float]:
    body = re.search(rf"#define {macro} \{{ (.*?) \}}", header)[1]
    return [float(v.rstrip("f")) for v in body.split(", ")]


@pytest.mark.parametrize("name", BUNDLED)
def test_limits_and_damping_in_header_and_manifest(name):
    arm = armfile.load(ROOT / "arms" / f"{name}.yaml")
    folder = ROOT / "generated" / name
    header, manifest = (folder / f"{name}.h").read_text(), json.loads((folder / "manifest.json").read_text())
    U = name.upper()
    assert _initializer(header, f"{U}_EFFORT_LIMIT") == [j.effort or 0.0 for j in arm.joints]
    assert _initializer(header, f"{U}_POSITION_LIMITED") == [float(j.limits is not None) for j in arm.joints]
    assert _initializer(header, f"{U}_POSITION_MIN") == [j.limits[0] if j.limits else 0.0 for j in arm.joints]
    assert _initializer(header, f"{U}_POSITION_MAX") == [j.limits[1] if j.limits else 0.0 for j in arm.joints]
    assert [(j["limits"], j["effort"]) for j in manifest["joints"]] == [
        (list(j.limits) if j.limits else None, j.effort) for j in arm.joints
    ]
    assert manifest["damping"] == {"lambda_max": arm.damping.lambda_max, "threshold": arm.damping.threshold}
    assert f"#define {U}_DAMPING_THRESHOLD {arm.damping.threshold!r}" in header
    assert f"{name}_hold(q, qd, kv, tau);" in header  # the control-loop example holds, never writes zero


def test_panda_effort_limits_from_franka():
    """franka_description: 87 N m for joints 1-4, 12 N m for joints 5-7."""
    arm = armfile.load(ROOT / "arms" / "panda.yaml")
    assert [j.effort for j in arm.joints] == [87, 87, 87, 87, 12, 12, 12]


@pytest.mark.parametrize("name", BUNDLED)
def test_hold_is_gravity_minus_damping(compiled, name):
    """g(q) - kv qd, and it fails only on non-finite input (it needs no S, target or Jacobian
    rank: it works at the singular configurations where ORIGINAL fails)."""
    arm, lib = compiled(name)
    rng = np.random.default_rng(37)
    frames = ref.link_frames
    for q in [sample_q(arm, rng) for _ in range(20)] + [np.array(q) for q in SINGULAR[name]]:
        qd, kv = rng.normal(size=arm.nq), rng.uniform(1, 100, arm.nq)
        g_scale = sum(
            j.mass * norm(arm.gravity) * norm(f[:3, 3]) for j, f in zip(arm.joints, frames(arm, q)[1:])
        )
        check("hold", lib.hold(q, qd, kv), ref.hold(arm, q, qd, kv), g_scale + norm(kv) * norm(qd), RTOL)
    with pytest.raises(HybridgenError, match="ERR_NONFINITE"):
        lib.hold(np.full(arm.nq, np.nan), np.zeros(arm.nq), np.ones(arm.nq))


@pytest.mark.parametrize("name", BUNDLED)
def test_null_space_torque(compiled, name):
    """Against the reference; J tau = 0 (it only acts in the null space); exactly zero for a
    non-redundant arm away from singularities, and not zero at a singular configuration
    (N then projects onto the lost direction)."""
    arm, lib = compiled(name)
    rcond = lib.manifest["numerics"]["rank_rtol"]
    rng = np.random.default_rng(41)
    redundant = arm.nq > arm.nt
    for q in [sample_q(arm, rng) for _ in range(30)] + [np.array(q) for q in SINGULAR[name]]:
        qd, q_rest = rng.normal(size=arm.nq), sample_q(arm, rng)
        kr, kn = rng.uniform(1, 100, arm.nq), rng.uniform(0.1, 10, arm.nq)
        z = kr * (q_rest - q) - kn * qd
        J = ref.jacobian(arm, q)
        tau = lib.null_space(q, qd, q_rest, kr, kn)
        check(
            "null_space",
            tau,
            ref.null_space(arm, q, qd, q_rest, kr, kn, rcond),
            range_cond(J, rcond) * norm(z),
            RTOL,
        )
        singular = np.linalg.matrix_rank(J, tol=rcond * np.linalg.norm(J, 2)) < min(arm.nq, arm.nt)
        assert norm(J @ tau) <= RTOL * range_cond(J, rcond) * norm(J) * norm(z)
        if not redundant and not singular:
            assert np.all(tau == 0)
        elif singular or redundant:
            assert norm(tau) > 0


def test_self_motion_is_damped(compiled):
    """The issue's observation: holding a pose, a 0.05 rad/s null-space velocity of the Panda
    is still there after 2 s (no stiffness or damping in the null space); with null_space
    (kn = 10) it decays by orders of magnitude (time constant ~ M_ii / kn, about 0.01-0.1 s)."""
    result = safety.self_motion(*compiled("panda"))
    assert result["without"] > 0.9 * result["initial"]
    assert result["with"] < 1e-3 * result["initial"]


@pytest.fixture(scope="module")
def studies(compiled):
    return {name: safety.run(*compiled(name)) for name in safety.SCENARIOS}


def test_safety_study_damped_bounds_torque_and_tracks_better(studies):
    """Through the Puma's wrist and at the Panda's stretched elbow, MIN_NORM commands torques
    of 1e4 N m and more; DAMPED stays below a few hundred N m (|theta_es| <= |xe| / (2
    lambda)), tracks at least as well, and saturates the Panda's motors for less time. DAMPED
    runs to the end. MIN_NORM may not: through the Puma's wrist, with no effort limits, its
    torques grow without bound, and whether the simulation overflows before the end depends on
    the last bits of libm (one machine ran it to the end, another stopped it at t = 1.978 s
    with 1.8e97 N m): a stop is reported, and counted here as what it is, MIN_NORM's failure."""
    for name, result in studies.items():
        s, d = result["summary"]["min_norm"], result["summary"]["damped"]
        assert not d["stopped"], (name, d["stopped"])
        assert not s["stopped"] or "ERR_NONFINITE" in s["stopped"], (name, s["stopped"])
        assert s["peak_tau"] > 1e4 and d["peak_tau"] < 1e3, name
        assert d["peak_theta_es"] < 1.0 < s["peak_theta_es"], name
        assert d["max_position_error_mm"] < s["max_position_error_mm"], name
        assert d["min_sigma"] < result["damping"]["threshold"]  # the damped branch was reached
    panda = studies["panda"]["summary"]
    assert panda["damped"]["saturated_s"] < panda["min_norm"]["saturated_s"]
    assert "| damped |" in safety.table(studies["puma560"]) and "n/a (no effort limits)" in safety.table(
        studies["puma560"]
    )


def test_safety_command(tmp_path):
    out = tmp_path / "safety"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "hybridgen",
            "safety",
            str(ROOT / "arms" / "puma560.yaml"),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    folder = out  # --out is the output folder itself
    summary = json.loads((folder / "safety.json").read_text())
    assert set(summary["summary"]) == {"min_norm", "damped"}
    assert (folder / "safety.png").stat().st_size > 0 and "| min_norm |" in (folder / "report.md").read_text()
    bad = subprocess.run(
        [
            sys.executable,
            "-m",
            "hybridgen",
            "safety",
            str(ROOT / "arms" / "planar_3r.yaml"),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "no safety scenario" in bad.stderr and "Traceback" not in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1
