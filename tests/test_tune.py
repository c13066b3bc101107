"""hybridgen tune (gen/analysis/tune.py, gen/cli/tune.py): the optimizer against an optimum this
file finds itself by brute force with the numpy reference of the sampled loop, the command end to
end on the paper's arm, and the bad inputs it refuses in one line."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sl
import yaml

from conftest import ROOT
from hybridgen.analysis import tune
from hybridgen.arm import armfile
from hybridgen.cli import tune as tune_cli
from hybridgen.cli.app import main
from hybridgen.evidence import reference as ref
from hybridgen.evidence import sampled
from hybridgen.kit import contract

ARM = "an_hollerbach_2r"
T, DELAY, K = 1e-3, 1, 1e5  # 1 kHz, one period late, a wall of 1e5 N/m normal to x
KF, KD = 10**-1.7, 10**2.7  # fixed: kf = 0.02, kd = 500 N s/m (log10 parameters -1.7, 2.7)
S = np.array([0.0, 1.0])  # y position-controlled, x force-controlled (the paper's wall)
QS = np.array([[0.0, np.deg2rad(40.0)], [0.0, np.deg2rad(140.0)]])
# The brute-force grid over the search's own bounds: w in [1, 2 pi 100] rad/s (log), zeta in [0.2, 2].
GRID_W, GRID_ZETA = 12, 8
RCOND = contract.NUMERICS["double"]["rank_rtol"]
ETA = 1e-9  # test_sampled.py's per-pole error scale of C against the reference, in double


def _kappa(A: np.ndarray) -> np.ndarray:
    """Eigenvalue condition numbers 1 / |y^H x| (unit left and right eigenvectors)."""
    w, vl, vr = sl.eig(A, left=True, right=True)
    vl, vr = vl / np.linalg.norm(vl, axis=0), vr / np.linalg.norm(vr, axis=0)
    return w, 1.0 / np.abs(np.sum(vl.conj() * vr, axis=0))


def reference_inertia(arm, alpha: float) -> np.ndarray:
    """docs/tune.md's m_i = M_ii^alpha mbar^(1 - alpha), M from the reference at the middle of the
    joint limits (0, 0), mbar = sqrt(M_11 M_22) (the geometric mean of two)."""
    m = np.diag(ref.inertia(arm, np.zeros(2)))
    return m**alpha * np.sqrt(m[0] * m[1]) ** (1 - alpha)


def reference_worst(arm, w: float, zeta: float) -> tuple[float, float]:
    """The worst radius over QS x {free space, K} by the reference, computed from the definition
    in docs/tune.md at alpha = 1: kp_i = w^2 M_ii, kv_i = 2 zeta w M_ii, M from the reference at
    the middle of the joint limits (0, 0); in free space the drift poles |z - 1| <= 1e-9 are not
    counted. Also the bound on |C radius - this| (test_sampled.py's per-pole bound
    kappa eta |A| + eta)."""
    m = reference_inertia(arm, 1.0)
    kp, kv = w * w * m, 2 * zeta * w * m
    worst, bound = 0.0, 0.0
    for q in QS:
        for k in (0.0, K):
            out = sampled.sampled_loop(
                arm,
                q,
                np.diag(S),
                kp,
                kv,
                np.full(2, KF),
                np.diag([k, 0.0]),
                "min_norm",
                T,
                DELAY,
                RCOND,
                kd=np.full(2, KD),
            )
            poles, kappa = _kappa(out["loop"])
            keep = np.abs(poles - 1) > 1e-9 if k == 0 else np.ones(len(poles), bool)
            worst = max(worst, float(np.abs(poles[keep]).max()))
            scale = ETA * max(1.0, np.linalg.norm(out["loop"], 2))
            bound = max(bound, float(np.max(kappa[keep] * scale + ETA)))
    return worst, bound


@pytest.fixture(scope="module")
def lib2r(compiled):
    return compiled(ARM)


def test_optimizer_finds_the_brute_force_optimum(lib2r):
    """w and zeta searched (kf, kd fixed, alpha = 1) on two configurations of the paper's wall: the tuned
    worst radius, recomputed by the reference, is no worse than the best of a 12 x 8 grid over
    the same bounds (the reference's too), up to the C-vs-reference bound; and not better than
    the grid's best by more than the grid's own resolution there (the largest change of the
    worst radius from the grid's best to a neighbour), else the grid would not be a known optimum."""
    arm, lib = lib2r
    problem = tune.Problem(arm, lib, "min_norm", T, DELAY, [S], QS, (K, K), (K, K), refine=0)
    fixed = {"log10 kf": np.log10(KF), "log10 kd": np.log10(KD), "alpha": 1.0}
    found = tune.search(problem, seed=3, fixed=fixed, pareto=False)
    log_w, zeta = found["x"][0], found["x"][1]
    assert found["x"][2:] == [pytest.approx(np.log10(KF)), pytest.approx(np.log10(KD)), 1.0]

    w_hi = 2 * np.pi * 0.1 / T
    ws, zs = np.geomspace(1.0, w_hi, GRID_W), np.linspace(0.2, 2.0, GRID_ZETA)
    grid = np.array([[reference_worst(arm, w, z)[0] for z in zs] for w in ws])
    i, j = np.unravel_index(np.argmin(grid), grid.shape)
    assert 0 < i < GRID_W - 1 and 0 < j < GRID_ZETA - 1, "the grid's optimum is on its edge"
    neighbours = grid[i - 1 : i + 2, j - 1 : j + 2]
    resolution = float(np.max(np.abs(neighbours - grid[i, j])))

    tuned, bound = reference_worst(arm, 10.0**log_w, zeta)
    assert abs(found["objective"] - tuned) <= bound  # the C evaluator is the reference's loop
    assert tuned <= grid[i, j] + bound, (tuned, grid[i, j], ws[i], zs[j], 10**log_w, zeta)
    assert tuned >= grid[i, j] - resolution, (tuned, grid[i, j], resolution)
    assert tuned < 1


def test_deferred_updating_gives_the_same_result_on_threads(lib2r):
    """updating='deferred': a generation is evaluated as a whole, so threads change nothing
    (w, zeta and alpha searched)."""
    arm, lib = lib2r
    problem = tune.Problem(arm, lib, "min_norm", T, DELAY, [S], QS[:1], (K, K), (K, K), refine=0)
    fixed = {"log10 kf": np.log10(KF), "log10 kd": np.log10(KD)}
    one = tune.search(problem, seed=5, workers=1, fixed=fixed, pareto=False)
    two = tune.search(problem, seed=5, workers=2, fixed=fixed, pareto=False)
    assert one["x"] == two["x"] and one["objective"] == two["objective"]


def test_bandwidth_is_the_slowest_free_space_pole(lib2r):
    """bandwidth_of against its definition evaluated on the reference: min over configurations
    of |ln z| / (2 pi T) over the free-space loop's poles with kd = 0. Tolerance: the C's poles are
    within kappa eta |A| + eta of the reference's (test_sampled.py), so |ln z| within that / |z|;
    1e-6 relative covers it with margin for these well-separated poles (|z| > 0.5)."""
    arm, lib = lib2r
    problem = tune.Problem(arm, lib, "min_norm", T, DELAY, [S], QS, (K, K), (K, K))
    gains = tune.gains_of(problem, [2.0, 0.7, -1.0, 2.0, 0.5])
    expected = np.inf
    for q in QS:
        out = sampled.sampled_loop(
            arm,
            q,
            np.diag(S),
            gains.kp,
            gains.kv,
            gains.kf,
            np.zeros((2, 2)),
            "min_norm",
            T,
            DELAY,
            RCOND,
            kd=np.zeros(2),
        )
        expected = min(expected, float(np.min(np.abs(np.log(out["poles"]))) / (2 * np.pi * T)))
    assert tune.bandwidth_of(problem, gains)["hz"] == pytest.approx(expected, rel=1e-6)


def test_alpha_one_is_inertia_scaled_and_zero_uniform(lib2r):
    """alpha = 1: today's closed form kp_i = w^2 M_ii, kv_i = 2 zeta w M_ii, to the bit (x^1 and
    x^0 are exact); alpha = 0: the same kp and kv on every joint, w^2 mbar and 2 zeta w mbar with
    mbar = sqrt(M_11 M_22) (1e-15 relative: a few roundings of pow, exp and log). Between them the
    product of the m_i stays M_11 M_22 (the reason for the geometric mean), and M_ii is the
    reference's at the middle of the limits (1e-12 relative: the C's and numpy's sums of the same
    terms)."""
    arm, lib = lib2r
    problem = tune.Problem(arm, lib, "min_norm", T, DELAY, [S], QS, (K, K), (K, K))
    m = problem.m_diag
    np.testing.assert_allclose(m, np.diag(ref.inertia(arm, np.zeros(2))), rtol=1e-12)
    w, zeta = 10**1.7, 0.8
    one = tune.gains_of(problem, [1.7, zeta, -1.0, 2.0, 1.0])
    assert np.array_equal(one.kp, 10**1.7 * 10**1.7 * m) and np.array_equal(one.kv, 2 * zeta * 10**1.7 * m)
    zero = tune.gains_of(problem, [1.7, zeta, -1.0, 2.0, 0.0])
    mbar = np.sqrt(m[0] * m[1])
    np.testing.assert_allclose(zero.kp, [w * w * mbar] * 2, rtol=1e-15)
    np.testing.assert_allclose(zero.kv, [2 * zeta * w * mbar] * 2, rtol=1e-15)
    assert zero.kp[0] == zero.kp[1] and zero.kv[0] == zero.kv[1]
    between = tune.gains_of(problem, [1.7, zeta, -1.0, 2.0, 0.3]).kp / (w * w)
    np.testing.assert_allclose(between, reference_inertia(arm, 0.3), rtol=1e-13)
    assert between.prod() == pytest.approx(m.prod(), rel=1e-14)


def _library_folder(lib) -> str:
    return str(Path(lib._dll._name).parent)


def test_command_end_to_end(lib2r, tmp_path, capsys):
    """The paper's wall over q2 in [15, 165] deg with a tiny sample: every file written, the YAML
    readable with the gains' shapes, the header compiling under the strict flags, the evidence
    10x the search sample, and the exit status the verdict's (0 feasible, 3 infeasible)."""
    arm, lib = lib2r
    out = tmp_path / "tune"
    status = main(
        [
            "tune",
            ARM,
            "--stiffness",
            "1e3:1e6",
            "--selection",
            "y:x",
            "--box",
            "q2=15deg:165deg",
            "--at",
            "q1=0",
            "--samples",
            "4",
            "--library",
            _library_folder(lib),
            "--out",
            str(out),
        ]
    )
    captured = capsys.readouterr()
    summary = json.loads((out / "tune.json").read_text())
    # J's singular values at the worst case (the infeasible verdict's lead): the 2R's closed form
    # J = [[-l1 s1 - l2 s12, -l2 s12], [l1 c1 + l2 c12, l2 c12]] (0.462 m, 0.4445 m)
    q1, q2 = summary["evidence"]["worst"]["q"]
    l1, l2 = 0.462, 0.4445
    s1, c1, s12, c12 = np.sin(q1), np.cos(q1), np.sin(q1 + q2), np.cos(q1 + q2)
    J = np.array([[-l1 * s1 - l2 * s12, -l2 * s12], [l1 * c1 + l2 * c12, l2 * c12]])
    sigma = np.linalg.svd(J, compute_uv=False)
    assert summary["worst_jacobian_sigma"] == pytest.approx([sigma[-1], sigma[0]], rel=1e-12)
    assert status == (0 if summary["feasible"] else tune_cli.INFEASIBLE)
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["gains.yaml", "gains.h", "report.md", "tune.json", "tune.png", "manifest.json"]
    )
    gains = yaml.safe_load((out / "gains.yaml").read_text())
    assert (
        len(gains["kp"]) == len(gains["kv"]) == arm.nq
        and len(gains["kf"]) == len(gains["force_damping"]) == 2
    )
    assert gains["settings"] == {
        "rate": 1000.0,
        "period": 1e-3,
        "delay": 1,
        "formulation": "min_norm",
        "stiffness": [1e3, 1e6],
        "rotational_stiffness": [1e3, 1e6],
        "selections": ["y:x"],
        "bandwidth": None,
        "step": None,
        "configurations": None,
    }
    assert summary["evidence"]["configurations"] == 40 and summary["search"]["configurations"] == 4
    # without --force-filter: five parameters and no trace of the filter in any output (as before it)
    assert list(summary["parameters"]) == list(tune.NAMES) and "force_filter" not in summary
    assert "force_filter" not in gains and "TAU_F" not in (out / "gains.h").read_text()
    # a pip user has no docs/ folder: the files name the topic as `hybridgen docs` prints it
    for name in ("gains.yaml", "gains.h"):
        text = (out / name).read_text()
        assert "docs/" not in text and "hybridgen docs tune" in text.splitlines()[0], name
    assert (
        len(summary["evidence"]["stiffness_grid"]) == 2 * (len(summary["search"]["stiffness_grid"]) - 1) + 1
    )
    # gains.h says the command that regenerates it, as a kit's header says its codegen: it said
    # 'run hybridgen tune again', without the arguments the gains depend on (new-user pass 10,
    # item 7); the options the user set, in the parser's order, in their parsed values
    command = (
        f"hybridgen tune {ARM} --stiffness 1000.0:1000000.0 --selection y:x --samples 4 "
        "--box q2=15deg:165deg --at q1=0"
    )
    assert summary["command"] == command
    header = (out / "gains.h").read_text()
    assert f"regenerate the folder with\n     {command} --out <this folder> */" in header
    report = (out / "report.md").read_text()
    assert "sampled evidence" in report
    # every configuration in the report names its unit: a Go1 leg's five worst were bare rad, the
    # middle of its limits too, beside the worst case's deg (new-user pass 7, item 6); then each
    # was in rad or deg with 'rad/m' or 'deg/m' after it, read as a unit of its own (pass 11):
    # now each joint's value carries its unit, deg for this arm's revolute joints
    shown = re.findall(r"q = \(([^)]*)\)", report)
    assert len(shown) >= 8 and all(re.fullmatch(r"-?\d+\.\d\d deg, -?\d+\.\d\d deg", q) for q in shown), shown
    worst = summary["evidence"]["worst_configurations"][0]["q"]
    assert f"- q = ({', '.join(f'{np.degrees(v):.2f} deg' for v in worst)}):" in report
    assert "worst" in captured.out and "Trade-off" in captured.out
    gcc = shutil.which("gcc")
    if gcc is None:
        pytest.skip("gcc is not installed: the header was not compiled")
    c = tmp_path / "use.c"
    c.write_text(
        f'#include "gains.h"\nint main(void) {{ return (int)({ARM}_tuned_kp[0] + {ARM}_tuned_kv[1] '
        f"+ {ARM}_tuned_kf[0] + {ARM}_tuned_kd[1] + HG_TUNED_KP[1] + HG_TUNED_KV[0] + HG_TUNED_KF[1] "
        f"+ HG_TUNED_KD[0] + HG_TUNED_PERIOD) * {ARM.upper()}_TUNED_DELAY * HG_TUNED_FEASIBLE * 0; }}\n"
    )
    run = subprocess.run(
        [
            gcc,
            "-std=c99",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-pedantic",
            "-I",
            str(out),
            "-c",
            str(c),
            "-o",
            str(tmp_path / "use.o"),
        ],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr


@pytest.mark.parametrize(
    "options, says",
    [
        (["--stiffness", "1e6:1e3"], "inverted"),
        (["--stiffness", "1e3:"], "LO:HI"),
        (["--stiffness", "0:1e3"], "0 < LO"),
        (["--stiffness", "1e3:1e6", "--rate", "0"], "--rate"),
        (["--stiffness", "1e3:1e6", "--rate", "-5"], "--rate"),
        (["--stiffness", "1e3:1e6", "--delay", "2"], "--delay"),
        (["--stiffness", "1e3:1e6", "--samples", "0"], "--samples"),
        (["--stiffness", "1e3:1e6", "--selection", "x:x"], "both"),
        (["--stiffness", "1e3:1e6", "--selection", "z:x"], "not a task row"),
        (["--stiffness", "1e3:1e6", "--selection", "x,y"], "no force-controlled row"),
        (["--stiffness", "1e3:1e6", "--selection", ":x,y"], "no position-controlled row"),
        (["--stiffness", "1e3:1e6", "--bandwidth", "500"], "no gains"),
        (
            ["--stiffness", "1e3:1e6", "--box", "q2=-200deg:10deg"],
            "rad (-200:10 deg) is outside its joint limits",
        ),
        (
            ["--stiffness", "1e3:1e6", "--box", "q2=0:1", "--at", "q1=4"],
            "q1 = 4 rad (229.183 deg) is outside its joint limits",
        ),
        (["--stiffness", "1e3:1e6", "--step", "0.01"], "no joint an effort limit"),
        (["--stiffness", "1e3:1e6", "--step", "-1"], "--step"),
        (["--stiffness", "1e3:1e6", "--configurations", "missing.csv"], "cannot read it"),
    ],
)
def test_bad_input_is_one_line_exit_2(options, says, tmp_path, capsys):
    """Refused before any work: one line on stderr, exit 2, nothing written."""
    try:  # argparse's own refusals (a type) exit through SystemExit, the command's return 2
        status = main(["tune", ARM, *options, "--out", str(tmp_path / "o")])
    except SystemExit as exc:
        status = exc.code
    assert status == 2
    err = capsys.readouterr().err.strip().splitlines()
    err = [line for line in err if "inertia_data: note" not in line]  # the arm file's own note
    assert len(err) == 1 and says in err[0], err
    assert not (tmp_path / "o").exists()


def test_selection_syntax():
    """POS:FORCE, FORCE optional (every other row), ';' or the option repeated; the default is
    every 0/1 diagonal with a position and a force row (2^6 - 2 on a 6-row task)."""
    arm = armfile.load(ROOT / "arms" / "puma560.yaml")
    parsed = tune.parse_selections(["x,y,z:rx,ry,rz", "z;rx,ry,rz:x,y,z"], arm)
    assert [list(s) for s in parsed] == [[1, 1, 1, 0, 0, 0], [0, 0, 1, 0, 0, 0], [0, 0, 0, 1, 1, 1]]
    labels = [tune.selection_label(arm, s) for s in parsed]
    assert labels == ["x,y,z:rx,ry,rz", "z:x,y,rx,ry,rz", "rx,ry,rz:x,y,z"]
    assert len(tune.default_selections(arm)) == 2**6 - 2
    with pytest.raises(tune.TuneError, match="neither side"):
        tune.parse_selections(["x:y"], arm)


@pytest.mark.parametrize(
    "selections, says",
    [
        # the Panda's table and a finger's x,y:z press with translational rows only: no
        # rotational interval (their reports gave one, for rows they did not have)
        (["x,y,rx,ry,rz:z"], "k in [1000, 1e+06] N/m along the force rows."),
        (["x,y:z"], "k in [1000, 1e+06] N/m along the force rows."),
        (
            ["x,y,z:rx,ry,rz", "z:x,y,rx,ry,rz"],
            "k in [1000, 1e+06] N/m along the translational force rows, [10, 100] N m/rad along the "
            "rotational ones.",
        ),
    ],
)
def test_report_gives_the_rotational_stiffness_only_for_rotational_force_rows(selections, says):
    summary = {"stiffness": [1e3, 1e6], "rotational_stiffness": [10.0, 100.0], "selections": selections}
    assert tune.surface(summary) == f"Surface: free space and {says}"


def test_report_and_progress_say_one_stiffness_and_small_times_plainly():
    """Pass 10: `--stiffness 1e4` gave '1 points (twice as fine) refined around the worst', and
    a candidate's 30 us fixed cost printed as '0.0 ms'."""
    assert tune._grid_words([1e4], "refined") == "the one stiffness 10000 N/m"
    assert (
        tune._grid_words([1e3, 1e4, 1e5], "refined")
        == "stiffness grid of 3 points, 1000 to 100000 N/m, refined"
    )
    assert [tune_cli._duration(t) for t in (3e-5, 0.0123, 2.5)] == ["30 us", "12.3 ms", "2.5 s"]


def test_an_infeasible_verdict_at_a_singularity_says_so():
    """Pass 12: two arms (a 2-DoF arm, Alex's right arm) came out infeasible with their worst
    cases at a straight elbow, and the report said only 'no gains found'. Below SINGULAR_RATIO
    it names the singularity and --box; a feasible result or a well-conditioned worst case not."""
    near = {"feasible": False, "worst_jacobian_sigma": [0.004, 0.9]}
    assert tune._singular_lead(near).startswith(". The independent sample's worst case is near a singularity")
    assert "smallest singular value 0.004, largest 0.9" in tune._singular_lead(near)
    for s in ({**near, "feasible": True}, {**near, "worst_jacobian_sigma": [0.2, 0.9]}):
        assert tune._singular_lead(s) == ""
    assert tune._singular_lead({**near, "worst_jacobian_sigma": [float("nan"), float("nan")]}) == ""


def test_default_sample_is_a_count_not_a_timing():
    """Without --samples the search's size depends on the problem only (so a seed gives the same
    gains on any machine): SAMPLE_WORK / calls, clamped to [8, 4000]."""
    assert tune.default_samples(30) == 3400 // 30 == 113
    assert tune.default_samples(10**6) == tune.MIN_SAMPLES
    assert tune.default_samples(1) == 3400 <= tune.MAX_SAMPLES


def test_missing_scipy_refused_in_one_line(tmp_path, monkeypatch, capsys):
    """Without scipy, tune stops before any work with the install command, not a traceback. The
    formulation is taken in any case (DAMPED parses), as in the Python API; a wrong one does not."""
    monkeypatch.setitem(sys.modules, "scipy", None)  # import scipy raises ImportError
    out = tmp_path / "o"
    argv = ["tune", "an_hollerbach_2r", "--stiffness", "1e3:1e4", "--out", str(out), "--formulation"]
    assert main([*argv, "DAMPED"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install 'hybridgen[tune]'" in err and "scipy" in err, err
    assert not out.exists()
    with pytest.raises(SystemExit) as stop:
        main([*argv, "fast"])
    assert stop.value.code == 2 and "invalid choice: 'fast'" in capsys.readouterr().err


# ------------------------------------------------------------------ --step: the effort limits
STEP = 0.01  # m, on the y row (the wall's position row)


class _WithGravity:
    """The compiled 2R library with a stand-in gravity torque (the paper's arm has none), so the
    step's bound has |g| in it; everything else is the library's."""

    def __init__(self, lib, g):
        self._lib, self._g = lib, np.asarray(g, float)

    def __getattr__(self, name):
        return getattr(self._lib, name)

    def gravity(self, q):
        return self._g


def _limited(arm, effort):
    from dataclasses import replace

    return replace(arm, joints=tuple(replace(j, effort=e) for j, e in zip(arm.joints, effort)))


def reference_step_w(arm, effort, g, alpha: float = 1.0) -> tuple[float, int]:
    """The closed form of docs/tune.md's --step at one alpha: w^2 = min over QS and joints of
    (effort_i - |g_i|) / (m_i |theta_i|), theta = (S J)^+ (STEP e_y) by numpy from the reference's
    Jacobian, m_i = reference_inertia; and the joint where it is."""
    m = reference_inertia(arm, alpha)
    best, joint = np.inf, None
    for q in QS:
        theta = np.abs(np.linalg.pinv(np.diag(S) @ ref.jacobian(arm, q)) @ np.array([0.0, STEP]))
        bound = (np.asarray(effort) - np.abs(g)) / (m * theta)
        if bound.min() < best:
            best, joint = float(bound.min()), int(np.argmin(bound))
    return float(np.sqrt(best)), joint


def test_step_bound_is_the_closed_form(lib2r):
    """step_limit against the closed form: the least over alpha in [0, 1], which (the reference
    on 21 alphas says) is at an end. Tolerance 1e-9 relative: the C's (S J)^+ and numpy's pinv of
    the same well-conditioned J (q2 = 40, 140 deg) agree to ~1e-15 x its condition (< 10)."""
    arm, lib = lib2r
    effort, g = (40.0, 3.0), (5.0, 0.5)
    limited = _limited(arm, effort)
    problem = tune.Problem(limited, _WithGravity(lib, g), "min_norm", T, DELAY, [S], QS, (K, K), (K, K))
    found = tune.step_limit(problem, STEP)
    ends = {alpha: reference_step_w(arm, effort, g, alpha) for alpha in (0.0, 1.0)}
    alpha = min(ends, key=lambda a: ends[a][0])
    (w, joint), other = ends[alpha], ends[1.0 - alpha][0]
    assert w < other * (1 - 1e-3)  # the two ends differ: the test tells which one step_limit took
    assert all(reference_step_w(arm, effort, g, a)[0] >= w * (1 - 1e-12) for a in np.linspace(0, 1, 21))
    assert found["w"] == pytest.approx(w, rel=1e-9) and found["joint"] == joint and found["row"] == "y"
    assert found["alpha"] == alpha
    # kp at that w uses exactly the limit at the worst joint: step_use's definition, the same bound
    gains = tune.Gains(w * w * reference_inertia(arm, alpha), np.ones(2), np.ones(2), np.ones(2))
    assert tune.step_use(problem, gains, STEP) == pytest.approx(1.0, rel=1e-9)


def test_step_binds_in_the_search_and_gravity_alone_is_infeasible(lib2r):
    """A step whose bound (the closed form, the lesser of alpha = 0 and 1) is far below the
    unconstrained optimum: the search's w (alpha = 1) stays at or under it, and there the
    constraint binds, the reference's worst radius being lower at the bound than 10 % under it (so
    the bound is what stops w). Gravity above one
    joint's limit: no w meets the step, the run says infeasible with the best found at w = 1."""
    arm, lib = lib2r
    effort = (8.0, 0.4)  # N m: w_step ~ 20 rad/s, the unconstrained optimum ~ 10^2 rad/s
    w_step = min(reference_step_w(arm, effort, (0.0, 0.0), alpha)[0] for alpha in (0.0, 1.0))
    problem = tune.Problem(
        _limited(arm, effort), lib, "min_norm", T, DELAY, [S], QS, (K, K), (K, K), refine=0
    )
    fixed = {"log10 kf": np.log10(KF), "log10 kd": np.log10(KD), "alpha": 1.0}
    bounded = tune.Problem(**{**problem.__dict__, "w_step": tune.step_limit(problem, STEP)["w"]})
    assert bounded.w_bounds[1] == pytest.approx(w_step, rel=1e-9)
    found = tune.search(bounded, seed=3, fixed=fixed, pareto=False)
    w, zeta = 10.0 ** found["x"][0], found["x"][1]
    assert w <= w_step * (1 + 1e-9)
    assert reference_worst(arm, w, zeta)[0] < reference_worst(arm, 0.9 * w_step, zeta)[0]
    assert w >= (1 - tune.STEP_BINDS) * w_step  # the search went to the bound

    heavy = tune.Problem(
        _limited(arm, (4.0, 3.0)), _WithGravity(lib, (5.0, 0.5)), "min_norm", T, DELAY, [S], QS[:1],
        (K, K), (K, K), refine=0,
    )  # fmt: skip
    result = tune.run(heavy, seed=1, evidence_factor=2, step=STEP)
    assert not result["feasible"] and result["w"] == pytest.approx(tune.W_MIN)
    assert result["step"]["w_max"] == 0 and "gravity alone" in result["reasons"][-1], result["reasons"]


# ------------------------------------------------------------------ --configurations FILE
TRAJECTORY = np.array([[0.0, np.deg2rad(d)] for d in (30.0, 50.0, 70.0, 90.0, 110.0, 130.0)])


def test_configurations_file_is_the_sample_and_the_evidence(lib2r, tmp_path):
    """A CSV of six configurations: the search takes a seeded three of them, the evidence all six,
    and the report says that this evidence is not independent of the search."""
    arm, lib = lib2r
    path = tmp_path / "trajectory.csv"
    np.savetxt(path, TRAJECTORY, delimiter=",", header="q1, q2 (rad)")  # '#' header: a comment
    out = tmp_path / "tune"
    argv = ["tune", ARM, "--stiffness", "1e3:1e5", "--selection", "y:x", "--configurations", str(path)]
    status = main([*argv, "--samples", "3", "--library", _library_folder(lib), "--out", str(out)])
    summary = json.loads((out / "tune.json").read_text())
    assert status == (0 if summary["feasible"] else tune_cli.INFEASIBLE)
    assert summary["search"]["configurations"] == 3 and summary["evidence"]["configurations"] == 6
    worst = np.array(summary["evidence"]["worst"]["q"])
    assert np.min(np.abs(TRAJECTORY - worst).max(axis=1)) == 0  # the evidence's worst is a row of the file
    assert "not an independent sample" in (out / "report.md").read_text()
    assert yaml.safe_load((out / "gains.yaml").read_text())["settings"]["configurations"] == str(path)


def test_configurations_file_is_checked(tmp_path):
    """.npy and CSV read the same rows; a row outside the joint limits is named (row, joint), a
    wrong column count and a non-finite value refused."""
    arm = armfile.load(ROOT / "arms" / f"{ARM}.yaml")
    np.save(tmp_path / "q.npy", TRAJECTORY)
    np.savetxt(tmp_path / "q.csv", TRAJECTORY, delimiter=",")
    assert np.array_equal(tune.read_configurations(tmp_path / "q.npy", arm), TRAJECTORY)
    assert np.array_equal(tune.read_configurations(tmp_path / "q.csv", arm), TRAJECTORY)
    outside = TRAJECTORY.copy()
    outside[1, 1] = 3.2  # > pi, the 2R arm's limit
    np.save(tmp_path / "outside.npy", outside)
    with pytest.raises(tune.TuneError, match=r"row 2, q2 = 3.2 is outside its joint limits -3.14159:3.14159"):
        tune.read_configurations(tmp_path / "outside.npy", arm)
    np.save(tmp_path / "wide.npy", np.zeros((3, 3)))
    with pytest.raises(tune.TuneError, match="rows of 2 numbers"):
        tune.read_configurations(tmp_path / "wide.npy", arm)
    (tmp_path / "nan.csv").write_text("0, 1\n0, nan\n")
    with pytest.raises(tune.TuneError, match="row 2, q2 = nan is not finite"):
        tune.read_configurations(tmp_path / "nan.csv", arm)


def test_configurations_outside_the_limits_is_one_line_exit_2(tmp_path, capsys):
    path = tmp_path / "q.csv"
    path.write_text("0, 0.5\n0.1, -4\n")
    out = tmp_path / "o"
    status = main(["tune", ARM, "--stiffness", "1e3:1e6", "--configurations", str(path), "--out", str(out)])
    err = [line for line in capsys.readouterr().err.splitlines() if "inertia_data: note" not in line]
    assert status == 2 and len(err) == 1 and "row 2, q2 = -4 is outside its joint limits" in err[0], err
    assert not out.exists()
    status = main(["tune", ARM, "--stiffness", "1e3:1e6", "--configurations", str(path), "--box", "q2=0:1"])
    assert status == 2 and "not with --box" in capsys.readouterr().err


WALL = ROOT / "docs" / "tune" / "an_hollerbach_2r_wall.yaml"


def test_without_the_filter_the_committed_wall_result_is_reproduced(lib2r):
    """Without --force-filter the evaluator is the one the committed wall gains were tuned with:
    their worst radius on the search sample (seed 0, stream 0, 226 configurations of q2 in
    [15, 165] deg at q1 = 0), recomputed now, is the one docs/tune/an_hollerbach_2r_wall.yaml
    records, to the bit (the same C calls on the same inputs); and the search's parameters and
    bounds are the five of before (tau_f = 0: the filter off)."""
    arm, lib = lib2r
    wall = yaml.safe_load(WALL.read_text())
    box = {1: (15.0 * (np.pi / 180.0), 165.0 * (np.pi / 180.0))}  # as --box q2=15deg:165deg reads it
    qs = tune.sample(arm, 226, 0, 0, box, np.zeros(2))
    problem = tune.Problem(arm, lib, "min_norm", T, DELAY, [S], qs, (1e3, 1e6), (1e3, 1e6))
    gains = tune.Gains(*(np.array(wall[k]) for k in ("kp", "kv", "kf", "force_damping")))
    assert tune.evaluate(problem, gains)["radius"] == wall["worst_radius"]["search"]
    assert tune.names(problem) == tune.NAMES and len(tune.bounds(problem)) == 5
    assert tune.gains_of(problem, [1.0, 1.0, -1.0, 2.0, 0.5]).tau_f == 0.0


def test_force_filter_is_a_sixth_parameter_that_reaches_the_loop(lib2r):
    """--force-filter: log10 tau_f in [log10 T/10, log10 100 T], tau_f = 10^x[5]; and it reaches the
    evaluated loop: in free space (Ke = 0) the measured force is 0 whatever the arm does, so the
    filter's state decays as a^k unobserved and a = exp(-T / tau_f) is a pole of the loop (a
    closed form): at tau_f = 50 T (a = 0.9802) the worst radius is at least a, and it is one of
    the poles to 1e-12 (a few roundings of the eigenvalue solver around a simple real pole)."""
    arm, lib = lib2r
    problem = tune.Problem(arm, lib, "min_norm", T, DELAY, [S], QS, (K, K), (K, K), force_filter=True)
    assert tune.names(problem) == (*tune.NAMES, "log10 tau_f")
    assert tune.bounds(problem)[5] == pytest.approx((np.log10(T / 10), np.log10(100 * T)), rel=1e-15)
    x = [1.0, 1.0, np.log10(KF), np.log10(KD), 0.5, np.log10(50 * T)]
    gains = tune.gains_of(problem, x)
    assert gains.tau_f == 10.0 ** x[5]
    a = np.exp(-T / gains.tau_f)
    assert np.all(tune._radii(problem, gains, S, 0.0) >= a - 1e-12)
    re, im, n_poles, *_ = lib.poles_sampled_batch(
        QS, np.diag(S), gains.kp, gains.kv, gains.kf, np.zeros((2, 2)), "min_norm", T, DELAY,
        kd=gains.kd, tau_f=gains.tau_f,
    )  # fmt: skip
    for i in range(len(QS)):
        z = np.asarray(re[i][: n_poles[i]]) + 1j * np.asarray(im[i][: n_poles[i]])
        assert np.min(np.abs(z - a)) <= 1e-12, (z, a)


def test_force_filter_command_writes_tau_f_everywhere(lib2r, tmp_path, monkeypatch):
    """tune --force-filter (a cut search: the plumbing, not the optimum): gains.yaml's force_filter,
    gains.h's <ARM>_TUNED_TAU_F and HG_TUNED_TAU_F (17 digits: the same double), tune.json's and
    the report's are the one tau_f, within its bounds; --gains reads it back."""
    import argparse

    from hybridgen.cli.options import gains_file

    arm, lib = lib2r
    monkeypatch.setattr(tune, "POPSIZE", 1)  # 6 candidates a generation
    monkeypatch.setattr(tune, "MAXITER", 1)
    monkeypatch.setattr(tune, "POLISH_EVALS", 6)
    monkeypatch.setattr(tune, "PARETO_EVALS", 3)
    out = tmp_path / "tune"
    argv = ["tune", ARM, "--stiffness", "1e3:1e5", "--selection", "y:x", "--box", "q2=15deg:165deg"]
    status = main(
        [*argv, "--samples", "3", "--force-filter", "--library", _library_folder(lib), "--out", str(out)]
    )
    summary = json.loads((out / "tune.json").read_text())
    assert status == (0 if summary["feasible"] else tune_cli.INFEASIBLE)
    tau_f = summary["force_filter"]["tau_f"]
    assert summary["force_filter"]["bounds"] == pytest.approx([T / 10, 100 * T], rel=1e-15)
    assert T / 10 <= tau_f <= 100 * T and list(summary["parameters"])[-1] == "log10 tau_f"
    assert summary["parameters"]["log10 tau_f"] == pytest.approx(np.log10(tau_f), rel=1e-15)
    assert yaml.safe_load((out / "gains.yaml").read_text())["force_filter"] == tau_f
    header = (out / "gains.h").read_text()
    assert f"#define {ARM.upper()}_TUNED_TAU_F {tau_f:.17g} /* s" in header
    assert f"#define HG_TUNED_TAU_F {ARM.upper()}_TUNED_TAU_F" in header
    assert f"force_filter (tau_f) = {tau_f:.6g} s" in (out / "report.md").read_text()
    got = gains_file(argparse.Namespace(gains=out / "gains.yaml", arm=ARM), arm, {})
    assert got.force_filter == tau_f and got.as_dict("x")["force_filter"] == tau_f


def test_the_figure_shows_one_unstable_configuration_beside_hundreds(tmp_path, monkeypatch):
    """tune.png (pass 12): one configuration above the boundary among 500 stable ones was a bar
    of height 1 on a linear axis of hundreds, invisible. It is its own red bar on a log axis, and
    the panel's title counts it."""
    import matplotlib.colors
    import matplotlib.figure

    period = 1e-3
    stable = np.exp(-np.linspace(0.5, 3.0, 500) * period)  # radii < 1: rates -0.5 .. -3 1/s
    radii = np.append(stable, np.exp(0.2 * period))  # one unstable, rate +0.2 1/s
    s = {
        "_per_configuration": (radii, stable),
        "defaults": {"name": "defaults (kp = 400)"},
        "period": period,
        "arm": "x",
        "evidence": {"configurations": 501},
    }
    drawn = {}
    keep = lambda fig, path, **_: drawn.setdefault("fig", fig)  # noqa: E731 (the figure, not a file)
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", keep)
    tune.figure(s, tmp_path / "tune.png")
    tuned, defaults = drawn["fig"].axes
    assert tuned.get_yscale() == "log"
    red = [
        p
        for p in tuned.patches
        if p.get_height() > 0 and p.get_facecolor()[:3] == pytest.approx(matplotlib.colors.to_rgb("tab:red"))
    ]
    width = red[0].get_width()
    assert [p.get_height() for p in red] == [1] and red[0].get_x() <= 0.2 <= red[0].get_x() + width
    assert "1 of 501 unstable" in tuned.get_title() and "0 of 500 unstable" in defaults.get_title()
    # stable bars are blue in both panels, as in stability.png, where orange is "violates eq. 13"
    blue = matplotlib.colors.to_rgb("tab:blue")
    for ax in (tuned, defaults):
        colours = {tuple(p.get_facecolor()[:3]) for p in ax.patches if p.get_height() > 0} - {
            matplotlib.colors.to_rgb("tab:red")
        }
        assert colours and all(c == pytest.approx(blue) for c in colours), (ax.get_title(), colours)
