"""Input validation at the edges a user touches: arm-file expressions, arm-file errors, the CLI,
the ctypes layer's shape checks, C status codes as named errors."""

import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT
from hybridgen import HybridgenError
from hybridgen.arm import armfile
from hybridgen.arm.expr import ExpressionError, evaluate


@pytest.mark.parametrize(
    "text, value",
    [
        ("pi/2", np.pi / 2),
        ("-0.5*pi + 0.1", -np.pi / 2 + 0.1),
        ("(1 + 2) * 3 / 4", 2.25),
        ("-(-3)", 3.0),
        ("1e-3", 1e-3),
    ],
)
def test_expressions(text, value):
    # The exact value is rounded once; the float arithmetic of ``value`` may be off by an ulp.
    assert evaluate(text) == (pytest.approx(value, rel=2 * np.finfo(float).eps, abs=0), None)


@pytest.mark.parametrize(
    "text",
    [
        "__import__('os').system('true')",
        "pi.real",
        "sin(1)",
        "2**10",
        "[1]",
        "x",
        "1/0",
        "1 if 1 else 0",
        "lambda: 1",
        "",
    ],
)
def test_expressions_refused(text):
    with pytest.raises(ExpressionError):
        evaluate(text)


BASE = (ROOT / "arms" / "an_hollerbach_2r.yaml").read_text()


@pytest.mark.parametrize(
    "change, field, message",
    [
        (("alpha: 0\n", "alpah: 0\n"), "joints[0].alpah", "did you mean 'alpha'"),
        (("convention: standard", "convention: craig"), "convention", "not one of"),
        (("mass: 120.1", "mass: -1"), "joints[0].mass", "must be >= 0"),
        (
            ("inertia: [0, 0, 8.095", "inertia: [0, 0, -8.095"),
            "joints[0].inertia",
            "not positive semidefinite",
        ),
        (
            ("inertia: [0, 0, 8.095, 0", "inertia: [0, 0.001, 8.095, 0.01"),
            "joints[0].inertia",
            "not positive semidefinite",
        ),
        (("limits: [-pi, pi]", "limits: [pi, -pi]"), "joints[0].limits", "min must be below max"),
        (("name: an_hollerbach_2r", "name: int"), "name", "not a valid C identifier"),
        (("task: [x, y]", "task: [y, x]"), "task", "order"),
        (("a: 0.462", "a: __import__('os')"), "joints[0].a", "only numbers"),
    ],
)
def test_arm_file_errors(tmp_path, change, field, message):
    path = tmp_path / "bad.yaml"
    path.write_text(BASE.replace(*change, 1))
    with pytest.raises(armfile.ArmFileError) as info:
        armfile.load(path)
    assert info.value.field == field and message in str(info.value) and str(path) in str(info.value)
    assert info.value.line is not None


def test_yaml_alias_bomb_refused():
    # Each level doubles: 2^40 numbers if aliases were expanded.
    levels = "".join(f"- &l{i} [*l{i - 1}, *l{i - 1}]\n" for i in range(1, 41))
    bomb = (
        BASE.replace("gravity: [0, 0, 0]", "gravity: [0, 0, 0]\nbase: {xyz: &l0 [0, 0, 0]}")
        + "junk:\n"
        + levels
    )
    with pytest.raises(armfile.ArmFileError, match="alias|unknown field"):
        armfile.parse(bomb.encode())
    aliased = BASE.replace("gravity: [0, 0, 0]", "gravity: &g [0, 0, 0]\nbase: {xyz: *g}")
    with pytest.raises(armfile.ArmFileError, match="aliases are not allowed"):
        armfile.parse(aliased.encode())


def test_cli_bad_file_exit_2_without_traceback(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(BASE.replace("mass: 120.1", "mass: -1"))
    result = subprocess.run(
        [sys.executable, "-m", "hybridgen", "codegen", str(path), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2 and "joints[0].mass" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "o").exists()


def test_loader_checks_shapes_and_raises_named_errors(compiled):
    arm, lib = compiled("an_hollerbach_2r")
    with pytest.raises(ValueError, match="shape"):
        lib.fk(np.zeros(3))
    with pytest.raises(HybridgenError, match="ERR_NONFINITE"):
        lib.fk(np.array([np.nan, 0.0]))
    with pytest.raises(HybridgenError, match="ERR_BAD_SELECTION"):
        lib.joint_error(np.array([0.1, 1.0]), np.array([[0.5, 0.0], [0.0, 1.0]]), np.ones(2), "min_norm")
    with pytest.raises(HybridgenError, match="ERR_BAD_FORMULATION"):
        lib.joint_error(np.array([0.1, 1.0]), np.eye(2), np.ones(2), 7)
    symbol = getattr(lib._dll, "an_hollerbach_2r_fk")
    assert symbol.argtypes is not None and len(symbol.argtypes) == 2
