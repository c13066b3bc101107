"""--gains FILE (gen/cli/options.py): the gains.yaml hybridgen tune writes, read back by stability,
contact, safety and certify, each saying which gains it used and the file's sha256; the files it
refuses in one line. The invocations are the cheapest each command has (a few samples, a few
periods, one box)."""

from __future__ import annotations

import argparse
import hashlib
import json
from dataclasses import replace
from pathlib import Path

import pytest
import yaml

from conftest import ROOT
from hybridgen.analysis import safety
from hybridgen.arm import armfile
from hybridgen.cli.app import main
from hybridgen.cli.options import gains_file

ARM = "an_hollerbach_2r"


def _folder(lib) -> str:
    return str(Path(lib._dll._name).parent)


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def tuned(compiled, tmp_path_factory):
    """tune's own output on the paper's wall, tiny: (gains.yaml, tune.json's summary, library)."""
    arm, lib = compiled(ARM)
    out = tmp_path_factory.mktemp("gains") / "tune"
    status = main(
        [
            "tune", ARM, "--stiffness", "1e3:1e5", "--selection", "y:x", "--box", "q2=15deg:165deg",
            "--samples", "4", "--library", _folder(lib), "--out", str(out),
        ]
    )  # fmt: skip
    assert status in (0, 3)  # feasible or not, the file is written
    return out / "gains.yaml", json.loads((out / "tune.json").read_text()), lib


def test_round_trip_of_tune_writer_and_the_reader(tuned):
    """The reader gives back exactly the gains tune.json records (YAML floats are repr's, exact),
    the arm's sha256 is the arm file's (hashlib here), kf and force_damping one per task row."""
    path, summary, _ = tuned
    arm = armfile.load(ROOT / "arms" / f"{ARM}.yaml")
    data = yaml.safe_load(path.read_text())
    assert data["arm"] == ARM and data["arm_sha256"] == _sha256(ROOT / "arms" / f"{ARM}.yaml")
    got = gains_file(argparse.Namespace(gains=path, arm=ARM), arm, {})
    g = summary["gains"]
    assert got.kp.tolist() == g["kp"] and got.kv.tolist() == g["kv"]
    assert got.kf.tolist() == g["kf"] and got.force_damping.tolist() == g["kd"]
    # per task row, the search's one kf and one kd on every row (docs/tune.md, "The output")
    assert len(got.kf) == len(got.force_damping) == arm.nt
    assert len(set(got.kf)) == len(set(got.force_damping)) == 1
    assert got.sha256 == _sha256(path) and got.status == ("feasible" if summary["feasible"] else "infeasible")


def test_stability_contact_certify_use_the_file(tuned, tmp_path, capsys):
    path, summary, lib = tuned
    sha = _sha256(path)
    g = summary["gains"]

    assert main(["stability", ARM, "--gains", str(path), "--samples", "3", "--out", str(tmp_path / "s")]) == 0
    report = (tmp_path / "s" / "report.md").read_text()
    assert f"gains from {path} (sha256 {sha}" in report
    # the title gives them to 6 digits, as tune's report does (a tuned gain's 17 digits made it
    # hundreds of characters long); stability.json keeps them exact (below)
    six = {k: "[" + ", ".join(f"{v:.6g}" for v in g[k]) + "]" for k in ("kp", "kv", "kf")}
    assert report.splitlines()[0].endswith(f", kp = {six['kp']}, kv = {six['kv']}"), report.splitlines()[0]
    assert any(len(repr(v)) > 8 for v in g["kp"] + g["kv"])  # so the 6 digits are a rounding
    # tune's loop, as gains.yaml records it, is not stability's default (continuous time): said
    tuned = yaml.safe_load(path.read_text())["settings"]
    rate, delay = f"{tuned['rate']:g}", tuned["delay"]
    assert (rate, delay) == ("1000", 1)  # tune's defaults: the note below is not for nothing
    note = f"note: tuned for the loop sampled at {rate} Hz, delay {delay} (--rate {rate} --delay {delay})"
    assert f"{note}, not this run's (continuous time)" in report
    result = json.loads((tmp_path / "s" / "stability.json").read_text())
    assert result["kp"] == g["kp"] and result["kv"] == g["kv"] and result["gains_file"]["sha256"] == sha

    capsys.readouterr()  # stability's report, read above from report.md
    argv = ["contact", ARM, "--scenario", "wall", "--gains", str(path), "--library", _folder(lib)]
    argv += ["--duration", "0.02", "--substeps", "2", "--delay", str(delay), "--out", str(tmp_path / "c")]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert f"gains from {path} (sha256 {sha}" in out and "note: tuned for" not in out  # tune's loop
    metrics = json.loads((tmp_path / "c" / "metrics.json").read_text())
    assert metrics["gains_file"]["sha256"] == sha
    for run in metrics["runs"]:  # the force row's kf and every row's kd are the file's
        assert run["kf"] == g["kf"][0] and run["remedies"]["damping"] == g["kd"]

    argv = ["certify", ARM, "--formulation", "min_norm", "--box", "q2=70deg:90deg", "--gains", str(path)]
    argv += ["--max-boxes", "1", "--workers", "1", "--library", _folder(lib), "--out", str(tmp_path / "x")]
    assert main(argv) == 0
    cert = json.loads((tmp_path / "x" / "certify.json").read_text())
    assert list(cert["kp"]) == g["kp"] and list(cert["kv"]) == g["kv"] and list(cert["kf"]) == g["kf"]
    assert sha in (tmp_path / "x" / "report.md").read_text() and cert["gains_file"]["sha256"] == sha
    assert f"Gains: kp = {six['kp']}, kv = {six['kv']}; " in (tmp_path / "x" / "report.md").read_text()
    # a file tune found infeasible: certify's report says so beside its hash, as stability's does
    text = path.read_text()
    infeasible = tmp_path / "infeasible.yaml"
    infeasible.write_text(text.replace(f"status: {yaml.safe_load(text)['status']}\n", "status: infeasible\n"))
    argv[argv.index(str(path))] = str(infeasible)
    argv[-1] = str(tmp_path / "y")
    assert main(argv) == 0
    hashes = (tmp_path / "y" / "report.md").read_text().split("Hashes (sha256):")[1]
    assert f"; tune's verdict: infeasible): {_sha256(infeasible)}" in hashes, hashes


def test_safety_uses_the_file_with_a_scalar_broadcast(compiled, tmp_path, monkeypatch):
    """safety's scenario, cut to 20 periods, on the committed puma560 library: a file with kp a
    scalar (every joint's, as --kp 400 is) and kv a list drives both formulations."""
    arm, lib = compiled("puma560")
    file = tmp_path / "gains.yaml"
    kv = [40.0, 41.0, 42.0, 5.0, 6.0, 7.0]
    file.write_text(
        yaml.safe_dump(
            {"arm": "puma560", "arm_sha256": arm.sha256, "kp": 400.0, "kv": kv, "kf": 0, "force_damping": 0}
        )
    )
    monkeypatch.setitem(safety.SCENARIOS, "puma560", replace(safety.SCENARIOS["puma560"], duration=0.02))
    monkeypatch.setattr("hybridgen.kit.codegen.codegen", lambda *args, **kwargs: Path(_folder(lib)))
    out = tmp_path / "safety"
    assert main(["safety", "puma560", "--gains", str(file), "--out", str(out)]) == 0
    result = json.loads((out / "safety.json").read_text())
    assert result["kp"] == [400.0] * 6 and result["kv"] == kv
    assert result["gains_file"]["sha256"] == _sha256(file)
    assert f"gains from {file} (sha256 {_sha256(file)}" in (out / "report.md").read_text()


def _edited(tuned, tmp_path, **changes) -> Path:
    data = yaml.safe_load(tuned[0].read_text())
    data.update(changes)
    path = tmp_path / "edited.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(
    "changes, extra, says",
    [
        ({"kp": [400.0, -1.0]}, [], "kp must be finite and > 0, got -1.0"),
        ({"force_damping": [0.0, -2.0]}, [], "force_damping must be finite and >= 0"),
        ({"kv": [1.0, 2.0, 3.0]}, [], "kv has 3 values, expected 1 or 2"),
        ({"kf": [1.0, 2.0, 3.0]}, [], "kf has 3 values, expected 1 or 2"),
        ({"kp": ".inf"}, [], "kp must be numbers"),
        ({"kp": [float("nan"), 1.0]}, [], "kp must be finite"),
        ({"arm": "panda"}, [], "made for the arm 'panda', not an_hollerbach_2r"),
        ({"arm_sha256": "0" * 64}, [], "made for another arm file of an_hollerbach_2r"),
        ({}, ["--kp", "300"], "not with --kp"),
        ({"force_filter": -0.001}, [], "force_filter must be one finite number >= 0 (s), got -0.001"),
        ({"force_filter": float("nan")}, [], "force_filter must be one finite number >= 0 (s), got nan"),
        ({"force_filter": [0.001]}, [], "force_filter must be one finite number >= 0 (s), got [0.001]"),
        ({"force_filter": True}, [], "force_filter must be one finite number >= 0 (s), got True"),
        ({"force_filter": "2ms"}, [], "force_filter must be one finite number >= 0 (s), got '2ms'"),
    ],
)
def test_bad_file_is_one_line_exit_2(tuned, tmp_path, capsys, changes, extra, says):
    """Refused before any work (no output folder): one line, exit 2."""
    path = _edited(tuned, tmp_path, **changes)
    out = tmp_path / "o"
    assert main(["stability", ARM, "--gains", str(path), *extra, "--out", str(out)]) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if "inertia_data: note" not in line]
    assert len(err) == 1 and says in err[0], err
    assert not out.exists()


@pytest.mark.parametrize(
    "command",
    [
        ["contact", "panda", "--scenario", "table"],
        ["safety", "panda"],
        ["certify", "panda", "--formulation", "min_norm", "--box", "q2=0:1", "--selection", "x"],
    ],
)
def test_a_file_of_another_arm_is_refused_by_every_command(tuned, tmp_path, capsys, command):
    out = tmp_path / "o"
    assert main([*command, "--gains", str(tuned[0]), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"made for the arm '{ARM}', not panda" in err[0], err
    assert not out.exists()


def test_contact_refuses_the_file_with_force_damping(tuned, tmp_path, capsys):
    out = tmp_path / "o"
    argv = ["contact", ARM, "--scenario", "wall", "--gains", str(tuned[0]), "--force-damping", "3"]
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].endswith("not with --force-damping (the file gives the gains)"), err
    assert not out.exists()


TAU_F = 0.002  # s: a 2 ms force filter (docs/contact.md's remedies), as tune --force-filter writes it


def test_contact_takes_the_file_force_filter(tuned, tmp_path, capsys):
    """A file with force_filter (tune --force-filter's key): contact's controller runs with it as
    tau_f (every run's remedies say so), the gains record and the printed line name it."""
    path, summary, lib = tuned
    filtered = _edited(tuned, tmp_path, force_filter=TAU_F)
    argv = ["contact", ARM, "--scenario", "wall", "--gains", str(filtered), "--library", _folder(lib)]
    argv += ["--duration", "0.02", "--substeps", "2", "--delay", "1", "--out", str(tmp_path / "c")]
    assert main(argv) == 0
    assert "force_filter (the controller's tau_f)" in capsys.readouterr().out
    metrics = json.loads((tmp_path / "c" / "metrics.json").read_text())
    assert metrics["gains_file"]["force_filter"] == TAU_F
    assert metrics["runs"] and all(run["remedies"]["filter_s"] == TAU_F for run in metrics["runs"])


def test_contact_refuses_force_filter_with_a_file_that_gives_one(tuned, tmp_path, capsys):
    """--force-filter with a file that gives force_filter: one line, exit 2, nothing written."""
    out = tmp_path / "o"
    filtered = _edited(tuned, tmp_path, force_filter=TAU_F)
    argv = ["contact", ARM, "--scenario", "wall", "--gains", str(filtered), "--force-filter", "0.01"]
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].endswith("not with --force-filter (the file gives the force_filter)"), err
    assert not out.exists()
