"""The facts of gen/kit/contract.py reach the library, the header and the Python side unchanged,
and the generated header documents every function as the manifest describes it.

The statuses a header's \\return line promises are checked against what the compiled library
returns when each status is provoked: NULL pointers, a NaN input, an unknown formulation, a
non-idempotent S, ORIGINAL at the two-link arm's stretched (singular) configuration, and
both iteration caps set to 0 (every iterative routine then stops at once)."""

import ctypes
import json
import re
import subprocess

import numpy as np
import pytest

from conftest import BUNDLED, ROOT, copy_sources
from hybridgen import HybridgenError, load
from hybridgen.kit import contract

NAME = "an_hollerbach_2r"
FOLDER = ROOT / "generated" / NAME
STATUS = {value: name for name, value, _ in contract.ERROR_CODES}


def test_manifest_carries_the_contract():
    for name in BUNDLED:
        spec = json.loads((ROOT / "generated" / name / "manifest.json").read_text())
        assert spec["formulations"] == [
            {"name": f.name, "value": f.value, "label": f.label, "meaning": f.meaning}
            for f in contract.FORMULATIONS
        ]
        assert [(e["name"], e["value"], e["meaning"]) for e in spec["error_codes"]] == contract.ERROR_CODES
        assert spec["numerics"] == contract.NUMERICS[spec["real"]]


@pytest.mark.parametrize("name", BUNDLED)
def test_header_macros_come_from_the_manifest(name):
    spec = json.loads((ROOT / "generated" / name / "manifest.json").read_text())
    header = (ROOT / "generated" / name / f"{name}.h").read_text()
    prefix = name.upper()
    for f in spec["formulations"]:
        assert re.search(rf"^#define {prefix}_{f['name']} {f['value']}$", header, re.M), f
    for e in spec["error_codes"]:
        assert re.search(rf"^#define {prefix}_{e['name']} \({e['value']}\)", header, re.M), e
    for macro in ("QR_ITERATIONS_PER_ROW", "SVD_MAX_SWEEPS"):
        assert re.search(
            rf"^#define {prefix}_{macro} {spec['numerics'][macro.lower()]}$", header, re.M
        ), macro


@pytest.mark.parametrize("name", BUNDLED)
def test_header_documents_every_argument(name):
    """Above each prototype, a block with the function's doc, one \\param per argument in C
    order with its direction, and \\return naming its statuses."""
    spec = json.loads((ROOT / "generated" / name / "manifest.json").read_text())
    header = (ROOT / "generated" / name / f"{name}.h").read_text()
    for f in spec["functions"]:
        block = re.search(rf"/\*\*\n((?: \*.*\n)+?) \*/\nint {name}_{f['name']}\(", header)
        assert block, f["name"]
        text = block[1]
        params = re.findall(r"\\param\[(in|out|in,out)\]\s+(\w+)", text)
        directions = {"in": "in", "out": "out", "inout": "in,out"}
        assert params == [(directions[a["dir"]], a["name"]) for a in f["args"]], f["name"]
        assert all(a["doc"] for a in f["args"]) and f["errors"][0] == "OK"
        returned = re.search(r"\\return ((?:.|\n)*)", text)[1]
        assert re.findall(rf"{name.upper()}_(\w+)", returned) == f["errors"], f["name"]


def test_the_library_accepts_exactly_the_formulations(compiled):
    _, lib = compiled(NAME)
    q, S, xe = np.array([0.3, 1.0]), np.eye(2), np.array([0.01, -0.02])
    for f in contract.FORMULATIONS:
        assert np.array_equal(lib.joint_error(q, S, xe, f.label), lib.joint_error(q, S, xe, f.value))
    for value in (-1, max(f.value for f in contract.FORMULATIONS) + 1):
        with pytest.raises(HybridgenError, match="ERR_BAD_FORMULATION"):
            lib.joint_error(q, S, xe, value)
    with pytest.raises(ValueError) as refused:
        lib.joint_error(q, S, xe, "minimum_norm")
    # the prefixes said as what they replace (pass 16 read "(HG_ or P_ for LF_ too)" as garbled)
    listed = ", ".join(repr(f.label) for f in contract.FORMULATIONS)
    names = ", ".join(f"{NAME.upper()}_{f.label.upper()}" for f in contract.FORMULATIONS)
    values = ", ".join(str(f.value) for f in contract.FORMULATIONS)
    assert str(refused.value) == (
        f"joint_error(): formulation must be one of {listed}, or the header's {names} (or with HG_ "
        f"or P_ in place of {NAME.upper()}_), in any case, or its value {values}; got 'minimum_norm'"
    )


def inputs(lib, q, S, formulation) -> dict:
    """A value for every input argument name of the API, at configuration q."""
    n = lib.nq
    return {
        "q": q,
        "qd": np.full(n, 0.1),
        "T_des": lib.fk(q + 0.05),
        "S": S,
        "xe": np.array([0.01, -0.02]),
        "f": np.ones(2),
        "f_des": np.zeros(2),
        "kp": np.full(n, 100.0),
        "kv": np.full(n, 10.0),
        "kf": np.ones(2),
        "tau": np.ones(n),
        "tau_in": np.full(n, 1e4),
        "q_rest": np.zeros(n),
        "kr": np.ones(n),
        "kn": np.ones(n),
        "Ke": 1e3 * np.eye(2),
        "formulation": formulation,
        "A": np.arange(16.0).reshape(4, 4) % 5 - 2,
        "period": 1e-3,
        "delay": 1,
    }


def statuses(lib, spec, q, S, formulation, nan=None, period=1e-3) -> set:
    """The statuses of one call of ``spec`` (batch functions: on two copies of q); the optional
    (keyword) inputs left at their default."""
    given = {**inputs(lib, q, S, formulation), "period": period}
    args = []
    for a in spec["args"]:
        if a["dir"] != "in" or a["kind"] == "size" or a.get("optional"):
            continue
        value = given[a["name"]]
        if a["name"] == "q" and "n" in a["shape"]:
            value = np.array([q, q])
        if a["name"] == nan:
            value = np.full(np.shape(value), np.nan)
        args.append(value)
    try:
        result = getattr(lib, spec["name"])(*args)
    except HybridgenError as error:
        return {error.name}
    batched = any(a["kind"] == "size" for a in spec["args"])
    return {STATUS[int(s)] for s in result[-1]} if batched else {"OK"}


def controller_provoked(lib) -> dict:
    """The controller's functions (a state struct, not the generic inputs): every status
    provoked, without the NULL calls. Step's ERR_BAD_FORMULATION and ERR_BAD_SELECTION need a
    configuration changed behind the controller's back (the fields are public)."""
    from hybridgen import Controller

    singular, regular = np.array([0.3, 0.0]), np.array([0.3, 1.0])
    names = (
        "controller_init",
        "controller_configure",
        "controller_reset",
        "controller_step",
        "controller_step_accel",
    )
    seen = {n: set() for n in names}
    good = {"S": np.eye(2), "kp": np.full(2, 100.0), "kv": np.full(2, 10.0), "kf": np.ones(2)}
    bad = [{}, {"kp": np.full(2, np.nan)}, {"formulation": 7}, {"S": np.diag([0.5, 1.0])}, {"period": 0.0}]

    def record(name, call):
        try:
            call()
            seen[name].add("OK")
        except HybridgenError as error:
            seen[name].add(error.name)

    for change in bad:
        record("controller_init", lambda: Controller(lib, **{**good, **change}))
        ctl = Controller(lib, **good)
        record("controller_configure", lambda: ctl.configure(**change))
    ctl = Controller(lib, **good)
    record("controller_reset", ctl.reset)
    record("controller_reset", lambda: lib.controller_reset(lib.structs["controller"]()))
    for f in contract.FORMULATIONS:
        for q in (regular, singular):
            ctl = Controller(lib, **good, formulation=f.value)
            given = inputs(lib, q, np.eye(2), f.value)
            step = (q, given["qd"], given["T_des"], given["f"], given["f_des"])
            record("controller_step", lambda: ctl.step(*step))
            record("controller_step", lambda: ctl.step(np.full(2, np.nan), *step[1:]))
            record("controller_step_accel", lambda: ctl.step(*step, xdd_des=np.ones(2)))
            record("controller_step_accel", lambda: ctl.step(*step, xdd_des=np.full(2, np.nan)))
    record("controller_step", lambda: lib.controller_step(lib.structs["controller"](), *step, np.zeros(2)))
    zeroed, (q, qd, T_des, f, f_des) = lib.structs["controller"](), step
    record(
        "controller_step_accel",
        lambda: lib.controller_step_accel(zeroed, q, qd, T_des, np.zeros(2), np.zeros(2), f, f_des),
    )
    for field, value in (("formulation", 7), ("S", [0.5, 0.0, 0.0, 1.0])):
        ctl = Controller(lib, **good)
        if field == "S":
            ctl.state.config.S[:] = value
        else:
            ctl.state.config.formulation = value
        record("controller_step", lambda: ctl.step(*step))
        record("controller_step_accel", lambda: ctl.step(*step, xdd_des=np.ones(2)))
    return seen


def provoked(lib) -> dict:
    """function -> every status provoked, as above (without the NULL calls)."""
    singular, regular = np.array([0.3, 0.0]), np.array([0.3, 1.0])
    seen = controller_provoked(lib)
    for spec in lib.manifest["functions"]:
        if spec["name"] in seen:
            continue
        got = seen.setdefault(spec["name"], set())
        names = [a["name"] for a in spec["args"] if a["dir"] == "in" and a["kind"] == "array"]
        for f in contract.FORMULATIONS:
            for q in (regular, singular):
                got |= statuses(lib, spec, q, np.eye(2), f.value)
            got |= statuses(lib, spec, regular, np.diag([0.5, 1.0]), f.value)
            got |= statuses(lib, spec, regular, np.eye(2), f.value, nan=names[0])
        got |= statuses(lib, spec, regular, np.eye(2), 7)
        if any(a["name"] == "period" for a in spec["args"]):
            got |= statuses(lib, spec, regular, np.eye(2), 0, period=-1.0)  # ERR_BAD_CONFIG
    return seen


def null_status(path, spec) -> str:
    """The status of a call of ``spec`` with every pointer NULL (and n = 1, formulation 0)."""
    symbol = getattr(ctypes.CDLL(str(path)), f"{NAME}_{spec['name']}")  # no argtypes: NULL passes
    args = [
        1 if a["kind"] == "size" else 0 if a["kind"] == "int" and a["dir"] == "in" else None
        for a in spec["args"]
    ]
    return STATUS[symbol(*args)]


def test_returned_statuses_are_the_documented_ones(compiled, tmp_path):
    """Every status provoked is in the function's documented list; with the caps at 0 the
    provoked set is the documented one, except the inertia's ERR_SINGULAR (a singular M needs
    a massless arm) for the functions that cannot otherwise reach it."""
    _, lib = compiled(NAME)
    copy_sources(FOLDER, tmp_path)
    prefix = NAME.upper()
    subprocess.run(
        [
            "gcc",
            "-std=c99",
            "-O2",
            "-fPIC",
            "-shared",
            f"-D{prefix}_SVD_MAX_SWEEPS=0",
            f"-D{prefix}_QR_ITERATIONS_PER_ROW=0",
            "-o",
            str(tmp_path / f"lib{NAME}.so"),
            str(tmp_path / f"{NAME}.c"),
            "-lm",
        ],
        check=True,
    )
    capped = load(tmp_path)
    normal, stopped = provoked(lib), provoked(capped)
    unreachable = {"forward_dynamics": {"ERR_SINGULAR"}}
    for spec in lib.manifest["functions"]:
        documented = set(spec["errors"])
        seen = normal[spec["name"]] | stopped[spec["name"]] | {null_status(tmp_path / f"lib{NAME}.so", spec)}
        assert seen <= documented, (spec["name"], seen - documented)
        assert seen == documented - unreachable.get(spec["name"], set()), (spec["name"], documented - seen)


def test_python_docstrings_carry_the_argument_docs(compiled):
    """The manifest's texts, wrapped; the formulation's entry explains each formulation instead
    of the header's pointer (tests/test_python_api.py)."""
    _, lib = compiled(NAME)
    for spec in lib.manifest["functions"]:
        doc = " ".join(getattr(lib, spec["name"]).__doc__.split())
        assert doc.startswith(spec["doc"])
        documented = [a for a in spec["args"] if a["kind"] != "size" and a["name"] != "formulation"]
        assert all(f"{a['name']}: {a['doc']}" in doc for a in documented), spec["name"]
