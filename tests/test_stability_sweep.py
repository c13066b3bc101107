"""`hybridgen stability`: verdicts equal the numpy reference configuration by configuration."""

import json
import subprocess
import sys

import numpy as np

from conftest import ROOT
from hybridgen.analysis import stability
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
    folder = out / "an_hollerbach_2r"
    summary = json.loads((folder / "stability.json").read_text())
    assert [r["selection"] for r in summary["rows"]] == ["x y", "x", "y"]
    assert all(r["min_norm_violates"] == 0 for r in summary["rows"])
    assert (folder / "stability.png").stat().st_size > 0 and "| y |" in (folder / "report.md").read_text()
