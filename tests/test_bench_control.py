"""The benchmark's control harness (bench/control.py, `hybridgen bench --only control`) builds and
runs on a tiny input: every row it reports, the checks it makes before timing (the controller
with its remedies off is hybrid_step bit for bit, or it exits with status 2), and the report's
section. Times themselves are not asserted (a program, not a test: docs/benchmarks.md)."""

import subprocess
import sys

from conftest import ROOT
from hybridgen.arm import armfile
from hybridgen.bench import control
from hybridgen.bench.report import control_markdown

SWEEP = 20  # configurations: 2 per timed chunk


def test_control_harness_runs_on_a_tiny_input():
    arm = armfile.load(ROOT / "arms" / "an_hollerbach_2r.yaml")
    folder = ROOT / "generated" / "an_hollerbach_2r"
    rows = control.run_control(folder, arm, sweep=SWEEP, scale=0.01, progress=lambda line: None)
    steps = ["hybrid_step", "controller_step", "controller_step_extras"] + [
        f"hybrid_step{variant}@{side}" for side in ("above", "below") for variant in ("", "_damped")
    ]
    poles = [f"poles_sampled_{c['label']}" for c in control.SAMPLED_CASES]
    for name in steps + poles:
        median, p99 = rows[name]
        assert 0 < median <= p99, name
    # below the threshold lambda > 0: the damped map is not MIN_NORM's, on every case
    assert rows["damped_equals_min_norm@below"] == (0, 8)
    for c in control.SAMPLED_CASES:
        assert rows[f"poles_sampled_{c['label']}_failed"] == (0, control.HARNESS["sets"])
        for clock in ("", "_cpu"):
            total, chunks_median = rows[f"sweep_{c['label']}{clock}"]
            assert total > 0 and chunks_median > 0
        failed, stable = rows[f"sweep_{c['label']}_failed_stable"]
        assert failed == 0 and 0 <= stable <= SWEEP
    text = control_markdown({"cpu": "test", "sweep": SWEEP, "rows": [{"arm": arm.name, "control": rows}]})
    assert f"| {arm.name} | {rows['hybrid_step'][0]:.0f} |" in text
    assert text.count("| 0 | 1e4 |") == 1 and text.count("| 1 | 1e6 |") == 1


def test_bench_options_are_checked():
    """Arms only with --only control; the sweep in whole chunks: one line, exit 2, before any run."""
    for args, message in (
        (["bench", "panda"], "bench takes arms only with --only control"),
        (
            ["bench", "--only", "control", "--sweep", "15"],
            "--sweep must be a multiple of 10 (timed in 10 chunks)",
        ),
    ):
        run = subprocess.run([sys.executable, "-m", "hybridgen", *args], capture_output=True, text=True)
        assert run.returncode == 2 and run.stderr.strip() == f"hybridgen: error: {message}", run.stderr


def test_a_users_arm_gets_the_damped_rows(tmp_path, monkeypatch):
    """`hybridgen bench --only control bolt.yaml` (pass 11, a Bolt leg and a Kinova arm) left
    the DAMPED columns blank, unexplained: they were drawn for the bundled arms only, to spare
    the full run's 10- and 12-joint synthetic chains; firmware-check draws them for any arm."""
    from hybridgen.bench import driver

    arm_file = tmp_path / "my_arm.yaml"  # not a bundled arm's path
    arm_file.write_text((ROOT / "arms" / "an_hollerbach_2r.yaml").read_text())
    asked = []
    monkeypatch.setattr(driver, "generate_timed", lambda path, out: {"arm": "my_arm", "folder": str(out)})
    monkeypatch.setattr(driver, "run_control", lambda *a, **k: asked.append(k["sides"]) or {})
    monkeypatch.setattr(driver, "control_markdown", lambda result, standalone: "")
    driver.run(tmp_path / "out", only="control", arms=[str(arm_file)], sweep=0)
    assert asked == [True]
