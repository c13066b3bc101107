"""Bad input and faults: every malformed arm file is refused with its message and exit 2,
nothing is half-written, and the C library keeps its invariants under fault checks run with
ASan + UBSan and valgrind, and under libFuzzer (briefly here; `make fuzz` runs longer).

Needs gcc, clang (libFuzzer) and valgrind: .ci/run installs them. Under CI a missing tool
fails the test; elsewhere it is skipped with the reason."""

import numpy as np
import pytest

import conftest
from conftest import ROOT, copy_sources
from hybridgen.arm import armfile
from hybridgen.cli import app as cli
from hybridgen.evidence import robustness
from hybridgen.kit import build, codegen

pytestmark = pytest.mark.long  # `make test-long`, not `make test` (docs/verification.md)
FUZZED = ["an_hollerbach_2r", "panda"]


def require(*tools):
    conftest.require(*tools, install="clang valgrind")


@pytest.mark.parametrize(
    "case", robustness.BAD_ARM_FILES, ids=[case.what for case in robustness.BAD_ARM_FILES]
)
def test_malformed_arm_file(tmp_path, capsys, case):
    field, message = case.named, case.message
    path, out = tmp_path / "bad.yaml", tmp_path / "out"
    path.write_bytes(case.data)
    status = cli.main(["codegen", str(path), "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 2 and "Traceback" not in err
    assert str(path) in err and message in err and (f": {field}: " in err if field else True), err
    assert len(err.strip().splitlines()) == 1  # one message
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == ["bad.yaml"]  # nothing written


@pytest.mark.parametrize(
    "case", robustness.BAD_URDF_FILES, ids=[case.what for case in robustness.BAD_URDF_FILES]
)
def test_hostile_or_malformed_urdf(tmp_path, capsys, monkeypatch, case):
    """Exit 2, one line naming the file and the element, nothing written, nothing fetched (any
    socket use would raise)."""
    import socket

    def no_network(*_args, **_kwargs):
        raise AssertionError("the importer opened a network connection")

    monkeypatch.setattr(socket, "socket", no_network)
    base, tip, element, message = case.base, case.tip, case.named, case.message
    path, out = tmp_path / "bad.urdf", tmp_path / "out"
    path.write_bytes(case.data)
    status = cli.main(["codegen", str(path), "--base", base, "--tip", tip, "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 2 and "Traceback" not in err
    assert str(path) in err and message in err and (f": {element}" in err if element else True), err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == ["bad.urdf"]
    assert cli.main(["import", str(path), "--base", base, "--tip", tip]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and len(captured.err.strip().splitlines()) == 1


def test_robustness_report_runs_the_urdf_table(tmp_path):
    lines = []
    assert robustness._bad_urdfs(tmp_path, lines.append), lines
    assert lines[-1].startswith(f"URDF files: {len(robustness.BAD_URDF_FILES)} hostile")


def test_messages_name_the_line():
    text = next(case.data for case in robustness.BAD_ARM_FILES if case.what == "negative mass")
    with pytest.raises(armfile.ArmFileError) as info:
        armfile.parse(text, "bad.yaml")
    assert info.value.line == text.decode().splitlines().index("    mass: -1.5") + 1


def test_failed_build_leaves_previous_output_intact(tmp_path, monkeypatch):
    arm = ROOT / "arms" / "an_hollerbach_2r.yaml"
    out = codegen.codegen(arm, tmp_path / "out")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    monkeypatch.setenv("CC", "false")  # a compiler that fails
    with pytest.raises(build.BuildError):
        codegen.codegen(arm, out)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no staging folder left


def test_interrupted_codegen_leaves_previous_output_intact(tmp_path, monkeypatch):
    arm = ROOT / "arms" / "an_hollerbach_2r.yaml"
    out = codegen.codegen(arm, tmp_path / "out")
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def interrupted(*_args):
        raise KeyboardInterrupt

    monkeypatch.setattr(build, "link_library", interrupted)
    with pytest.raises(KeyboardInterrupt):
        codegen.codegen(arm, out)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


@pytest.mark.parametrize("mode", ["sanitizers", "valgrind"])
@pytest.mark.parametrize("name", FUZZED)
def test_fault_checks(name, mode):
    require("gcc", "valgrind")
    arm = armfile.load(ROOT / "arms" / f"{name}.yaml")
    result = robustness.run_checks(ROOT / "generated" / name, arm, mode)
    assert result["returncode"] == 0 and result["failures"] == 0 and result["calls"] > 500, result["output"]
    if mode == "valgrind":
        assert result["reports"] == 0


@pytest.mark.parametrize(
    "fault, original, injected",
    [
        (
            "writes past its output",
            "  zero(T, 16);\n  if (!all_finite(q, NQ)) return HG_ERR_NONFINITE;",
            "  zero(T, 17);\n  if (!all_finite(q, NQ)) return HG_ERR_NONFINITE;",
        ),
        (
            "NaN with status OK",
            "  HG_KERNEL(fk)(q, T);\n  return finish(HG_OK, T, 16);",
            "  HG_KERNEL(fk)(q, T);\n  T[0] = (real)NAN;\n  return HG_OK;",
        ),
        (
            "partial output on error",
            "  zero(xe, NT);\n  if (!all_finite(q, NQ) || !all_finite(T_des, 16))",
            "  if (!all_finite(q, NQ) || !all_finite(T_des, 16))",
        ),
    ],
)
def test_fault_checks_catch_injected_faults(tmp_path, fault, original, injected):
    """The checks can fail: a copy of the library with one fault injected is caught."""
    require("gcc")
    copy_sources(ROOT / "generated" / "an_hollerbach_2r", tmp_path)
    source = tmp_path / "an_hollerbach_2r.c"
    text = source.read_text()
    assert original in text
    source.write_text(text.replace(original, injected))
    arm = armfile.load(ROOT / "arms" / "an_hollerbach_2r.yaml")
    result = robustness.run_checks(tmp_path, arm, "sanitizers")
    assert result["returncode"] != 0, f"{fault} not caught"


@pytest.mark.parametrize("name", FUZZED)
def test_fuzz_every_public_function_briefly(tmp_path, name):
    require("clang")
    folder = ROOT / "generated" / name
    # every function the fuzz harness can call: those without a state struct (the controller's
    # are checked in tests/test_controller.py and test_contract.py)
    for f in robustness.read_manifest(folder)["functions"]:
        if any(a["kind"] == "struct" for a in f["args"]):
            continue
        result = robustness.run_fuzz(folder, f["name"], 1, tmp_path)
        assert result["returncode"] == 0, result["output"]
        assert result["executions"] > 100


@pytest.mark.parametrize("cap", ["AN_HOLLERBACH_2R_QR_ITERATIONS_PER_ROW", "AN_HOLLERBACH_2R_SVD_MAX_SWEEPS"])
def test_iteration_cap_gives_no_convergence_with_zeroed_outputs(tmp_path, cap):
    """With a cap of 0 every iterative routine stops at once: the functions that need it return
    ERR_NO_CONVERGENCE, and the fault checks (guards, zeroed outputs) still hold."""
    require("gcc")
    folder = ROOT / "generated" / "an_hollerbach_2r"
    arm = armfile.load(ROOT / "arms" / "an_hollerbach_2r.yaml")
    result = robustness.run_checks(folder, arm, "sanitizers", (f"-D{cap}=0",))
    assert result["outside"] == result["nan_with_ok"] == result["partial_output"] == 0, result["output"]
    lib_dir = tmp_path / "lib"
    lib_dir.mkdir()
    copy_sources(folder, lib_dir)
    import subprocess

    from hybridgen import HybridgenError, load

    subprocess.run(
        [
            "gcc",
            "-std=c99",
            "-O2",
            "-fPIC",
            "-shared",
            f"-D{cap}=0",
            "-o",
            str(lib_dir / "liban_hollerbach_2r.so"),
            str(lib_dir / "an_hollerbach_2r.c"),
            "-lm",
        ],
        check=True,
    )
    lib = load(lib_dir)
    A = np.array([[1.0, 2, 0, 0], [3, 4, 1, 0], [0, 1, 5, 2], [0, 0, 1, 6]])
    # Stretched out (theta2 = 0) with both rows selected, S J is singular: the QR fast path
    # hands the pseudoinverse over to the Jacobi SVD, which the cap stops.
    q, S = np.array([0.3, 0.0]), np.eye(2)
    call = (
        (lambda: lib.eigvals(A)) if "QR" in cap else (lambda: lib.joint_error(q, S, np.ones(2), "min_norm"))
    )
    with pytest.raises(HybridgenError, match="ERR_NO_CONVERGENCE"):
        call()
