"""`hybridgen stability`: verdicts equal the numpy reference configuration by configuration."""

import io
import json
import subprocess
import sys

import numpy as np

from conftest import ROOT
from hybridgen.analysis import stability
from hybridgen.arm import armfile
from hybridgen.base.progress import QUARTERS
from hybridgen.base.progress import bar as progress_bar
from hybridgen.evidence import reference as ref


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
