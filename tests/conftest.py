"""Shared fixtures: bundled arms compiled from their committed generated/ sources, and codegen
outputs built once per run.

`make test` runs the suite on pytest-xdist workers (docs/verification.md: the time budget). A
session fixture runs once per worker, so what several workers need is built once per run in
:func:`shared_root`, under a file lock, in a folder named by the hash of its inputs: the first
worker to ask builds it, the others wait and read it. Tests only read these folders.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from hybridgen import load
from hybridgen.arm import armfile
from hybridgen.evidence.verify import sample_q  # noqa: F401  (re-exported for the tests)
from hybridgen.kit import build
from hybridgen.kit.codegen import codegen

ROOT = Path(__file__).resolve().parent.parent
BUNDLED = sorted(p.stem for p in (ROOT / "arms").glob("*.yaml"))


def committed_wall_summary(**extra) -> dict:
    """The summary of tune's committed wall result (docs/tune/an_hollerbach_2r_wall.yaml) as
    tune.gains_header takes it, with ``extra`` keys added (the command, a force filter)."""
    import yaml

    wall = yaml.safe_load((ROOT / "docs" / "tune" / "an_hollerbach_2r_wall.yaml").read_text())
    return {
        "arm": wall["arm"],
        "gains": {"kp": wall["kp"], "kv": wall["kv"], "kf": wall["kf"], "kd": wall["force_damping"]},
        "feasible": wall["status"] == "feasible",
        "reasons": [],
        **wall["settings"],
        **wall["parameters"],
        **extra,
    }


def model_at(model, d):
    """A taylor model's value at one point: d its first variables' offsets (exact; the boxed
    joints', then k's where it is one), the noise variables (if any) anywhere in [-1, 1]."""
    from hybridgen.analysis import balls

    box = model.box
    variables = [balls.exact(x) for x in d] + [balls.interval(-1.0, 1.0)] * (len(box.deltas) - len(d))
    value = model.centre
    for G, x in zip(model.slopes, variables):
        value = value + G * x
    for H, (j, m) in zip(model.curvature, box.pairs):
        value = value + H * (variables[j] * variables[m])
    return value


def copy_sources(folder: Path, dest: Path) -> Path:
    """The sources and manifest of a generated folder (not its library) copied into ``dest``."""
    for f in Path(folder).iterdir():
        if f.suffix in (".c", ".h", ".json"):
            (dest / f.name).write_bytes(f.read_bytes())
    return dest


def require(*tools, install: str):
    """Skip when a tool is missing, except under CI (CI=true), where that fails the test."""
    missing = [t for t in tools if shutil.which(t) is None]
    if missing:
        message = f"missing {', '.join(missing)}: apt-get install {install}"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)


def shared_root(tmp_path_factory) -> Path:
    """A folder of this run that every xdist worker sees: the run's base temporary folder (each
    worker's own is inside it), or the base itself without xdist. Never one of an earlier run."""
    base = tmp_path_factory.getbasetemp()
    root = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "shared"
    root.mkdir(exist_ok=True)
    return root


def shared_build(tmp_path_factory, kind: str, inputs: bytes, make) -> Path:
    """``make(folder)`` run once per run for these ``inputs`` (every byte the result depends
    on), by whichever worker asks first; the others block on the lock until it is done."""
    root = shared_root(tmp_path_factory)
    folder = root / f"{kind}-{hashlib.sha256(inputs).hexdigest()[:16]}"
    done = folder.with_name(folder.name + ".done")
    with open(folder.with_name(folder.name + ".lock"), "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        if not done.exists():
            with contextlib.suppress(FileNotFoundError):
                shutil.rmtree(folder)  # a worker that failed half-way
            make(folder)
            done.touch()
    return folder


def shared_codegen(tmp_path_factory, arm_path: Path, real: str = "double") -> Path:
    """``codegen(arm_path, real)``, built once per run and shared by every worker: the folder."""
    inputs = b"\0".join([Path(arm_path).name.encode(), Path(arm_path).read_bytes(), real.encode()])
    return shared_build(
        tmp_path_factory,
        f"codegen-{Path(arm_path).stem}-{real}",
        inputs,
        lambda folder: codegen(arm_path, folder, real),
    )


@pytest.fixture(scope="session")
def compiled(tmp_path_factory):
    """name -> (Arm, Library) of a bundled arm, built from generated/<name>/ as committed (once
    per run, shared by the workers)."""
    cache = {}

    def make(name: str, folder: Path):
        folder.mkdir()
        build.compile_library(copy_sources(ROOT / "generated" / name, folder), name)

    def get(name: str):
        if name not in cache:
            sources = ROOT / "generated" / name
            inputs = b"\0".join(
                f.read_bytes() for f in sorted(sources.iterdir()) if f.suffix in (".c", ".h", ".json")
            )
            out = shared_build(
                tmp_path_factory, f"compiled-{name}", inputs, lambda folder: make(name, folder)
            )
            cache[name] = (armfile.load(ROOT / "arms" / f"{name}.yaml"), load(out))
        return cache[name]

    return get


@pytest.fixture(scope="session")
def float_folders(tmp_path_factory):
    """name -> codegen's REAL=float folder of every bundled arm (built once per run, shared by the
    workers)."""
    arms = ROOT / "arms"
    return {name: shared_codegen(tmp_path_factory, arms / f"{name}.yaml", "float") for name in BUNDLED}


def run(command, cwd, **kw):
    result = subprocess.run(command, cwd=cwd, capture_output=True, text=True, **kw)
    assert (
        result.returncode == 0
    ), f"{' '.join(map(str, command))}\n{result.stdout[-2000:]}\n{result.stderr[-3000:]}"
    return result


def source_copy(dest: Path) -> Path:
    """The files of the checkout that git tracks (what a clone has), without .venv or build/."""
    listed = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, text=True)
    if listed.returncode != 0:
        pytest.fail("test_install needs a git checkout to copy what a clone holds")
    for name in filter(None, listed.stdout.split("\0")):
        target = dest / name
        target.parent.mkdir(parents=True, exist_ok=True)
        if (ROOT / name).is_file():
            shutil.copy2(ROOT / name, target)
    return dest


@pytest.fixture(scope="session")
def installed(tmp_path_factory):
    """bin/ of a fresh venv holding only the wheel; the test venv's dependencies are reused
    through a .pth path line (which does not run the editable install's import hook)."""
    tmp = tmp_path_factory.mktemp("install")
    src = source_copy(tmp / "src")
    run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(tmp / "dist"),
            str(src),
        ],
        cwd=tmp,
    )
    wheels = list((tmp / "dist").glob("hybridgen-*.whl"))
    assert len(wheels) == 1
    venv = tmp / "venv"
    run([sys.executable, "-m", "venv", "--without-pip", str(venv)], cwd=tmp)
    python = venv / "bin" / "python"
    run(
        [sys.executable, "-m", "pip", "--python", str(python), "install", "-q", "--no-deps", str(wheels[0])],
        cwd=tmp,
    )
    site = run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], cwd=tmp
    ).stdout.strip()
    # every site folder of this interpreter (a venv may chain to another's through its own .pth)
    folders = [sysconfig.get_paths()["purelib"], *(p for p in sys.path if p.endswith("site-packages"))]
    Path(site, "test_venv_dependencies.pth").write_text("\n".join(dict.fromkeys(folders)) + "\n")
    shutil.rmtree(src)  # nothing may come from the source tree
    return venv / "bin"


@pytest.fixture
def elsewhere(tmp_path):
    folder = tmp_path / "elsewhere"
    folder.mkdir()
    (folder / "gen.py").write_text(
        "raise SystemExit('the working folder was imported')\n"
    )  # a shadowing trap
    return folder
