"""Firmware-ready output: cross-compiled for Cortex-M, clean, libm only, bounded stack, and
run under QEMU against the numpy reference; the integration kit builds.

Needs Debian's gcc-arm-none-eabi, libnewlib-arm-none-eabi and qemu-system-arm (and cmake for
the CMake example): .ci/run installs them. Under CI (CI=true) a missing tool fails the test;
elsewhere the test is skipped with the reason."""

import json
import re
import subprocess

import pytest

import conftest
from conftest import BUNDLED, ROOT, shared_codegen
from hybridgen.arm import armfile
from hybridgen.evidence import firmware
from hybridgen.kit import build as build_flags
from hybridgen.kit import footprint

STACK_LIMIT = 4096  # bytes, for the 7-joint arm


def require(*tools):
    conftest.require(*tools, install="gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm cmake")


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """[(name, real)] -> codegen's folder of a bundled arm, built when a test first asks for it
    (once per run, shared with the other workers: tests/conftest.py), read here."""

    class Folders:
        def __getitem__(self, key):
            name, real = key
            return shared_codegen(tmp_path_factory, ROOT / "arms" / f"{name}.yaml", real)

    return Folders()


@pytest.mark.parametrize("real", ["double", "float"])
@pytest.mark.parametrize("name", BUNDLED)
def test_cross_compiles_clean_with_libm_only(folders, name, real):
    require("arm-none-eabi-gcc", "arm-none-eabi-nm", "arm-none-eabi-size")
    result = firmware.cross_compile(folders[(name, real)], name, real)  # -Werror: raises on any warning
    assert result["mutable"] == [] and result["data_bytes"] == 0 and result["bss_bytes"] == 0
    assert result["foreign"] == [], f"not libm: {result['foreign']}"
    if real == "float":  # no soft-double helper, no double libm function
        assert not any(s.startswith("__aeabi_d") for s in result["undefined"])
        assert all(s.endswith("f") for s in result["undefined"])
    if name == "panda":
        assert result["worst_stack_bytes"] < STACK_LIMIT, result["stack_bytes"]


def test_host_footprint_report():
    """codegen's footprint.json, measured here from the committed Panda sources: within the
    stack limit, libm only, no mutable state. The header names the report, with no figure."""
    folder = ROOT / "generated" / "panda"
    report = footprint.report(folder, json.loads((folder / "manifest.json").read_text()))
    assert report["worst_stack_bytes"] < STACK_LIMIT
    assert set(report["undefined"]) <= firmware.LIBM and report["mutable"] == []
    header = (folder / "panda.h").read_text()
    assert footprint.REPORT in header and f"{report['worst_stack_bytes']} bytes" not in header


@pytest.mark.parametrize("name, real", [("panda", "double"), ("an_hollerbach_2r", "float")])
def test_on_target_under_qemu(folders, name, real):
    require("arm-none-eabi-gcc", "qemu-system-arm")
    worst = firmware.compare_on_target(armfile.load(ROOT / "arms" / f"{name}.yaml"), folders[(name, real)])
    assert len(worst) == 24 and max(worst.values()) <= 1.0  # check_case raises before this on a mismatch


EXAMPLE = ROOT / "examples" / "control_loop"
# The last line of the example. Its worst error over the position-controlled rows is a stability
# check, not an accuracy one: held rows stay within a few cm (or 0.1 rad) on every bundled arm,
# while an unstable loop (e.g. gains beyond 2 / dt) throws them by metres or radians.
SUMMARY = re.compile(
    r"^(\w+), (\d+) joints: after 0.2 s, task row 0 moved (\S+) \(m or rad\); "
    r"largest error of the position-controlled rows (\S+)$",
    re.M,
)
HELD = 0.5


def check_example_output(result, name):
    assert result.returncode == 0, result.stdout + result.stderr
    found = SUMMARY.search(result.stdout)
    assert found and found[1] == name, result.stdout
    manifest = json.loads((ROOT / "generated" / name / "manifest.json").read_text())
    assert int(found[2]) == manifest["nq"]
    assert abs(float(found[3])) > 0 and float(found[4]) < HELD, result.stdout  # it moved, and the rest held


@pytest.fixture(scope="module")
def example_builds(tmp_path_factory):
    """name -> the example built with make against generated/<name> (objects in a temp folder)."""
    out = tmp_path_factory.mktemp("example")

    def get(name):
        build = out / name
        if not (build / "control_loop").exists():
            subprocess.run(
                ["make", "-s", "-C", str(EXAMPLE), f"ARM_DIR={ROOT / 'generated' / name}", f"BUILD={build}"],
                check=True,
                capture_output=True,
            )
        return build / "control_loop"

    return get


@pytest.mark.parametrize("name", BUNDLED)
def test_example_builds_and_runs_with_the_makefile_include(example_builds, name):
    check_example_output(subprocess.run([str(example_builds(name))], capture_output=True, text=True), name)


@pytest.mark.parametrize("name", BUNDLED)
def test_example_builds_and_runs_with_the_cmake_fragment(tmp_path, name):
    require("cmake")
    build = tmp_path / "cmake"
    subprocess.run(
        ["cmake", "-S", str(EXAMPLE), "-B", str(build), f"-DARM_DIR={ROOT / 'generated' / name}"],
        check=True,
        capture_output=True,
    )
    made = subprocess.run(
        ["cmake", "--build", str(build), "--verbose"], check=True, capture_output=True, text=True
    )
    library_line = next(line for line in made.stdout.splitlines() if f"{name}.c.o -c" in line)
    assert " ".join(build_flags.CODEGEN_FLAGS) in library_line  # the kit builds the library optimized
    check_example_output(subprocess.run([str(build / "control_loop")], capture_output=True, text=True), name)


def test_example_reports_a_failed_call_and_holds(example_builds):
    """An invalid S asked at tick 5 (controller_configure): the refusal is printed with its status
    name, the controller runs on with its configuration, and the exit status says a call failed."""
    result = subprocess.run(
        [str(example_builds("panda")), "--bad-selection-at", "5"], capture_output=True, text=True
    )
    assert result.returncode == 1
    assert result.stdout.splitlines()[0] == "tick 5: controller_configure failed: ERR_BAD_SELECTION (-4)"
    assert SUMMARY.search(result.stdout) and result.stdout.count("failed") == 1


def test_kit_makefile_include_sets_the_optimization_flags(tmp_path):
    """A user's Makefile that compiles the library by make's implicit rule gets the library's
    flags after its own CFLAGS; setting <NAME>_OPTFLAGS overrides them."""
    folder = ROOT / "generated" / "planar_3r"
    user = tmp_path / "Makefile"
    user.write_text(f"include {folder}/planar_3r.mk\nCFLAGS = -O0\nall: $(PLANAR_3R_SOURCES:.c=.o)\n")
    dry = subprocess.run(
        ["make", "-n", "-B", "-f", str(user), "CC=gcc"], capture_output=True, text=True, check=True
    ).stdout
    assert f"-O0 {' '.join(build_flags.CODEGEN_FLAGS)}" in dry
    dry = subprocess.run(
        ["make", "-n", "-B", "-f", str(user), "CC=gcc", "PLANAR_3R_OPTFLAGS=-Os"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert "-O0 -Os" in dry and "-funroll-loops" not in dry


def test_firmware_check_command(tmp_path):
    require("arm-none-eabi-gcc", "arm-none-eabi-nm", "arm-none-eabi-size", "qemu-system-arm")
    import sys

    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "hybridgen",
            "firmware-check",
            str(ROOT / "arms" / "planar_3r.yaml"),
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    rows = [
        line
        for line in result.stdout.splitlines()
        if line.startswith("| planar_3r | double") or line.startswith("| planar_3r | float")
    ]
    assert len(rows) == 2 and all("| yes |" in r and "ok, worst" in r for r in rows)
    report = json.loads((tmp_path / "report.json").read_text())
    assert set(report) == {"planar_3r"} and set(report["planar_3r"]) == {"double", "float"}
    for cost in report["planar_3r"].values():
        assert set(cost["functions"]) == set(firmware.COUNTED)
        assert all(
            isinstance(f["instructions"], int) and f["instructions"] > 0 for f in cost["functions"].values()
        )
        assert set(cost["image"]) == {"speed", "size"}
        assert all(set(i) == {"flash", "ram"} for i in cost["image"].values())
    assert "| planar_3r |" in (tmp_path / "report.md").read_text()


def test_cost_on_target(folders):
    """Instructions per call (calibrated inside instructions_per_call, which raises unless SysTick
    ticks exactly 2^shift x 25 MHz per instruction) and the real-time image of the Panda in float.
    hybrid_step computes fk, the Jacobian and more, so it costs more than either; controller_step
    with its remedies off costs at most 1.15 hybrid_step (the issue's budget); the image
    without the analysis functions is smaller than the whole library's code, and -Os smaller
    than -O2 -funroll-loops. DAMPED on cost cases above its threshold (where the QR's bound
    proves it: MIN_NORM's QR path, no SVD) costs at most 1.25 x MIN_NORM's hybrid_step (issue
    25's goal; measured 1.02 x), and less than on cases below it (a Jacobi SVD)."""
    require("arm-none-eabi-gcc", "arm-none-eabi-size", "qemu-system-arm")
    folder = folders[("panda", "float")]
    cost = firmware.cost(armfile.load(ROOT / "arms" / "panda.yaml"), folder)
    counts = {name: f["instructions"] for name, f in cost["functions"].items()}
    assert list(counts) == list(firmware.COUNTED)
    assert counts["hybrid_step/damped@above"] <= 1.25 * counts["hybrid_step"]
    assert counts["hybrid_step/damped@below"] > counts["hybrid_step/damped@above"]
    assert counts["hybrid_step"] > max(
        counts["fk"], counts["jacobian"], counts["gravity"], counts["pose_error"]
    )
    assert counts["joint_error"] > counts["jacobian"] and counts["pose_error"] > counts["fk"]
    # issue 21: the sampled controller with its remedies off costs at most 1.15 hybrid_step, and
    # the remedies cost something
    assert counts["controller_step"] <= 1.15 * counts["hybrid_step"]
    assert counts["controller_step/extras"] > counts["controller_step"]
    library = firmware.cross_compile(folder, "panda", "float")["code_bytes"]
    assert cost["image"]["size"]["flash"] < cost["image"]["speed"]["flash"] < library
