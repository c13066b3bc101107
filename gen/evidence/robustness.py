"""Bad input and faults: the table of malformed arm files, and the C fault checks (guarded
outputs, poisoned inputs) run under AddressSanitizer + UndefinedBehaviorSanitizer, under
valgrind memcheck, and as libFuzzer targets. `hybridgen robustness` reports all of it."""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

import numpy as np
import yaml

from ..arm import armfile
from ..base.resources import template_dir
from ..kit.codegen import codegen
from ..kit.emit import environment
from ..library.loader import read_manifest
from ..symbolic.printer import hex_literal
from . import verify

TEMPLATES = template_dir("robustness")
BAD_INPUTS = Path(str(files("hybridgen.evidence"))) / "bad_inputs"  # cases.yaml says what each is


@dataclass(frozen=True)
class BadInput:
    """One malformed input and what its refusal must say: ``named`` is the arm file's field or the
    URDF's element the message names ("" for the file as a whole), ``message`` a fragment of it.
    A URDF is read with ``base`` and ``tip``."""

    what: str
    data: bytes
    named: str
    message: str
    base: str | None = None
    tip: str | None = None


def _generated(kind: str) -> bytes:
    """The cases that are not files (cases.yaml's header says why)."""
    if kind == "invalid_utf8":
        return b"\xff\xfe"
    if kind == "empty":
        return b""
    if kind == "too_many_joints":
        joint = "  - {type: revolute, a: 0.1, alpha: 0, d: 0, theta: 0}\n"
        return (
            "name: probe\nconvention: standard\ngravity: [0, 0, 0]\ntask: [x]\njoints:\n" + joint * 13
        ).encode()
    raise ValueError(f"{BAD_INPUTS / 'cases.yaml'}: no generated case {kind!r}")


def _bad_inputs(table: str, folder: str) -> list[BadInput]:
    out = []
    for row in yaml.safe_load((BAD_INPUTS / "cases.yaml").read_text())[table]:
        data = (
            _generated(row["generated"])
            if "generated" in row
            else (BAD_INPUTS / folder / row["file"]).read_bytes()
        )
        named = row["field"] if "field" in row else row["element"]
        out.append(BadInput(row["what"], data, named, row["message"], row.get("base"), row.get("tip")))
    return out


BAD_ARM_FILES = _bad_inputs("arm_files", "arm")
BAD_URDF_FILES = _bad_inputs("urdf_files", "urdf")


def _size(shape, n: int) -> int:
    return int(np.prod([n if d == "n" else d for d in shape])) if shape else 1


# A valid value of each scalar input that is not the formulation (C literals).
_SCALARS = {"period": "(real)1e-3", "delay": "1", "tau_f": "(real)2e-3"}


def _functions(spec: dict, nb: int) -> list[dict]:
    """The manifest's functions with what the templates need per argument."""
    out = []
    for f in spec["functions"]:
        if any(a["kind"] == "struct" for a in f["args"]):
            continue  # the controller's functions (a state struct): tests/test_controller.py
        args, offset = [], 0
        for index, a in enumerate(f["args"]):
            a = dict(a, index=index, size=_size(a["shape"], nb))
            if a["dir"] == "in" and a["kind"] in ("scalar", "int") and a["name"] != "formulation":
                a["literal"] = _SCALARS[a["name"]]  # the sampled loop's period, delay, filter time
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
    from ..arm import urdf

    workdir.mkdir(parents=True, exist_ok=True)
    path, rejected = workdir / "bad.urdf", 0
    for case in BAD_URDF_FILES:
        path.write_bytes(case.data)
        try:
            urdf.load(path, case.base, case.tip)
        except armfile.ArmFileError as exc:
            if f": {case.named}" in str(exc) and case.message in str(exc):
                rejected += 1
                continue
            progress(f"  bad URDF '{case.what}': unexpected message: {exc}")
        else:
            progress(f"  bad URDF '{case.what}': ACCEPTED")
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
    for case in BAD_ARM_FILES:
        try:
            armfile.parse(case.data, "bad.yaml")
        except armfile.ArmFileError as exc:
            if exc.field == case.named and case.message in str(exc):
                rejected += 1
                continue
            progress(f"  bad arm file '{case.what}': unexpected message: {exc}")
        else:
            progress(f"  bad arm file '{case.what}': ACCEPTED")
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
