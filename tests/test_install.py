"""hybridgen as a user installs it: a wheel built from a copy of the checkout, installed into a
fresh venv outside it, run from an unrelated folder (nothing looked up in the current folder
or the source tree); and `import hybridgen` + `load()` import only numpy and the standard
library."""

import json
import subprocess
import sys
from pathlib import PurePosixPath

import pytest
from test_user_arm_file import NEW_ARM

from conftest import ROOT, copy_sources, run

HEAVY = ("casadi", "sympy", "jinja2", "yaml", "matplotlib")
LIGHT_CHECK = """
import sys, numpy as np, hybridgen
lib = hybridgen.load(sys.argv[1])
T = lib.fk(np.zeros(lib.nq))
heavy = sorted(m for m in sys.modules if m.split(".")[0] in {heavy!r})
print(json.dumps({{"file": hybridgen.__file__, "heavy": heavy, "T": T.tolist()}}))
""".replace("import sys,", "import json, sys,")


def test_wheel_holds_templates_and_arms(installed):
    """Every layer's sub-package ships (tests/test_layers.py), with the templates, the bundled
    arms and the robustness cases (data files of hybridgen.evidence)."""
    from hybridgen.evidence import robustness

    python = installed / "python"
    layers = sorted(p.name for p in (ROOT / "gen").iterdir() if (p / "__init__.py").is_file())
    listing = run(
        [
            str(python),
            "-c",
            "import importlib, sys; from hybridgen.base import resources as r; import hybridgen; "
            "print(hybridgen.__file__); print(r.template_dir('header.h.jinja').is_file()); "
            "print(' '.join(p.stem for p in r.bundled_arms())); "
            "print(' '.join(m for m in sys.argv[1:] if importlib.import_module('hybridgen.' + m))); "
            "from hybridgen.evidence import robustness as b; "
            "print(len(b.BAD_ARM_FILES), len(b.BAD_URDF_FILES))",
            *layers,
        ],
        cwd=installed,
    ).stdout.split("\n")
    assert str(installed.parent) in listing[0] and listing[1] == "True"
    assert listing[2].split() == sorted(p.stem for p in (ROOT / "arms").glob("*.yaml"))
    assert listing[3].split() == layers
    assert listing[4] == f"{len(robustness.BAD_ARM_FILES)} {len(robustness.BAD_URDF_FILES)}"


def test_every_packaged_folder_is_a_listed_package():
    """setuptools prints a 40-line "Package would be ignored" warning on every build for each
    folder inside a package that Python could import (any folder with an identifier's name)
    and `packages` does not list: seven of them (docs/paper, examples/control_loop, the
    robustness cases, ...) made ~280 lines of alarm in the log of every build. The rule,
    restated from setuptools' message: every tracked folder below a listed package's folder is
    listed too."""
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed, folders = set(config["packages"]), config["package-dir"]
    tracked = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True)
    tracked_folders = {
        str(parent) for name in tracked.stdout.split() for parent in PurePosixPath(name).parents
    }

    def folder(package: str) -> str:
        owner = max((p for p in folders if package == p or package.startswith(p + ".")), key=len)
        return "/".join([folders[owner], *package[len(owner) :].split(".")[1:]])

    importable = set()
    for package in listed:
        root = PurePosixPath(folder(package))
        for sub in map(PurePosixPath, tracked_folders):
            parts = sub.relative_to(root).parts if sub.is_relative_to(root) else ()
            if parts and all(map(str.isidentifier, parts)):
                importable.add(".".join([package, *parts]))
    assert importable - listed == set()


def test_bench_ships_apart_from_the_library(installed, elsewhere):
    """`hybridgen bench` from the wheel: the top-level bench/ is the subpackage hybridgen.bench,
    its harness templates inside it, found through the package (rendered here from another
    folder: count.cpp.jinja imports inputs.jinja through the same loader)."""
    assert "--out" in run([str(installed / "hybridgen"), "bench", "--help"], cwd=elsewhere).stdout
    script = (
        "import sys; from hybridgen.bench import harness; "
        "from hybridgen.library.loader import read_manifest; "
        "print(harness.__file__); print(' '.join(sorted(p.name for p in harness.TEMPLATES.iterdir()))); "
        "print(harness.render('count.cpp.jinja', read_manifest(sys.argv[1])))"
    )
    lines = run(
        [str(installed / "python"), "-c", script, str(ROOT / "generated" / "an_hollerbach_2r")], cwd=elsewhere
    ).stdout.split("\n")
    assert str(installed.parent) in lines[0]
    assert lines[1].split() == sorted(p.name for p in (ROOT / "bench" / "templates").iterdir())
    assert '#include "an_hollerbach_2r.h"' in lines[2:]


def test_codegen_from_another_folder(installed, elsewhere):
    (elsewhere / "scara_like.yaml").write_text(NEW_ARM)
    run([str(installed / "hybridgen"), "codegen", "scara_like.yaml", "--out", "kit"], cwd=elsewhere)
    run([str(installed / "hybridgen"), "codegen", "panda"], cwd=elsewhere)
    assert (elsewhere / "kit" / "libscara_like.so").exists()
    ours = elsewhere / "generated" / "panda"
    assert (ours / "footprint.json").exists()  # this machine's measure, beside the sources
    for committed in (ROOT / "generated" / "panda").iterdir():
        if committed.suffix != ".so" and committed.name != "footprint.json":  # the same on every machine
            assert (ours / committed.name).read_text() == committed.read_text(), committed.name
    light = json.loads(
        run([str(installed / "python"), "-c", LIGHT_CHECK.format(heavy=HEAVY), "kit"], cwd=elsewhere).stdout
    )
    assert str(installed.parent) in light["file"] and light["heavy"] == []
    assert len(light["T"]) == 4


def test_paper_and_stability_from_another_folder(installed, elsewhere):
    paper = run([str(installed / "hybridgen"), "paper", "--out", "paper"], cwd=elsewhere)
    assert "79.6" in paper.stdout and (elsewhere / "paper" / "fig3_sufficient_condition.png").exists()
    run(
        [str(installed / "hybridgen"), "stability", "panda", "--samples", "1000", "--out", "st"],
        cwd=elsewhere,
    )
    summary = json.loads((elsewhere / "st" / "stability.json").read_text())
    assert summary["evaluated"] == 63 * 16  # 63 selections of 6 rows, ceil(1000 / 63) configurations each


def test_loading_is_light(tmp_path):
    """In the test venv too: loading a library imports neither the generator nor matplotlib."""
    folder = copy_sources(ROOT / "generated" / "an_hollerbach_2r", tmp_path)
    from hybridgen.kit import build

    build.compile_library(folder, "an_hollerbach_2r")
    light = json.loads(
        run([sys.executable, "-c", LIGHT_CHECK.format(heavy=HEAVY), str(folder)], cwd=tmp_path).stdout
    )
    assert light["heavy"] == [] and light["T"][0][3] == pytest.approx(0.462 + 0.4445, rel=1e-15)
