"""Firmware-ready output: cross-compiled for Cortex-M, clean, libm only, bounded stack, and
run under QEMU against the numpy reference; the integration kit builds.

Needs Debian's gcc-arm-none-eabi, libnewlib-arm-none-eabi and qemu-system-arm (and cmake for
the CMake example): .ci/run installs them. Under CI (CI=true) a missing tool fails the test;
elsewhere the test is skipped with the reason."""

import json
import math
import os
import re
import subprocess

import pytest

import conftest
from conftest import BUNDLED, ROOT, committed_wall_summary, shared_codegen
from hybridgen.arm import armfile
from hybridgen.evidence import firmware
from hybridgen.kit import build as build_flags
from hybridgen.kit import footprint

pytestmark = pytest.mark.long  # `make test-long`, not `make test` (docs/verification.md)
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
# The example's first and last lines of a run (examples/control_loop/main.c says what they mean).
GAINS = re.compile(
    r"^(\w+), (\d+) joints: kp = (\S+), kv = (\S+) on every joint .*; fastest pole (\S+) 1/s", re.M
)
SUMMARY = re.compile(
    r"^after 0.2 s: the tool moved (\S+) (m|rad) along (\w+) \(pushed with (\S+) (N|N m)\); "
    r"largest error of the held rows(( \S+ (m|rad),?)+)$",
    re.M,
)
HELD_ERROR = re.compile(r" (\S+) (m|rad)")
# Its verdict's bounds (HELD_M, HELD_RAD in main.c), checked here from the printed errors: the
# program's own exit status is what is tested, these make a wrong verdict visible too.
BOUNDS = {"m": 0.01, "rad": 0.05}


def check_example_output(result, name, nq=None, task=None):
    """Exit 0, the gains line of arm ``name`` (nq and the task rows from its manifest unless
    given), a motion along the pushed row in the pushed direction, one error per kind of held
    row (m for x, y, z; rad for rx, ry, rz: none in rad for a planar x, y task) within the
    bounds, and the OK line naming the same kinds."""
    assert result.returncode == 0, result.stdout + result.stderr
    gains, found = GAINS.search(result.stdout), SUMMARY.search(result.stdout)
    assert gains and found and gains[1] == name, result.stdout
    manifest = json.loads((ROOT / "generated" / name / "manifest.json").read_text()) if nq is None else {}
    nq, task = manifest.get("nq", nq), manifest.get("task", task)
    assert int(gains[2]) == nq
    assert float(gains[5]) <= 200.0 * (1 + 1e-6), result.stdout  # the pole bound S_MAX, to print rounding
    kinds = [unit for unit in BOUNDS if any((row[0] == "r") == (unit == "rad") for row in task[1:])]
    errors = {unit: float(value) for value, unit in HELD_ERROR.findall(found[6])}
    assert list(errors) == kinds and all(errors[u] <= BOUNDS[u] for u in kinds), result.stdout
    assert "held rows for" not in result.stdout  # as many joints as held rows at least: no such note
    assert float(found[1]) > 0, result.stdout
    bounds = " and ".join(f"{BOUNDS[unit]:g} {unit}" for unit in kinds)
    assert result.stdout.rstrip().endswith(f"OK: the held rows stayed within {bounds}")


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
    assert result.stdout.splitlines()[1] == "tick 5: controller_configure failed: ERR_BAD_SELECTION (-4)"
    assert SUMMARY.search(result.stdout) and result.stdout.count("failed") == 1


@pytest.mark.parametrize(
    "arm, scale, verdict",
    [
        ("panda", "0.1", "FAIL: a held row moved more than 0.01 m or 0.05 rad"),  # 10 times too soft
        ("panda", "10", "forward_dynamics failed: ERR_NONFINITE"),  # |s| dt = 2: beyond what 1 kHz allows
        # the README's 'on any arm': the gains scale with the arm's mu_max, so |s| dt = 2 everywhere
        ("an_hollerbach_2r", "10", "forward_dynamics failed: ERR_NONFINITE"),
    ],
)
def test_example_fails_with_a_broken_gain(example_builds, arm, scale, verdict):
    """The example's exit status is its verdict: gains 10 times too soft leave the Panda's held
    rows off by more than the bounds (0.07 rad); 10 times too stiff make the sampled loop diverge
    on any arm (the README said '0.1 shows it', which the light 2R and a B1 leg hold through)."""
    result = subprocess.run([str(example_builds(arm)), "--gain-scale", scale], capture_output=True, text=True)
    assert result.returncode == 1 and verdict in result.stdout, result.stdout
    assert "OK:" not in result.stdout
    if "forward_dynamics" in verdict:  # and says why (pass 15: the status name alone)
        assert (
            "note: the simulated arm's state left the finite range: the sampled loop diverged (its "
            "fastest pole at |s| dt = 2.00;" in result.stdout
        ), result.stdout
    if "held row" in verdict:
        # the failure says why (new-user pass 14: a Tiago Pro arm failed at 11.7 mm unexplained):
        # the slowest mode of the same gains on every joint. Its damping ratio is the closed form
        # sqrt(mu_min / mu_max) of the printed 1/mu range (the print's consistency); the check
        # that could catch a wrong mode is that zeta w_n is the margin hg_poles computed from the
        # closed loop's eigenvalues with these gains (that mode is the slowest); all to their 3
        # printed digits
        printed = re.search(r"1/mu from (\S+) to (\S+) kg .*, margin (\S+) 1/s", result.stdout)
        note = re.search(
            r"^note: .* slowest mode has damping ratio (\S+) .* at (\S+) rad/s", result.stdout, re.M
        )
        assert printed and note, result.stdout
        inverse_max, inverse_min, margin = map(float, printed.groups())
        zeta, frequency = map(float, note.groups())
        assert zeta == pytest.approx(math.sqrt(inverse_max / inverse_min), rel=1e-2)
        assert -margin == pytest.approx(zeta * frequency, rel=2e-2)


# The gains line of a build with GAINS=gains.h: its path, formulation and the file's kp.
TUNED = re.compile(
    r"^an_hollerbach_2r, 2 joints: the gains of (\S+) \((\w+)\): kp = (\S+) (\S+), kv = ", re.M
)


def test_example_takes_the_gains_of_a_tuned_gains_h(tmp_path):
    """GAINS=gains.h, tune's header written from the committed wall gains (docs/tune/
    an_hollerbach_2r_wall.yaml, selection y:x: force along x, the example's own S): the example
    prints the file's kp (to its 6 printed digits: relative 5e-6) and min_norm, notes the file's
    delay 1, and ends OK with exit 0; a gains.h with 3 kp for the 2-joint arm does not compile.
    The header also carries a force filter (tau_f = 2 ms, as tune --force-filter writes it): the
    example configures and prints it. Its selections are the example's own, so no note says
    otherwise; a file tuned for x:y (force along y, as a finger's x,y:z was) gets that note."""
    from hybridgen.analysis import tune

    summary = committed_wall_summary(
        force_filter={"tau_f": 0.002},
        command="hybridgen tune an_hollerbach_2r --stiffness 1e3:1e6",  # only printed in a comment
    )

    def build(name, kp, selections=summary["selections"]):
        header = tmp_path / f"{name}.h"
        gains = {**summary["gains"], "kp": kp}
        header.write_text(tune.gains_header({**summary, "gains": gains, "selections": selections}))
        arm = ROOT / "generated" / "an_hollerbach_2r"
        made = [f"ARM_DIR={arm}", f"BUILD={tmp_path / name}", f"GAINS={header}"]
        return header, subprocess.run(
            ["make", "-s", "-C", str(EXAMPLE), *made], capture_output=True, text=True
        )

    header, made = build("gains", summary["gains"]["kp"])
    assert made.returncode == 0, made.stderr
    run = subprocess.run([str(tmp_path / "gains" / "control_loop")], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
    line = TUNED.search(run.stdout)
    assert line and line[1] == str(header) and line[2] == "min_norm", run.stdout
    assert [float(line[3]), float(line[4])] == pytest.approx(summary["gains"]["kp"], rel=5e-6)
    assert "note: tuned for a delay of 1 period(s)" in run.stdout
    assert ", tau_f = 0.002 s;" in line.string[line.start() :].splitlines()[0]
    assert run.stdout.rstrip().endswith("OK: the held rows stayed within 0.01 m")
    assert summary["selections"] == ["y:x"] and "note: tuned for the selections" not in run.stdout
    # --gain-scale 0.5: the gains printed are the ones run, the file's kp times 0.25 (they were the
    # file's, beside 'kp times 0.25', while the uniform gains' line prints the scaled ones)
    run = subprocess.run(
        [str(tmp_path / "gains" / "control_loop"), "--gain-scale", "0.5"], capture_output=True, text=True
    )
    scaled = re.search(
        r"; --gain-scale 0.5: the file's kp times 0.25, kv times 0.5\): (.*?); fastest", run.stdout
    )
    assert scaled and run.returncode == 0, run.stdout
    numbers = [float(v) for v in re.findall(r" ([-\d.e+]+)", scaled[1])]
    expected = [0.25 * k for k in summary["gains"]["kp"]] + [0.5 * k for k in summary["gains"]["kv"]]
    assert numbers[:4] == pytest.approx(expected, rel=5e-6)  # kp, kv (kf, kd follow, unscaled)
    _, made = build("other", summary["gains"]["kp"], ["x:y"])
    assert made.returncode == 0, made.stderr
    run = subprocess.run([str(tmp_path / "other" / "control_loop")], capture_output=True, text=True)
    assert "note: tuned for the selections x:y (position:force), not this loop's y:x\n" in run.stdout
    _, wrong = build("wrong", [*summary["gains"]["kp"], 1.0])
    assert wrong.returncode != 0 and "gains_file_kp_needs_hg_nq_entries" in wrong.stderr, wrong.stderr
    # the same BUILD folder without GAINS, then with it again: make rebuilds main.o each time
    # (a changed flag touches no file; the example's BUILD/main.flags records it)
    for gains, tuned in (([], False), ([f"GAINS={header}"], True)):
        made = [f"ARM_DIR={ROOT / 'generated' / 'an_hollerbach_2r'}", f"BUILD={tmp_path / 'gains'}", *gains]
        assert subprocess.run(["make", "-s", "-C", str(EXAMPLE), *made], capture_output=True).returncode == 0
        again = subprocess.run([str(tmp_path / "gains" / "control_loop")], capture_output=True, text=True)
        assert again.returncode == 0 and bool(TUNED.search(again.stdout)) == tuned, again.stdout


def test_example_says_why_gains_per_joint_left_the_tool_short_of_the_push(tmp_path):
    """A gains.h whose kp differ per joint (here 100 times on the 2R's elbow, kd 0) moves the tool
    the wrong way along the pushed row: the example fails (exit 1) and says why, the position
    loop's torque no longer orthogonal to the free motion (new-user pass 16: an ANYmal leg's tuned
    gains failed with only 'did not move along the pushed row')."""
    from hybridgen.analysis import tune

    summary = committed_wall_summary(feasible=True, command="hybridgen tune")
    kf = summary["gains"]["kf"]
    summary["gains"] = {"kp": [50.0, 5000.0], "kv": [1.0, 100.0], "kf": kf, "kd": [0.0, 0.0]}
    header = tmp_path / "gains.h"
    header.write_text(tune.gains_header(summary))
    made = [
        f"ARM_DIR={ROOT / 'generated' / 'an_hollerbach_2r'}",
        f"BUILD={tmp_path / 'build'}",
        f"GAINS={header}",
    ]
    subprocess.run(["make", "-s", "-C", str(EXAMPLE), *made], check=True, capture_output=True)
    run = subprocess.run([str(tmp_path / "build" / "control_loop")], capture_output=True, text=True)
    found = SUMMARY.search(run.stdout)
    assert run.returncode == 1 and found and float(found[1]) <= 0, run.stdout
    lines = run.stdout.splitlines()
    assert lines[-2] == "FAIL: the tool did not move along the pushed row", run.stdout
    assert lines[-1].startswith(
        "note: the gains differ per joint, so the position loop's torque is not"
    ), lines
    assert f"outweighed the push of {found[4]} N along x;" in lines[-1], lines


def test_example_on_an_imported_urdf(tmp_path):
    """The example on UR5 of example-robot-data (tests/test_urdf.py's case), whose inertia spreads
    over 2 decades: exit 0, the held rows within the bounds."""
    from test_urdf import ROBOTS, _distribution_found, robots_folder

    from hybridgen.kit.codegen import codegen

    if not _distribution_found("example-robot-data"):  # the URDF only: no Pinocchio needed here
        message = "missing example-robot-data: pip install example-robot-data (the `test` extra)"
        pytest.fail(message) if os.environ.get("CI") else pytest.skip(message)
    _, relative, base, tip, _ = next(r for r in ROBOTS if r[0] == "ur5")
    kit = codegen(robots_folder() / relative, tmp_path / "ur5", base=base, tip=tip, name="ur5")
    build = tmp_path / "build"
    subprocess.run(
        ["make", "-s", "-C", str(EXAMPLE), f"ARM_DIR={kit}", f"BUILD={build}"],
        check=True,
        capture_output=True,
    )
    check_example_output(
        subprocess.run([str(build / "control_loop")], capture_output=True, text=True),
        "ur5",
        6,
        ["x", "y", "z", "rx", "ry", "rz"],
    )


def test_example_says_before_the_run_when_the_held_rows_outnumber_the_joints(tmp_path):
    """A 2-joint chain with a 6-row task (the bench's synthetic chain): its 5 held rows cannot all
    be held, and the program says so before the run, whatever its verdict (new-user pass 15: an
    Allegro finger's 6 rows on 4 joints failed, and the failure blamed only the damping)."""
    from hybridgen.bench.harness import synthetic_arm
    from hybridgen.kit.codegen import codegen

    arm = tmp_path / "chain_2.yaml"
    arm.write_text(synthetic_arm(2))
    kit = codegen(arm, tmp_path / "chain_2")
    build = tmp_path / "build"
    made = ["make", "-s", "-C", str(EXAMPLE), f"ARM_DIR={kit}", f"BUILD={build}"]
    subprocess.run(made, check=True, capture_output=True)
    lines = subprocess.run([str(build / "control_loop")], capture_output=True, text=True).stdout.splitlines()
    assert GAINS.search(lines[0]) and lines[1].startswith(
        "note: 5 held rows for 2 joints: no joint motion holds them all at once"
    ), lines
    assert lines[1].endswith("a task of 3 rows at most (hybridgen codegen --task) can be held"), lines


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
    # the acceleration feed-forward adds M(q) (the inertia kernel) and a third mapped column
    assert counts["controller_step_accel"] > counts["controller_step"]
    library = firmware.cross_compile(folder, "panda", "float")["code_bytes"]
    assert cost["image"]["size"]["flash"] < cost["image"]["speed"]["flash"] < library
