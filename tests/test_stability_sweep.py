"""`hybridgen stability`: verdicts equal the numpy reference configuration by configuration."""

import io
import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from conftest import ROOT
from hybridgen.analysis import stability
from hybridgen.arm import armfile
from hybridgen.base.progress import QUARTERS
from hybridgen.base.progress import bar as progress_bar
from hybridgen.evidence import reference as ref
from hybridgen.evidence import sampled
from hybridgen.evidence.verify import sample_q


def test_verdicts_match_reference(compiled):
    arm, lib = compiled("planar_3r")
    kp, kv = stability.gains("300,200,100", 3), stability.gains("30", 3)
    result = stability.run(arm, lib, 1200, kp, kv, seed=4, progress=None)  # 3 selections x 400
    rcond, tol = lib.manifest["numerics"]["rank_rtol"], lib.manifest["numerics"]["condition_tol"]
    for S in stability.diagonal_selections(arm):
        for formulation, code in (("original", ref.ORIGINAL), ("min_norm", ref.MIN_NORM)):
            v = result["verdicts"][(stability.label(arm, S), formulation)]
            assert not v.failed.any()
            for q, unstable, violates in zip(result["qs"], v.unstable, v.violates):
                reduced, _ = ref.reduced_system(arm, q, S, kp, kv, code, rcond)
                margin = np.max(np.linalg.eigvals(reduced).real)
                if abs(margin) > 1e-6:  # a verdict this close to zero is not decided by the reference
                    assert unstable == (margin > 0)
                lo, hi = ref.sufficient_bounds(arm, q, S, code, rcond)
                if min(abs(lo), abs(hi - 1)) > 1e-6:
                    assert violates == (lo < -tol or hi > 1 + tol)
            if formulation == "min_norm":
                assert not v.violates.any()  # eqs. 15-16


def test_eq13_verdict_allows_the_rounding_of_an_ill_conditioned_map(compiled):
    """MIN_NORM with S = I on the 2R: T = J^+ J = I exactly, so eq. 13 holds with lo = hi = 1
    (closed form) at every regular configuration, however close to theta2 = 0. The library's
    eigenvalues there are off by up to 4e-8 (cond(J) 5e8 at theta2 = 1e-8, 1.5e-7 at 1e-9): read
    against CONDITION_TOL (1e-9) alone they were violations. ORIGINAL's true violations (eq. 13
    fails for 0 < theta2 < 90 deg with S = diag(0, 1), the paper's Figure 3) stay violations, also
    near the singularity, where they grow as 1/theta2."""
    _, lib = compiled("an_hollerbach_2r")
    theta2 = np.array([3e-8, 1e-8, 3e-9, 1e-9])
    qs = np.array([[q1, t] for t in theta2 for q1 in (0.3, 1.1)])
    lo, hi, status = lib.sufficient_condition_batch(qs, np.eye(2), "min_norm")
    assert not status.any() and np.max(np.maximum(-lo, hi - 1)) > 1e-8  # CONDITION_TOL alone fails
    assert not stability.eq13_violated(lib, qs, np.eye(2), "min_norm", lo, hi).any()
    S = np.diag([0.0, 1.0])
    near = np.array([[0.3, 1e-3], [1.1, 1e-4], [0.0, np.deg2rad(60)], [0.0, np.deg2rad(89)]])
    lo, hi, status = lib.sufficient_condition_batch(near, S, "original")
    assert not status.any()
    assert stability.eq13_violated(lib, near, S, "original", lo, hi).all()


def test_ctrl_c_stops_the_running_pairs_within_a_chunk(compiled, monkeypatch):
    """Ctrl-C during a sweep: the pool's exit waits for its running tasks, each a whole (S,
    formulation) pair, so an A1 leg's sweep of 3e6 samples (428572 configurations a pair) ended
    49 s after Ctrl-C. Chunks of 10 here, 0.05 s each, 20 a pair on 2 workers: SIGINT in the third
    chunk (the tasks all submitted by then) must leave at most a chunk per worker to run, not the
    rest of both running pairs (about 37 chunks)."""
    _, lib = compiled("an_hollerbach_2r")
    arm = armfile.load(ROOT / "arms" / "an_hollerbach_2r.yaml")
    unstable, calls, lock = stability.unstable, [], threading.Lock()

    def slow_chunk(*args):
        with lock:
            calls.append(threading.current_thread().name)
            third = len(calls) == 3
        if third:
            os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
        return unstable(*args)

    monkeypatch.setattr(stability, "CHUNK", 10)
    monkeypatch.setattr(stability, "unstable", slow_chunk)
    with pytest.raises(KeyboardInterrupt):
        stability.run(arm, lib, 600, stability.KP, stability.KV, workers=2, progress=None)
    assert 3 <= len(calls) <= 5, len(calls)  # 600 samples: 3 selections x 200 configurations


def test_cli_writes_table_json_and_figure(tmp_path):
    out = tmp_path / "stab"
    cmd = [
        sys.executable,
        "-m",
        "hybridgen",
        "stability",
        str(ROOT / "arms" / "an_hollerbach_2r.yaml"),
        "--samples",
        "2000",
        "--out",
        str(out),
    ]
    result = subprocess.run(cmd, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    folder = out  # --out is the output folder itself
    summary = json.loads((folder / "stability.json").read_text())
    assert [r["selection"] for r in summary["rows"]] == ["x y", "x", "y"]
    assert all(r["min_norm_violates"] == 0 for r in summary["rows"])
    report = (folder / "report.md").read_text()
    assert (folder / "stability.png").stat().st_size > 0 and "| y |" in report
    assert "wall time of the sweep:" in report
    # stderr is a pipe here: plain progress lines, not a bar redrawn with carriage returns.
    assert "\r" not in result.stderr and result.stderr.count("stability sweep") <= QUARTERS + 1


def test_progress_is_plain_lines_off_a_terminal():
    stream = io.StringIO()
    show = progress_bar(stream)
    for k in range(191):
        show("sweep", k / 190)
    lines = stream.getvalue().splitlines()
    assert "\r" not in stream.getvalue() and len(lines) == 5  # 0, 25, 50, 75 and 100 %
    assert lines[-1].split()[-2:] == ["100.0", "%"]
    # a closing report (last=True) that says what the last line said is not written again:
    # certify's log ended with 'certify  100.0 %, 31 boxes, 16 leaves' twice (new-user pass 13)
    for stream, terminal in ((io.StringIO(), False), (Terminal(), True)):
        show = progress_bar(stream)
        show("certify", 1.0, "31 boxes, 16 leaves")
        show("certify", 1.0, "31 boxes, 16 leaves", last=True)
        assert stream.getvalue().count("16 leaves") == 1, (terminal, stream.getvalue())
        show("certify", 1.0, "32 boxes, 17 leaves", last=True)  # one that says more is
        assert stream.getvalue().count("17 leaves") == 1, (terminal, stream.getvalue())
    # stopped short of 100 % (--time-limit) with nothing new to say: the bar's line still ends
    stream = Terminal()
    show = progress_bar(stream)
    show("certify", 0.5, "9 boxes")
    show("certify", 0.5, "9 boxes", last=True)
    show("certify", 0.5, "9 boxes", last=True)
    assert stream.getvalue().count("9 boxes") == 1 and stream.getvalue().endswith(
        "9 boxes\n"
    ), stream.getvalue()


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_figure_is_a_bounded_grid_showing_every_joint(tmp_path):
    """63 selection matrices on a 3-joint arm (a 6-row task): one row of joint pairs per
    formulation, within a size image viewers open; axes span the samples."""
    import matplotlib.image

    arm = armfile.load(ROOT / "arms" / "planar_3r.yaml")
    rng = np.random.default_rng(0)
    qs = rng.uniform(-0.5, 0.5, size=(300, 3))
    names = [f"S{k}" for k in range(63)]
    verdicts = {
        (name, f): stability.Verdicts(*(rng.random((3, 300)) < 0.1))
        for name in names
        for f in stability.FORMULATIONS
    }
    path = stability.figure(
        arm, {"rows": [{"selection": n} for n in names], "qs": qs, "verdicts": verdicts}, tmp_path / "s.png"
    )
    height, width = matplotlib.image.imread(path).shape[:2]
    assert width <= 1920 and height <= 1920
    for nq in range(1, 13):
        assert {j for pair in stability.joint_pairs(nq) for j in pair} == set(range(nq))
        assert len(stability.joint_pairs(nq)) <= stability.MAX_COLUMNS


def run_cli(tmp_path, *options):
    out = tmp_path / "stab"
    cmd = [sys.executable, "-m", "hybridgen", "stability", "an_hollerbach_2r", "--out", str(out), *options]
    return subprocess.run(cmd, capture_output=True, text=True), out


def test_cli_sampled_contact_matches_the_reference(tmp_path):
    """--rate 1000 --delay 1 --contact 1,0,0,1e5 on the paper's arm: x y and x position-control the
    normal and are skipped with a note; for y, the unstable fraction per formulation equals the
    one the numpy/scipy reference (hybridgen.evidence.sampled) finds on the same configurations
    (the command's seed, regenerated here). A configuration whose reference radius is within
    1e-6 of 1 is undecided (C and reference agree to ~1e-9 here: test_sampled.py) and may count
    either way."""
    samples = 90  # the reference costs ~60 ms a configuration
    result, out = run_cli(
        tmp_path, "--samples", str(samples), "--rate", "1000", "--delay", "1", "--contact", "1,0,0,1e5"
    )
    assert result.returncode == 0, result.stderr
    assert "note: skipped the selections x y, x" in result.stdout
    summary = json.loads((out / "stability.json").read_text())
    assert [r["selection"] for r in summary["rows"]] == ["y"] and summary["skipped"] == ["x y", "x"]
    assert "sampled at 1000 Hz, delay 1" in summary["loop"]
    arm = armfile.load(ROOT / "arms" / "an_hollerbach_2r.yaml")
    per = summary["configurations_per_selection"]
    assert per == samples  # the samples are split over the selections evaluated: y alone
    qs = sample_q(arm, np.random.default_rng(0), per)
    S, Ke = np.diag([0.0, 1.0]), np.diag([1e5, 0.0])
    kp, kv = np.full(2, 400.0), np.full(2, 40.0)
    for formulation in ("original", "min_norm"):
        radii = np.array(
            [
                sampled.sampled_loop(arm, q, S, kp, kv, np.zeros(2), Ke, formulation, 1e-3, 1, 1e-10)[
                    "radius"
                ]
                for q in qs
            ]
        )
        low, high = np.mean(radii > 1 + 1e-6), np.mean(radii >= 1 - 1e-6)
        got = summary["rows"][0][f"{formulation}_unstable"]
        assert low <= got <= high, (formulation, low, got, high)
    assert 0 < summary["rows"][0]["original_unstable"] < 1  # the check decides something


def test_cli_loop_options_refuse_bad_values(tmp_path):
    bad = [
        (["--delay", "1"], "--delay needs --rate"),
        (["--rate", "0"], "--rate"),
        (["--rate", "1000", "--delay", "2"], "--delay"),
        (["--contact", "1,0,0"], "expected NX,NY,NZ,K"),
        (["--contact", "0.5,0,0,1e5"], "must be a unit vector"),
        (["--contact", "1,0,0,-1"], "stiffness must be > 0"),
        (["--contact", "0,0,1,1e5"], "has no z row"),
        (["--contact", "0.6,0.8,0,1e4"], "none has an equilibrium"),
    ]
    for options, message in bad:
        result, out = run_cli(tmp_path, "--samples", "30", *options)
        lines = result.stderr.strip().splitlines()
        assert result.returncode == 2 and len(lines) == 1 and message in lines[0], (options, result.stderr)
        assert "Traceback" not in result.stderr and not out.exists()


def test_gains_too_fast_for_the_rate_are_named(compiled):
    """--rate with kv beyond a sampled damper's bound on a joint's own inertia is named: the
    Panda's light wrist at 1 kHz with stability's default kv = 40. The expected joints come from
    the reference's inertia on the same configurations: kv T / min M_ii >= 1 (delay 1), >= 2
    (delay 0); kv = 2.5 (the contact scenarios') names none."""
    arm, lib = compiled("panda")
    qs = sample_q(arm, np.random.default_rng(0), 64)
    lightest = np.min([np.diag(ref.inertia(arm, q)) for q in qs], axis=0)
    for delay, bound in ((0, 2.0), (1, 1.0)):
        loop = stability.Loop(1000.0, delay)
        named = stability.too_fast_joints(arm, lib, np.full(7, 40.0), loop)
        expected = [i for i in range(7) if 40.0 / 1000.0 / lightest[i] >= bound]
        assert expected and [int(n[2 : n.index("]")]) for n in named] == expected, (named, expected)
        assert stability.too_fast_joints(arm, lib, np.full(7, 2.5), loop) == []
    assert stability.too_fast_joints(arm, lib, np.full(7, 40.0), stability.Loop()) == []


def test_figure_of_one_configuration_per_selection_warns_nothing(compiled, tmp_path):
    """A sweep with one configuration per selection draws without matplotlib's 'identical low
    and high xlims' warning (limits are set only where the samples span a range)."""
    import warnings

    arm, lib = compiled("planar_3r")
    result = stability.run(
        arm, lib, len(stability.diagonal_selections(arm)), np.full(3, 400.0), np.full(3, 40.0)
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        stability.figure(arm, result, tmp_path / "one.png")
    assert (tmp_path / "one.png").stat().st_size > 0


@pytest.mark.parametrize(
    "name, heading", [("an_hollerbach_2r", "of 2 joint(s)"), ("planar_3r", "of 3 joints,")]
)
def test_figure_is_headed_by_the_arm_it_is_of(compiled, tmp_path, monkeypatch, name, heading):
    """stability.png names its arm and sample on every arm, the 2-joint ones too (new-user pass
    16: a quadruped leg's picture of 2 joints had no heading, only the 3-joint one had)."""
    import matplotlib.figure

    arm, lib = compiled(name)
    titles = []
    save = matplotlib.figure.Figure.savefig
    monkeypatch.setattr(
        matplotlib.figure.Figure,
        "savefig",
        lambda fig, *a, **k: (titles.append(fig._suptitle and fig._suptitle.get_text()), save(fig, *a, **k)),
    )
    kp, kv = np.full(arm.nq, 400.0), np.full(arm.nq, 40.0)
    result = stability.run(arm, lib, 4 * len(stability.diagonal_selections(arm)), kp, kv)
    stability.figure(arm, result, tmp_path / "s.png")
    assert len(titles) == 1 and titles[0].startswith(f"{name}: "), titles
    assert f"sampled configurations {heading}" in titles[0], titles


def test_figure_axes_are_named_as_the_header_indexes_q():
    """stability.png's axes: q[0] first, as the C API indexes q, with the arm's joint name where
    it gives one, and the unit (deg for revolute, m for prismatic)."""
    text = (ROOT / "arms" / "planar_3r.yaml").read_text()
    plain = armfile.parse(text.encode(), "planar_3r.yaml")
    assert [stability.axis_label(plain, j) for j in range(3)] == ["q[0] (deg)", "q[1] (deg)", "q[2] (deg)"]
    named = armfile.parse(
        text.replace("{type: revolute, a: 0.4", "{name: elbow, type: revolute, a: 0.4").encode()
    )
    assert stability.axis_label(named, 1) == "q[1] elbow (deg)"
    stanford = armfile.load(ROOT / "arms" / "stanford.yaml")
    assert stability.axis_label(stanford, 2) == "q[2] (m)"


def test_figure_labels_of_long_joint_names_stay_in_the_picture(compiled, tmp_path, monkeypatch):
    """A URDF's long joint names (a finger's 'finger_upper_to_middle_joint') wrap onto lines
    that fit: every axis label lies inside the picture and off every other panel (on one line,
    'q[1] finger_upper_to_middle_joint (deg)' ran into the next panel and past the right edge)."""
    import matplotlib.pyplot as plt

    arm, lib = compiled("planar_3r")
    text = (ROOT / "arms" / "planar_3r.yaml").read_text()
    for name in (
        "finger_base_to_upper_joint",
        "finger_upper_to_middle_joint",
        "finger_middle_to_lower_joint",
    ):
        text = text.replace("- {type: revolute", f"- {{name: {name}, type: revolute", 1)
    named = armfile.parse(text.encode(), "planar_3r.yaml")
    result = stability.run(arm, lib, 70, np.full(3, 400.0), np.full(3, 40.0))
    figures, close = [], plt.close
    monkeypatch.setattr(plt, "close", lambda fig: (figures.append(fig), close(fig)))
    stability.figure(named, result, tmp_path / "s.png")
    (fig,) = figures
    picture = fig.bbox
    panels = [ax for ax in fig.axes if ax.get_visible()]
    for ax in panels:
        for label in (ax.xaxis.label, ax.yaxis.label):
            assert label.get_text().replace("\n", "").endswith("_joint (deg)"), label.get_text()
            box = label.get_window_extent()
            assert picture.x0 <= box.x0 and box.x1 <= picture.x1, label.get_text()
            assert picture.y0 <= box.y0 and box.y1 <= picture.y1, label.get_text()
            assert not any(box.overlaps(other.get_window_extent()) for other in panels if other is not ax)


@pytest.mark.parametrize("name", ["an_hollerbach_2r", "planar_3r"])
def test_figure_draws_every_sample_whole_inside_its_panel(compiled, tmp_path, monkeypatch, name):
    """Each dot lies inside its panel by at least its own radius (display pixels): the extreme
    samples are not half cut by the frame, as with limits at exactly the samples' span. The key
    (one, naming the four verdicts) is outside every panel: inside the first it hid samples (a
    Go2 leg's and an iCub arm's maps). Both layouts: per S (2 joints), per joint pair."""
    import matplotlib.pyplot as plt

    arm, lib = compiled(name)
    result = stability.run(arm, lib, 200, np.full(arm.nq, 400.0), np.full(arm.nq, 40.0))
    figures, close = [], plt.close
    monkeypatch.setattr(plt, "close", lambda fig: (figures.append(fig), close(fig)))
    stability.figure(arm, result, tmp_path / "s.png")
    (fig,) = figures
    for ax in fig.axes:
        box = ax.get_window_extent()
        for line in ax.get_lines():
            if len(line.get_xdata()) == 0:
                continue
            radius = line.get_markersize() / 2 * fig.dpi / 72
            px = ax.transData.transform(np.column_stack([line.get_xdata(), line.get_ydata()]))
            assert px[:, 0].min() - box.x0 >= radius and box.x1 - px[:, 0].max() >= radius, ax.get_title()
            assert px[:, 1].min() - box.y0 >= radius and box.y1 - px[:, 1].max() >= radius, ax.get_title()
    (key,) = fig.legends
    assert [t.get_text() for t in key.get_texts()] == [
        "stable, eq. 13 holds",
        "violates eq. 13",
        "unstable",
        "singular",
    ]
    assert all(ax.get_legend() is None for ax in fig.axes)
    drawn = key.get_window_extent()
    assert not any(drawn.overlaps(ax.get_window_extent()) for ax in fig.axes if ax.get_visible())
