"""The repository's habits, so that they hold after every change: the Python is clean under
ruff (lint and format, pyproject.toml's settings), the C runtime is plain C formatted as the
committed .clang-format says; the templates
are glue, the README is short, and the licence of generated code is stated."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT

BIN = Path(sys.executable).parent


@pytest.mark.parametrize("command", [["check"], ["format", "--check"]], ids=["lint", "format"])
def test_ruff_is_clean(command):
    run = subprocess.run([BIN / "ruff", *command, "."], cwd=ROOT, capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr


def test_clang_format_clean():
    """templates/runtime/* and the harness are formatted as the committed .clang-format says."""
    clang_format = Path(sys.executable).parent / "clang-format"
    files = sorted((ROOT / "templates" / "runtime").iterdir()) + [ROOT / "tests" / "runtime" / "harness.c"]
    command = [str(clang_format), f"--style=file:{ROOT / '.clang-format'}", "--dry-run", "--Werror"]
    result = subprocess.run([*command, *map(str, files)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_templates_are_glue():
    """No template holds algorithmic C (the runtime is plain C in templates/runtime/, with no
    template syntax) and none is longer than 300 lines."""
    for template in (ROOT / "templates").rglob("*.jinja"):
        assert len(template.read_text().splitlines()) <= 300, template
    for source in (ROOT / "templates" / "runtime").iterdir():
        if source.suffix in (".c", ".h"):
            assert not re.search(r"\{\{|\{%", source.read_text()), f"{source}: template syntax"


def test_readme_is_short_and_the_licences_are_stated():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 200
    assert "Apache License" in (ROOT / "LICENSE").read_text()
    assert re.search(r"files it generates", readme), "the README states the licence of generated code"


def test_ci_runs_every_test():
    """`make test` leaves the long checks out and `make test-long` runs only them; CI runs both,
    so no test is left out of CI."""
    makefile = (ROOT / "Makefile").read_text()
    recipe = {
        target: re.search(rf"^{target}: .*\n\t(.*)$", makefile, re.M).group(1)
        for target in ("test", "test-long")
    }
    assert recipe["test"].endswith('-m "not long"') and recipe["test-long"].endswith("-m long")
    steps = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert "make test" in steps and "make test-long" in steps
