"""Firmware-ready output: cross-compiled for Cortex-M, clean, libm only, bounded stack, and
run under QEMU against the numpy reference; the integration kit builds.

Needs Debian's gcc-arm-none-eabi, libnewlib-arm-none-eabi and qemu-system-arm (and cmake for
the CMake example): .ci/run installs them. Under CI (CI=true) a missing tool fails the test;
elsewhere the test is skipped with the reason."""
import json
import subprocess

import pytest

import conftest
from conftest import BUNDLED, ROOT
from hybridgen import armfile, firmware
from hybridgen.codegen import codegen

STACK_LIMIT = 4096  # bytes, for the 7-joint arm


def require(*tools):
    conftest.require(*tools, install="gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm cmake")


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    out = tmp_path_factory.mktemp("firmware")
    return {(name, real): codegen(ROOT / "arms" / f"{name}.yaml", out / f"{name}-{real}", real)
            for name in BUNDLED for real in ("double", "float")}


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


def test_host_footprint_in_manifest_and_header():
    manifest = json.loads((ROOT / "generated" / "panda" / "manifest.json").read_text())
    footprint = manifest["footprint"]
    assert footprint["worst_stack_bytes"] < STACK_LIMIT
    assert set(footprint["undefined"]) <= firmware.LIBM and footprint["mutable"] == []
    header = (ROOT / "generated" / "panda" / "panda.h").read_text()
    assert f"worst-case stack {footprint['worst_stack_bytes']} bytes" in header


@pytest.mark.parametrize("name, real", [("panda", "double"), ("an_hollerbach_2r", "float")])
def test_on_target_under_qemu(folders, name, real):
    require("arm-none-eabi-gcc", "qemu-system-arm")
    worst = firmware.compare_on_target(armfile.load(ROOT / "arms" / f"{name}.yaml"), folders[(name, real)])
    assert len(worst) == 24 and max(worst.values()) <= 1.0  # check_case raises before this on a mismatch


def test_example_builds_with_the_makefile_include(tmp_path):
    build = tmp_path / "make"
    subprocess.run(["make", "-C", str(ROOT / "examples" / "control_loop"), f"BUILD={build}"], check=True,
                   capture_output=True)
    result = subprocess.run([str(build / "control_loop")], capture_output=True, text=True)
    assert result.returncode == 0 and "largest y error" in result.stdout


def test_example_builds_with_the_cmake_fragment(tmp_path):
    require("cmake")
    build = tmp_path / "cmake"
    subprocess.run(["cmake", "-S", str(ROOT / "examples" / "control_loop"), "-B", str(build)], check=True,
                   capture_output=True)
    subprocess.run(["cmake", "--build", str(build)], check=True, capture_output=True)
    result = subprocess.run([str(build / "control_loop")], capture_output=True, text=True)
    assert result.returncode == 0 and "largest y error" in result.stdout


def test_firmware_check_command(tmp_path):
    require("arm-none-eabi-gcc", "arm-none-eabi-nm", "arm-none-eabi-size", "qemu-system-arm")
    import sys
    result = subprocess.run([sys.executable, "-m", "hybridgen.cli", "firmware-check", str(ROOT / "arms" / "planar_3r.yaml"),
                             "--out", str(tmp_path)], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    rows = [line for line in result.stdout.splitlines() if line.startswith("| planar_3r")]
    assert len(rows) == 2 and all("| yes |" in r and "ok, worst" in r for r in rows)
