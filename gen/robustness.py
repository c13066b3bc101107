"""Bad input and faults: the table of malformed arm files, and the C fault checks (guarded
outputs, poisoned inputs) run under AddressSanitizer + UndefinedBehaviorSanitizer, under
valgrind memcheck, and as libFuzzer targets. `hybridgen robustness` reports all of it."""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from . import armfile, verify
from .codegen import codegen
from .emit import environment
from .loader import read_manifest
from .printer import hex_literal
from .resources import template_dir

TEMPLATES = template_dir("robustness")
BASE_ARM = """name: probe
convention: standard
gravity: [0, 0, -9.81]
task: [x, y, z]
joints:
  - type: revolute
    a: 0.3
    alpha: pi/2
    d: 0.1
    theta: 0
    limits: [-2, 2]
    mass: 1.5
    com: [0, 0, 0.1]
    inertia: [0.02, 0.02, 0.01, 0, 0, 0]
  - type: prismatic
    a: 0.2
    alpha: 0
    d: 0
    theta: 0
    mass: 1
"""

_STRICT = "strict_inertia: true\ntask:"

# (what, text replaced in BASE_ARM, replacement, field named in the message, message fragment).
# An empty "replaced" means: the replacement is the whole file.
BAD_ARM_FILES = [
    ("missing field", "    d: 0.1\n", "", "joints[0].d", "missing required field"),
    (
        "unknown field, did-you-mean",
        "    alpha: pi/2",
        "    alhpa: pi/2",
        "joints[0].alhpa",
        "did you mean 'alpha'",
    ),
    (
        "unknown top-level field",
        "task: [x, y, z]",
        "task: [x, y, z]\ntasks: [x]",
        "tasks",
        "did you mean 'task'",
    ),
    ("wrong type: text for a number", "    a: 0.3", "    a: long", "joints[0].a", "only numbers, pi"),
    ("wrong type: boolean", "    a: 0.3", "    a: true", "joints[0].a", "expected a number"),
    (
        "wrong type: list for a number",
        "    mass: 1.5",
        "    mass: [1.5]",
        "joints[0].mass",
        "expected a single value",
    ),
    (
        "wrong type: mapping for a list",
        "gravity: [0, 0, -9.81]",
        "gravity: {z: -9.81}",
        "gravity",
        "expected a list",
    ),
    ("wrong length", "    com: [0, 0, 0.1]", "    com: [0, 0.1]", "joints[0].com", "expected 3 numbers"),
    ("not finite: .inf", "    d: 0.1", "    d: .inf", "joints[0].d", "not finite"),
    (
        "not finite: .nan",
        "    theta: 0\n    limits",
        "    theta: .nan\n    limits",
        "joints[0].theta",
        "not finite",
    ),
    ("negative mass", "    mass: 1.5", "    mass: -1.5", "joints[0].mass", "must be >= 0"),
    (
        "negative armature",
        "    mass: 1\n",
        "    mass: 1\n    armature: -0.1\n",
        "joints[1].armature",
        "must be >= 0",
    ),
    (
        "inertia not positive semidefinite",
        "[0.02, 0.02, 0.01, 0, 0, 0]",
        "[0.02, 0.02, -0.01, 0, 0, 0]",
        "joints[0].inertia",
        "not positive semidefinite",
    ),
    (
        "inertia violates the triangle inequality, strict_inertia",
        None,
        BASE_ARM.replace("[0.02, 0.02, 0.01, 0, 0, 0]", "[0.01, 0.01, 0.05, 0, 0, 0]").replace(
            "task:", _STRICT
        ),
        "joints[0].inertia",
        "triangle inequality",
    ),
    (
        "rotational inertia without mass, strict_inertia",
        None,
        BASE_ARM.replace("    mass: 1.5\n", "    mass: 0\n").replace("task:", _STRICT),
        "joints[0].inertia",
        "without mass has rotational inertia",
    ),
    (
        "strict_inertia not a boolean",
        "task: [x, y, z]",
        "strict_inertia: maybe\ntask: [x, y, z]",
        "strict_inertia",
        "expected true or false",
    ),
    (
        "zero axis (urdf convention)",
        None,
        "name: probe\nconvention: urdf\ngravity: [0, 0, 0]\ntask: [x]\njoints:\n"
        "  - {type: revolute, axis: [0, 0, 0]}\n",
        "joints[0].axis",
        "must be a unit vector",
    ),
    (
        "limits on a continuous joint",
        None,
        "name: probe\nconvention: urdf\ngravity: [0, 0, 0]\ntask: [x]\njoints:\n"
        "  - {type: continuous, axis: [0, 0, 1], limits: [-1, 1]}\n",
        "joints[0].limits",
        "no limits",
    ),
    (
        "DH field in a urdf-convention joint",
        None,
        "name: probe\nconvention: urdf\ngravity: [0, 0, 0]\ntask: [x]\n"
        "joints:\n  - {type: revolute, axis: [0, 0, 1], alpha: 0}\n",
        "joints[0].alpha",
        "unknown field",
    ),
    (
        "limits with min > max",
        "    limits: [-2, 2]",
        "    limits: [2, -2]",
        "joints[0].limits",
        "min must be below max",
    ),
    (
        "unknown convention",
        "convention: standard",
        "convention: craig",
        "convention",
        "not one of: standard, modified, urdf",
    ),
    (
        "unknown joint type",
        "  - type: prismatic",
        "  - type: spherical",
        "joints[1].type",
        "not one of: revolute, prismatic",
    ),
    ("name not a C identifier", "name: probe", "name: 2link", "name", "not a valid C identifier"),
    ("name a C keyword", "name: probe", "name: double", "name", "not a valid C identifier"),
    ("empty task", "task: [x, y, z]", "task: []", "task", "at least one task row"),
    ("duplicate task rows", "task: [x, y, z]", "task: [x, y, y]", "task", "duplicate rows"),
    ("unknown task row", "task: [x, y, z]", "task: [x, y, w]", "task[2]", "not one of"),
    (
        "zero joints",
        None,
        "name: probe\nconvention: standard\ngravity: [0, 0, 0]\ntask: [x]\njoints: []\n",
        "joints",
        "1 to 12 joints",
    ),
    (
        "more joints than the maximum",
        None,
        "name: probe\nconvention: standard\ngravity: [0, 0, 0]\ntask: [x]\n"
        "joints:\n" + "  - {type: revolute, a: 0.1, alpha: 0, d: 0, theta: 0}\n" * 13,
        "joints",
        "1 to 12 joints",
    ),
    ("not YAML", None, "name: probe\njoints: [unclosed\n", "", "not valid YAML"),
    ("not a mapping", None, "- just\n- a list\n", "", "expected a mapping"),
    ("empty file", None, "", "", "the file is empty"),
    (
        "YAML bomb (aliases)",
        "gravity: [0, 0, -9.81]",
        "gravity: &g [0, 0, -9.81]\nbase: {xyz: *g}",
        "base.xyz",
        "aliases are not allowed",
    ),
    (
        "expression importing code",
        "    d: 0.1",
        "    d: __import__('os').system('true')",
        "joints[0].d",
        "only numbers",
    ),
    ("expression with attribute access", "    d: 0.1", "    d: pi.real", "joints[0].d", "only numbers"),
    ("expression with a call", "    d: 0.1", "    d: sin(1)", "joints[0].d", "only numbers"),
    ("expression with a power", "    d: 0.1", "    d: 2**10", "joints[0].d", "only numbers"),
    ("expression dividing by zero", "    d: 0.1", "    d: 1/(2-2)", "joints[0].d", "division by zero"),
    ("binary garbage", None, "\udcff\udcfe", "", "not UTF-8 text"),
    (
        "effort not positive",
        "    mass: 1\n",
        "    mass: 1\n    effort: 0\n",
        "joints[1].effort",
        "must be > 0",
    ),
    (
        "damping not positive",
        "task: [x, y, z]",
        "task: [x, y, z]\ndamping: {lambda_max: -0.1}",
        "damping.lambda_max",
        "must be > 0",
    ),
    (
        "unknown damping field",
        "task: [x, y, z]",
        "task: [x, y, z]\ndamping: {treshold: 0.1}",
        "damping.treshold",
        "did you mean 'threshold'",
    ),
]


BASE_URDF = """<?xml version="1.0"?>
<robot name="probe">
  <link name="base"/>
  <link name="upper"><inertial><origin xyz="0 0 0.1"/><mass value="1.5"/>
    <inertia ixx="0.02" iyy="0.02" izz="0.01" ixy="0" iyz="0" ixz="0"/></inertial></link>
  <link name="lower"><inertial><mass value="1"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.005" ixy="0" iyz="0" ixz="0"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="10" velocity="2"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="lower"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="10" velocity="2"/></joint>
</robot>
"""
URDF_BASE, URDF_TIP = "base", "lower"
_DOCTYPE = '<?xml version="1.0"?>\n<!DOCTYPE robot [\n'

# (what, text replaced in BASE_URDF, replacement, base, tip, element named, message fragment);
# None as "replaced" means: the replacement is the whole file. Run with --base/--tip as given.
BAD_URDF_FILES = [
    (
        "billion laughs (entity expansion)",
        None,
        _DOCTYPE + '<!ENTITY a "aaaaaaaaaa">\n<!ENTITY b "&a;&a;&a;&a;&a;&a;">\n'
        ']>\n<robot name="&b;"><link name="base"/></robot>\n',
        URDF_BASE,
        URDF_TIP,
        "<!DOCTYPE>",
        "refused",
    ),
    (
        "external entity (file://)",
        None,
        _DOCTYPE + '<!ENTITY x SYSTEM "file:///etc/passwd">\n]>\n'
        '<robot name="&x;"><link name="base"/></robot>\n',
        URDF_BASE,
        URDF_TIP,
        "<!DOCTYPE>",
        "refused",
    ),
    (
        "external entity (http)",
        None,
        _DOCTYPE + '<!ENTITY x SYSTEM "http://example.invalid/robot.xml">\n]>\n'
        '<robot name="&x;"><link name="base"/></robot>\n',
        URDF_BASE,
        URDF_TIP,
        "<!DOCTYPE>",
        "refused",
    ),
    (
        "external DTD",
        None,
        '<?xml version="1.0"?>\n<!DOCTYPE robot SYSTEM "file:///etc/robot.dtd">\n'
        '<robot name="probe"><link name="base"/></robot>\n',
        URDF_BASE,
        URDF_TIP,
        "<!DOCTYPE>",
        "refused",
    ),
    ("malformed XML", "</robot>", "</robt>", URDF_BASE, URDF_TIP, "", "not well-formed XML"),
    (
        "not a robot",
        None,
        '<robot_model name="probe"><link name="base"/></robot_model>\n',
        URDF_BASE,
        URDF_TIP,
        "<robot_model>",
        "root element must be <robot>",
    ),
    ("missing base link", None, None, "nowhere", URDF_TIP, "--base nowhere", "no link of that name"),
    ("missing tip link", None, None, URDF_BASE, "nowhere", "--tip nowhere", "no link of that name"),
    ("tip not below the base", None, None, "lower", "upper", "--tip upper", "is not below the base"),
    (
        "a link with two parents",
        "</robot>",
        '  <joint name="extra" type="fixed"><parent link="base"/>' '<child link="lower"/></joint>\n</robot>',
        URDF_BASE,
        URDF_TIP,
        "link 'lower'",
        "has two parents",
    ),
    (
        "a loop of joints",
        "</robot>",
        '  <link name="p"/><link name="r"/>\n'
        '  <joint name="pr" type="fixed"><parent link="p"/><child link="r"/></joint>\n'
        '  <joint name="rp" type="fixed"><parent link="r"/><child link="p"/></joint>\n</robot>',
        URDF_BASE,
        URDF_TIP,
        "link '",
        "its own ancestor",
    ),
    (
        "joint to an unknown link",
        '<child link="lower"/>',
        '<child link="lowr"/>',
        URDF_BASE,
        URDF_TIP,
        "joint 'elbow' <child>",
        "no link named 'lowr'",
    ),
    (
        "not finite: nan",
        'xyz="0.3 0 0"',
        'xyz="nan 0 0"',
        URDF_BASE,
        URDF_TIP,
        "joint 'elbow' <origin>",
        "not finite",
    ),
    (
        "not finite: inf",
        '<mass value="1"/>',
        '<mass value="inf"/>',
        URDF_BASE,
        URDF_TIP,
        "link 'lower' <inertial> <mass>",
        "not finite",
    ),
    (
        "not a number",
        'izz="0.005"',
        'izz="0.005kg"',
        URDF_BASE,
        URDF_TIP,
        "link 'lower' <inertial> <inertia>",
        "not a list of numbers",
    ),
    (
        "zero axis",
        '<axis xyz="0 1 0"/>',
        '<axis xyz="0 0 0"/>',
        URDF_BASE,
        URDF_TIP,
        "joint 'elbow' <axis>",
        "the axis is zero",
    ),
    (
        "floating joint in the chain",
        'name="elbow" type="revolute"',
        'name="elbow" type="floating"',
        URDF_BASE,
        URDF_TIP,
        "joint 'elbow'",
        "floating joint cannot be part of the arm",
    ),
    (
        "planar joint in the chain",
        'name="elbow" type="revolute"',
        'name="elbow" type="planar"',
        URDF_BASE,
        URDF_TIP,
        "joint 'elbow'",
        "planar joint cannot be part of the arm",
    ),
    (
        "mimic joint in the chain",
        '<axis xyz="0 1 0"/>',
        '<axis xyz="0 1 0"/><mimic joint="shoulder"/>',
        URDF_BASE,
        URDF_TIP,
        "joint 'elbow' <mimic>",
        "mimic joint cannot be part of the arm",
    ),
    (
        "unknown joint type",
        'name="elbow" type="revolute"',
        'name="elbow" type="ball"',
        URDF_BASE,
        URDF_TIP,
        "joint 'elbow'",
        "type 'ball' is not one of",
    ),
    (
        "negative mass",
        '<mass value="1"/>',
        '<mass value="-1"/>',
        URDF_BASE,
        URDF_TIP,
        "link 'lower' <inertial> <mass>",
        "negative mass",
    ),
    (
        "inertia not positive semidefinite",
        'izz="0.005"',
        'izz="-0.005"',
        URDF_BASE,
        URDF_TIP,
        "joints[1].inertia",
        "not positive semidefinite",
    ),
    ("binary garbage", None, "\udcff\udcfe", URDF_BASE, URDF_TIP, "", "not well-formed XML"),
]


def bad_urdf_text(replaced: str | None, replacement: str | None) -> bytes:
    if replacement is None:
        return BASE_URDF.encode()
    if replaced is None:
        return replacement.encode("utf-8", "surrogateescape")
    if replaced not in BASE_URDF:
        raise ValueError(f"{replaced!r} is not in the base URDF")
    return BASE_URDF.replace(replaced, replacement, 1).encode()


def bad_arm_text(replaced: str | None, replacement: str) -> bytes:
    if replaced is None:
        return replacement.encode("utf-8", "surrogateescape")
    if replaced not in BASE_ARM:
        raise ValueError(f"{replaced!r} is not in the base arm file")
    return BASE_ARM.replace(replaced, replacement, 1).encode()


def _size(shape, n: int) -> int:
    return int(np.prod([n if d == "n" else d for d in shape])) if shape else 1


def _functions(spec: dict, nb: int) -> list[dict]:
    """The manifest's functions with what the templates need per argument."""
    out = []
    for f in spec["functions"]:
        if any(a["kind"] == "struct" for a in f["args"]):
            continue  # the controller's functions (a state struct): tests/test_controller.py
        args, offset = [], 0
        for index, a in enumerate(f["args"]):
            a = dict(a, index=index, size=_size(a["shape"], nb))
            if a["dir"] == "in" and a["kind"] == "array":
                a["source"] = a["name"]
                a["row"] = _size([d for d in a["shape"] if d != "n"], nb)
                a["offset"] = offset
                offset += a["size"]
            args.append(a)
        names = {a["name"] for a in args}
        out.append(
            {
                "name": f["name"],
                "args": args,
                "total_in": max(offset, 1),
                "batch": any(a["kind"] == "size" for a in args),
                "has_formulation": "formulation" in names,
                "has_s": "S" in names,
            }
        )
    return out


def cases(arm: armfile.Arm, n: int, seed: int = 0) -> list[dict]:
    """Random cases, the last ones at configurations where J loses rank if the arm has one
    (all joints at 0 for serial arms with a stretched pose), plus a random 2NQ x 2NQ matrix."""
    rng = np.random.default_rng(seed)
    out = [verify.random_case(arm, rng) for _ in range(n)]
    out[-1]["q"] = np.zeros(arm.nq)  # commonly singular (stretched or aligned axes)
    for case in out:
        case["A"] = rng.normal(size=(2 * arm.nq, 2 * arm.nq))
        case["tau_in"] = 10 * case["tau"]  # ~100 N m: beyond some effort limits (P_saturate)
    return out


def check_source(folder: Path, arm: armfile.Arm, n_cases: int = 4) -> str:
    spec = read_manifest(folder)
    chosen = cases(arm, n_cases)
    used = {a["source"] for f in _functions(spec, 3) for a in f["args"] if "source" in a}
    single = spec["real"] == "float"
    inputs = {a: [[hex_literal(v, single) for v in np.ravel(c[a])] for c in chosen] for a in sorted(used)}
    return (
        environment(TEMPLATES)
        .get_template("check.c.jinja")
        .render(
            m=spec,
            P=spec["name"],
            U=spec["name"].upper(),
            cases=chosen,
            inputs=inputs,
            functions=_functions(spec, 3),
        )
    )


def fuzz_source(folder: Path, function: str) -> str:
    spec = read_manifest(folder)
    f = next(f for f in _functions(spec, 2) if f["name"] == function)
    return environment(TEMPLATES).get_template("fuzz.c.jinja").render(m=spec, P=spec["name"], f=f)


def _run(command, **kw):
    return subprocess.run(command, capture_output=True, text=True, **kw)


FAULTS = {
    "nan_with_ok": "non-finite output with status OK",
    "partial_output": "non-zero output with an error status",
    "outside": "wrote outside",
    "wrong_status": "wrong status",
    "null": "NULL not refused",
}


def run_checks(folder: Path, arm: armfile.Arm, mode: str, defines: tuple[str, ...] = ()) -> dict:
    """Build the fault checks with the library and run them: mode "sanitizers" (ASan +
    UBSan, any report aborts) or "valgrind" (memcheck, any error fails). ``defines`` go to
    the compiler (e.g. a lowered iteration cap)."""
    folder = Path(folder).resolve()
    name = read_manifest(folder)["name"]
    with tempfile.TemporaryDirectory() as tmp:
        source, exe = Path(tmp) / "check.c", Path(tmp) / "check"
        source.write_text(check_source(folder, arm))
        flags = (
            [
                "-O1",
                "-g",
                "-fsanitize=address,undefined",
                "-fno-sanitize-recover=all",
                "-fno-omit-frame-pointer",
            ]
            if mode == "sanitizers"
            else ["-O1", "-g"]
        )
        built = _run(
            [
                "gcc",
                "-std=c99",
                "-Wall",
                *flags,
                *defines,
                f"-I{folder}",
                str(source),
                str(folder / f"{name}.c"),
                "-lm",
                "-o",
                str(exe),
            ]
        )
        if built.returncode != 0:
            raise RuntimeError(built.stderr)
        command = (
            [str(exe)]
            if mode == "sanitizers"
            else [
                "valgrind",
                "--tool=memcheck",
                "--error-exitcode=3",
                "--leak-check=full",
                "--track-origins=yes",
                str(exe),
            ]
        )
        ran = _run(command, timeout=1800)
    summary = re.search(r"(\d+) calls, (\d+) failures", ran.stdout)
    errors = re.search(r"ERROR SUMMARY: (\d+) errors", ran.stderr)
    fails = [line for line in ran.stdout.splitlines() if line.startswith("FAIL")]
    return {
        "returncode": ran.returncode,
        "calls": int(summary[1]) if summary else 0,
        **{kind: sum(text in line for line in fails) for kind, text in FAULTS.items()},
        "failures": int(summary[2]) if summary else -1,
        "reports": int(errors[1]) if errors else None,
        "output": (ran.stdout + ran.stderr)[-3000:],
    }


FUZZ_FLAGS = ["-std=c99", "-O1", "-g", "-fsanitize=fuzzer,address,undefined", "-fno-sanitize-recover=all"]


def _fuzz_library(folder: Path, name: str, workdir: Path) -> Path:
    """The library compiled once per folder with the fuzzing sanitizers."""
    obj = workdir / f"{name}.fuzz.o"
    if not obj.exists():
        built = _run(
            [
                "clang",
                *FUZZ_FLAGS[:-2],
                "-fsanitize=fuzzer-no-link,address,undefined",
                "-fno-sanitize-recover=all",
                "-c",
                str(folder / f"{name}.c"),
                "-o",
                str(obj),
            ]
        )
        if built.returncode != 0:
            raise RuntimeError(built.stderr)
    return obj


def run_fuzz(folder: Path, function: str, seconds: float, workdir: Path) -> dict:
    """Build one libFuzzer target (clang, ASan + UBSan) and run it for ``seconds`` (rounded to
    whole seconds, at least 1)."""
    folder, workdir = Path(folder).resolve(), Path(workdir).resolve()
    name = read_manifest(folder)["name"]
    target = workdir / f"fuzz_{name}_{function}"
    source = target.with_suffix(".c")
    source.write_text(fuzz_source(folder, function))
    built = _run(
        [
            "clang",
            *FUZZ_FLAGS,
            f"-I{folder}",
            str(source),
            str(_fuzz_library(folder, name, workdir)),
            "-lm",
            "-o",
            str(target),
        ]
    )
    if built.returncode != 0:
        raise RuntimeError(built.stderr)
    corpus = workdir / f"corpus_{name}_{function}"
    corpus.mkdir(exist_ok=True)
    whole = max(1, int(round(seconds)))  # libFuzzer takes whole seconds
    ran = _run(
        [str(target), f"-max_total_time={whole}", "-print_final_stats=1", str(corpus)],
        timeout=whole + 120,
        cwd=workdir,
    )
    executions = re.search(r"stat::number_of_executed_units:\s*(\d+)", ran.stderr)
    return {
        "function": function,
        "returncode": ran.returncode,
        "executions": int(executions[1]) if executions else 0,
        "output": ran.stderr[-2000:] if ran.returncode else "",
    }


def missing_tools() -> list[str]:
    return [t for t in ("gcc", "clang", "valgrind") if shutil.which(t) is None]


def _bad_urdfs(workdir: Path, progress) -> bool:
    """Every bad URDF of the table refused by the importer with its element and message."""
    from . import urdf

    workdir.mkdir(parents=True, exist_ok=True)
    path, rejected = workdir / "bad.urdf", 0
    for what, replaced, replacement, base, tip, element, message in BAD_URDF_FILES:
        path.write_bytes(bad_urdf_text(replaced, replacement))
        try:
            urdf.load(path, base, tip)
        except armfile.ArmFileError as exc:
            if f": {element}" in str(exc) and message in str(exc):
                rejected += 1
                continue
            progress(f"  bad URDF '{what}': unexpected message: {exc}")
        else:
            progress(f"  bad URDF '{what}': ACCEPTED")
    path.unlink()
    progress(
        f"URDF files: {len(BAD_URDF_FILES)} hostile or malformed files tried, {rejected} rejected with the "
        "expected message"
    )
    return rejected == len(BAD_URDF_FILES)


def report(arms: list[Path], fuzz_seconds: float, workdir: Path, progress=print) -> bool:
    """Everything `hybridgen robustness` prints; True when nothing failed."""
    ok = True
    rejected = 0
    for what, replaced, replacement, field, message in BAD_ARM_FILES:
        try:
            armfile.parse(bad_arm_text(replaced, replacement), "bad.yaml")
        except armfile.ArmFileError as exc:
            if exc.field == field and message in str(exc):
                rejected += 1
                continue
            progress(f"  bad arm file '{what}': unexpected message: {exc}")
        else:
            progress(f"  bad arm file '{what}': ACCEPTED")
        ok = False
    progress(
        f"arm files: {len(BAD_ARM_FILES)} malformed files tried, {rejected} rejected with the expected "
        "message"
    )
    ok &= _bad_urdfs(workdir, progress)
    workdir.mkdir(parents=True, exist_ok=True)
    for path in arms:
        arm = armfile.load(path)
        folder = codegen(path, workdir / "libraries" / arm.name)
        for mode in ("sanitizers", "valgrind"):
            r = run_checks(folder, arm, mode)
            reports = "" if r["reports"] is None else f", valgrind errors {r['reports']}"
            progress(
                f"{arm.name}: fault checks under {mode}: {r['calls']} calls, {r['failures']} failures "
                f"({r['nan_with_ok']} NaN with OK, {r['partial_output']} partial outputs, {r['outside']} "
                "writes "
                f"outside an output), exit {r['returncode']}{reports}"
            )
            ok &= r["returncode"] == 0 and r["failures"] == 0 and r["reports"] in (None, 0)
        total, crashes = 0, 0
        for f in _functions(read_manifest(folder), 2):  # the controller's: tests/test_controller.py
            r = run_fuzz(folder, f["name"], fuzz_seconds, workdir)
            total += r["executions"]
            crashes += r["returncode"] != 0
            progress(
                f"  fuzz {arm.name}_{f['name']}: {r['executions']} executions"
                + ("" if r["returncode"] == 0 else f", CRASH:\n{r['output']}")
            )
        progress(
            f"{arm.name}: fuzzing: {total} executions, {crashes} crashes (a crash is any sanitizer report, "
            "a non-finite output with status OK, a non-zero output with an error, or a write outside an "
            "output)"
        )
        ok &= crashes == 0
    return ok
