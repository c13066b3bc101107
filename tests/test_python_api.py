"""The Python face of a generated library (hybridgen.load, gen/library/loader.py) and of its
controller (hybridgen.Controller, gen/library/controller.py): issue 24 item 4.

- Every bound function's signature (inspect.signature, help) is the manifest's inputs in C
  order, the optional ones keyword-only; keywords work; a wrong keyword, a missing or an extra
  argument is Python's TypeError naming the function and the argument.
- Formulations by name in any case or by value; an unknown name lists the valid ones.
- A gain (contract.BROADCAST) given as one number equals the explicit vector, bit for bit.
- The batch forms take (n, NQ) configurations and equal the single calls row by row, bit for
  bit; a wrong shape is one ValueError naming the shape and the other form.
- Docstrings name every argument and output with its shape, explain every formulation, list
  the statuses from the manifest.
- Errors are one line, a TypeError or ValueError, with no ctypes exception chained.

Every comparison is of the IEEE bits, with no tolerance: the two sides call the same C function
with the same bits in every input, so any difference is a bug of the Python layer (a conversion,
a copy, a wrong argument order), not rounding. Expected names, shapes and texts are the
manifest's (the contract between generator and loader), never the loader's own tables.
"""

from __future__ import annotations

import ctypes
import inspect
import pydoc
import traceback

import numpy as np
import pytest

from conftest import sample_q
from hybridgen import Controller, HybridgenError, Library
from hybridgen.kit import contract

ARMS = ["an_hollerbach_2r", "panda"]


def bits(x) -> np.ndarray:
    x = np.ascontiguousarray(x)
    return x.view(np.uint64) if x.dtype == np.float64 else x


def same(a, b) -> bool:
    """Equal bits, output by output (a tuple of outputs or one)."""
    a, b = (a, b) if isinstance(a, tuple) else ((a,), (b,))
    return len(a) == len(b) and all(np.array_equal(bits(x), bits(y)) for x, y in zip(a, b))


def positional(spec) -> list[dict]:
    """The manifest's positional inputs: inputs in C order without the batch count, structs
    (the controller's state and configuration, passed in and written in place) included."""
    return [
        a
        for a in spec["args"]
        if ((a["dir"] == "in" and a["kind"] != "size") or a["kind"] == "struct") and not a.get("optional")
    ]


def keyword_only(spec) -> list[dict]:
    return [a for a in spec["args"] if a.get("optional")]


def values(arm, lib, rng) -> dict:
    """A value for every input name of the API, at a configuration within the joint limits.
    S keeps the first task row position-controlled and frees the second, so both parts act."""
    nq, nt = lib.nq, lib.nt
    q = sample_q(arm, rng)
    return {
        "q": q,
        "qd": np.full(nq, 0.1),
        "T_des": lib.fk(q + 0.05),
        "S": np.diag((np.arange(nt) % 2 == 0).astype(float)),
        "xe": np.full(nt, 0.01),
        "f": np.ones(nt),
        "f_des": np.zeros(nt),
        "kp": np.full(nq, 100.0),
        "kv": np.full(nq, 10.0),
        "kf": np.full(nt, 0.5),
        "kd": np.full(nt, 5.0),
        "ki": np.full(nt, 2.0),
        "tau_f": 0.003,
        "tau": np.ones(nq),
        "tau_in": np.full(nq, 1e4),
        "q_rest": np.zeros(nq),
        "kr": np.ones(nq),
        "kn": np.ones(nq),
        "Ke": 1e3 * np.eye(nt),
        "formulation": "min_norm",
        "A": np.arange(4.0 * nq * nq).reshape(2 * nq, 2 * nq) % 5 - 2,
        "period": 1e-3,
        "delay": 1,
    }


def functions(lib):
    """The manifest's functions a caller calls with arrays (the controller_* take its structs:
    hybridgen.Controller below)."""
    return [s for s in lib.manifest["functions"] if not any(a["kind"] == "struct" for a in s["args"])]


def with_q(given: dict, qs) -> dict:
    return {**given, "q": qs}


def entry(doc: str, name: str) -> str:
    """The text of one "  name: ..." entry of a docstring, its wrapped lines joined."""
    lines = doc.split("\n")
    start = next(i for i, line in enumerate(lines) if line.startswith(f"  {name}: "))
    end = next((i for i in range(start + 1, len(lines)) if not lines[i].startswith("    ")), len(lines))
    return " ".join(" ".join(lines[start:end]).split())


@pytest.mark.parametrize("name", ARMS)
def test_signatures_are_the_manifests(compiled, name):
    _, lib = compiled(name)
    for spec in lib.manifest["functions"]:
        function = getattr(lib, spec["name"])
        parameters = inspect.signature(function).parameters
        expected = [a["name"] for a in positional(spec)] + [a["name"] for a in keyword_only(spec)]
        assert list(parameters) == expected, spec["name"]
        kinds = [p.kind for p in parameters.values()]
        assert kinds == [inspect.Parameter.POSITIONAL_OR_KEYWORD] * len(positional(spec)) + [
            inspect.Parameter.KEYWORD_ONLY
        ] * len(keyword_only(spec)), spec["name"]
        assert function.__name__ == spec["name"]
        # help() shows the signature, not (*values)
        text = pydoc.render_doc(function, renderer=pydoc.plaintext)
        assert f"{spec['name']}({', '.join(expected[: len(positional(spec))])}" in text, spec["name"]
        assert "*values" not in text


@pytest.mark.parametrize("name", ARMS)
def test_keywords_equal_positions(compiled, name):
    arm, lib = compiled(name)
    given = values(arm, lib, np.random.default_rng(1))
    for spec in functions(lib):
        names = [a["name"] for a in positional(spec)]
        extra = {a["name"]: given[a["name"]] for a in keyword_only(spec)}
        batch = any(a["kind"] == "size" for a in spec["args"])
        inputs = with_q(given, np.stack([given["q"], given["q"] + 0.1])) if batch else given
        by_position = getattr(lib, spec["name"])(*(inputs[n] for n in names), **extra)
        by_keyword = getattr(lib, spec["name"])(**{n: inputs[n] for n in reversed(names)}, **extra)
        assert same(by_position, by_keyword), spec["name"]
        half = len(names) // 2  # the first half by position, the rest by keyword
        first, rest = names[:half], names[half:]
        mixed = getattr(lib, spec["name"])(
            *(inputs[n] for n in first), **{n: inputs[n] for n in rest}, **extra
        )
        assert same(by_position, mixed), spec["name"]


def one_line_error(kind, call):
    """The exception of ``call``: exactly ``kind``, one line, and no other exception (a ctypes
    ArgumentError, numpy's conversion error) shown with it."""
    with pytest.raises(Exception) as info:
        call()
    assert type(info.value) is kind, (type(info.value), info.value)
    text = str(info.value)
    assert "\n" not in text and text
    shown = "".join(traceback.format_exception(info.value))
    assert "During handling" not in shown and "direct cause" not in shown and "ArgumentError" not in shown
    return text


def test_wrong_arguments_are_pythons_type_errors(compiled):
    arm, lib = compiled("panda")
    v = values(arm, lib, np.random.default_rng(2))
    order = ["q", "qd", "T_des", "S", "f", "f_des", "kp", "kv", "kf", "formulation"]
    args = [v[n] for n in order]
    text = one_line_error(TypeError, lambda: lib.hybrid_step(*args[:-1], formulaton="min_norm"))
    assert text.startswith("hybrid_step() got an unexpected keyword argument 'formulaton'")
    # the unknown keyword is named even when a required argument is missing too (as a def does)
    text = one_line_error(TypeError, lambda: lib.hybrid_step(*args[:-2], kff=1, formulation=1))
    assert text.startswith("hybrid_step() got an unexpected keyword argument 'kff'")
    text = one_line_error(TypeError, lambda: lib.hybrid_step(*args[:-1]))
    assert text.startswith("hybrid_step() missing a required argument: 'formulation'")
    text = one_line_error(TypeError, lambda: lib.hybrid_step(*args, 0))
    assert text.startswith("hybrid_step() too many positional arguments")
    text = one_line_error(TypeError, lambda: lib.hybrid_step(*args, q=v["q"]))
    assert text.startswith("hybrid_step() multiple values for argument 'q'")
    # the optional inputs of poles_sampled are keyword-only
    sampled = [v[n] for n in ["q", "S", "kp", "kv", "kf", "Ke", "formulation", "period", "delay"]]
    one_line_error(TypeError, lambda: lib.poles_sampled(*sampled, v["kd"]))
    # values that are not numbers, arrays of another shape: the function and the argument named
    text = one_line_error(TypeError, lambda: lib.fk("zero"))
    assert text.startswith("fk(): q must be a number or an array of numbers")
    text = one_line_error(TypeError, lambda: lib.fk(None))
    assert text.startswith("fk(): q must be")
    # a string is refused even where numpy would read it as a number ("400" -> 400.0)
    text = one_line_error(TypeError, lambda: lib.hybrid_step(**{**dict(zip(order, args)), "kp": "400"}))
    assert text.startswith("hybrid_step(): kp must be a number or an array of numbers")
    one_line_error(TypeError, lambda: lib.fk(["0"] * 7))
    text = one_line_error(ValueError, lambda: lib.fk(np.zeros(3)))
    assert text == "fk(): q must have shape (7,), got (3,)"
    text = one_line_error(TypeError, lambda: lib.poles_sampled(*sampled[:-1], "1"))
    assert text.startswith("poles_sampled(): delay must be an integer")
    one_line_error(ValueError, lambda: lib.poles_sampled(*sampled[:-1], 0.5))
    one_line_error(TypeError, lambda: lib.controller_reset(np.zeros(3)))


def test_formulations_by_name_in_any_case(compiled):
    arm, lib = compiled("panda")
    v = values(arm, lib, np.random.default_rng(3))
    for f in lib.manifest["formulations"]:
        spellings = [
            f["label"],
            f["name"],
            f["label"].upper(),
            f["label"].title(),
            # the header's names: <NAME>_ in panda.h, HG_ in hybridgen_arm.h, P_ in the docs
            f"{lib.name.upper()}_{f['name']}",
            f"hg_{f['name'].lower()}",
            f"P_{f['name']}",
            f["value"],
            np.int32(f["value"]),
        ]
        for spec in functions(lib):
            names = [a["name"] for a in positional(spec)]
            if "formulation" not in names:
                continue
            batch = any(a["kind"] == "size" for a in spec["args"])
            inputs = with_q(v, v["q"][None]) if batch else v
            call = {n: inputs[n] for n in names}
            results = []
            for spelling in spellings:
                try:
                    results.append(getattr(lib, spec["name"])(**{**call, "formulation": spelling}))
                except HybridgenError as exc:  # then the same status for every spelling
                    results.append(exc.code)
            for r in results[1:]:
                assert same(r, results[0]) if not isinstance(r, int) else r == results[0], (spec["name"], f)
    # DAMPED is accepted wherever the C takes a formulation: every one of them takes all three
    # (the C checks 0 <= formulation < FORMULATIONS); MIN_NORM and DAMPED differ near a singularity
    # only, so accepted means a status of OK here.
    for spec in functions(lib):
        names = [a["name"] for a in positional(spec)]
        if "formulation" in names and not any(a["kind"] == "size" for a in spec["args"]):
            getattr(lib, spec["name"])(**{**{n: v[n] for n in names}, "formulation": "DAMPED"})
    text = one_line_error(ValueError, lambda: lib.joint_error(v["q"], v["S"], v["xe"], "minimum_norm"))
    assert "'minimum_norm'" in text
    for f in lib.manifest["formulations"]:
        assert repr(f["label"]) in text and str(f["value"]) in text and f"PANDA_{f['name']}" in text


@pytest.mark.parametrize("name", ARMS)
def test_one_number_for_a_gain_equals_the_vector(compiled, name):
    """Every argument in contract.BROADCAST, in every function that takes it: 37.5 (exact in
    binary) and [37.5] against np.full; every other argument refuses one number."""
    arm, lib = compiled(name)
    v = values(arm, lib, np.random.default_rng(4))
    tried = set()
    for spec in functions(lib):
        args = positional(spec) + keyword_only(spec)
        batch = any(a["kind"] == "size" for a in spec["args"])
        inputs = with_q(v, np.stack([v["q"], v["q"] + 0.2])) if batch else v
        call = {a["name"]: inputs[a["name"]] for a in args}
        for a in args:
            if a["name"] in contract.BROADCAST:
                assert a["kind"] == "array" and len(a["shape"]) == 1, (spec["name"], a["name"])
                vector = getattr(lib, spec["name"])(**{**call, a["name"]: np.full(a["shape"], 37.5)})
                for one in (37.5, [37.5], np.float32(37.5)):
                    got = getattr(lib, spec["name"])(**{**call, a["name"]: one})
                    assert same(got, vector), (spec["name"], a["name"], one)
                tried.add(a["name"])
            elif a["kind"] == "array" and a["shape"] != [1]:
                with pytest.raises(ValueError, match=rf"{a['name']} must have shape"):
                    getattr(lib, spec["name"])(**{**call, a["name"]: 1.0})
    # the gains of the functions; z_max and dtau_max are the controller's (test below)
    assert tried == set(contract.BROADCAST) - {"z_max", "dtau_max"}


@pytest.mark.parametrize("name", ARMS)
def test_batch_equals_single_calls(compiled, name):
    arm, lib = compiled(name)
    rng = np.random.default_rng(5)
    v = values(arm, lib, rng)
    qs = sample_q(arm, rng, 4)
    batches = [s for s in functions(lib) if any(a["kind"] == "size" for a in s["args"])]
    assert {s["name"] for s in batches} == {
        "poles_batch",
        "sufficient_condition_batch",
        "poles_sampled_batch",
    }
    for spec in batches:
        single = getattr(lib, spec["name"].removesuffix("_batch"))
        batch = getattr(lib, spec["name"])
        names = [a["name"] for a in positional(spec)]
        extra = {a["name"]: v[a["name"]] for a in keyword_only(spec)}
        rest = {n: v[n] for n in names if n != "q"}
        out = batch(qs, **rest, **extra)
        assert np.all(out[-1] == 0), spec["name"]  # status: every configuration computed
        for i, q in enumerate(qs):
            assert same(tuple(o[i] for o in out[:-1]), single(q, **rest, **extra)), (spec["name"], i)
        assert same(batch(qs.tolist(), **rest, **extra), out)  # nested lists are configurations too
        empty = batch(np.zeros((0, lib.nq)), **rest, **extra)
        assert all(o.shape[0] == 0 for o in empty)
        text = one_line_error(ValueError, lambda: batch(qs[0], **rest, **extra))
        assert text == (
            f"{spec['name']}(): q must have shape (n, {lib.nq}), one configuration per row, got "
            f"({lib.nq},) (one configuration: call {single.__name__})"
        )
        one_line_error(ValueError, lambda: batch(qs[:, :-1], **rest, **extra))
        text = one_line_error(ValueError, lambda: single(qs, **rest, **extra))
        assert f"call {spec['name']}" in text
    # a function without a batch form, given several configurations, says it has none (pass 14)
    text = one_line_error(ValueError, lambda: lib.fk(qs))
    assert text == (
        f"fk(): q must have shape ({lib.nq},) (several, one per row? this function takes one and has no "
        f"batch form: call it per row), got (4, {lib.nq})"
    )


@pytest.mark.parametrize("name", ARMS)
def test_docstrings_stand_alone(compiled, name):
    _, lib = compiled(name)
    meanings = {e["name"]: e["meaning"] for e in lib.manifest["error_codes"]}
    for spec in lib.manifest["functions"]:
        doc = getattr(lib, spec["name"]).__doc__
        flat = " ".join(doc.split())  # the docstring wraps lines
        assert flat.startswith(" ".join(spec["doc"].split())), spec["name"]
        for a in spec["args"]:
            if a["kind"] == "size" or a["name"] == "formulation":
                continue
            text = entry(doc, a["name"])
            assert text.startswith(f"{a['name']}: {' '.join(a['doc'].split())}"), (spec["name"], a["name"])
            if a["kind"] in ("array", "int") and a["shape"]:
                shape = "(" + ", ".join(map(str, a["shape"])) + ("," if len(a["shape"]) == 1 else "") + ")"
                assert shape in text, (spec["name"], a["name"], shape)
            if a["name"] in contract.BROADCAST:
                assert f"or one number for all {a['shape'][0]}" in text, (spec["name"], a["name"])
        if any(a["name"] == "formulation" for a in spec["args"]):
            assert '(see "Formulations")' not in doc
            for f in lib.manifest["formulations"]:
                assert f"{f['label']!r} or {f['value']}: {' '.join(f['meaning'].split())}" in flat
        assert "Returns:" in doc and "Raises:" in doc
        for e in spec["errors"]:
            if e not in ("OK", "ERR_NULL"):  # ERR_NULL: the loader never passes a NULL
                assert f"{e} (" in doc and " ".join(meanings[e].split()) in flat, (spec["name"], e)


def controller_settings(lib) -> dict:
    nq, nt = lib.nq, lib.nt
    return dict(
        S=np.diag((np.arange(nt) % 2 == 0).astype(float)),
        kp=np.full(nq, 400.0),
        kv=np.full(nq, 40.0),
        kf=np.full(nt, 0.5),
        formulation="damped",
        period=1e-3,
        kd=np.full(nt, 5.0),
        ki=np.full(nt, 2.0),
        z_max=np.full(nt, 0.25),
        tau_f=0.004,
        dtau_max=np.full(nq, 2000.0),
        saturate=True,
    )


@pytest.mark.parametrize("name", ARMS)
def test_controller_signature_keywords_and_one_number(compiled, name):
    arm, lib = compiled(name)
    fields = [
        f["name"] for s in lib.manifest["structs"] if s["name"] == "controller_config" for f in s["fields"]
    ]
    settings = controller_settings(lib)
    assert set(fields) == set(settings)
    assert list(inspect.signature(Controller).parameters) == ["lib", *settings]
    configure = inspect.signature(Controller.configure).parameters
    assert list(configure)[1:] == list(settings)
    assert all(p.kind is inspect.Parameter.KEYWORD_ONLY for p in list(configure.values())[1:])

    rng = np.random.default_rng(6)
    q = sample_q(arm, rng)
    T_des = lib.fk(q + 0.05)
    ticks = [(q + 0.01 * k, np.full(lib.nq, 0.1), rng.normal(size=lib.nt)) for k in range(4)]

    def run(ctl):
        return [ctl.step(qk, qd, T_des, f, np.zeros(lib.nt)) for qk, qd, f in ticks]

    explicit = Controller(lib, **settings)
    positional_call = Controller(lib, *settings.values())
    ones = {k: (float(v[0]) if k in contract.BROADCAST else v) for k, v in settings.items()}
    one_number = Controller(lib, **{**ones, "formulation": "DAMPED"})
    assert all(
        k in contract.BROADCAST
        for k in settings
        if k not in ("S", "formulation", "period", "tau_f", "saturate")
    )
    assert bytes(one_number.state.config) == bytes(explicit.state.config)
    reference = run(explicit)
    assert all(same(a, b) for a, b in zip(run(positional_call), reference))
    assert all(same(a, b) for a, b in zip(run(one_number), reference))

    # configure by keyword, one number too, equals a controller configured so from the start
    changed = Controller(lib, **settings)
    changed.configure(kp=250.0, S=np.eye(lib.nt))
    fresh = Controller(lib, **{**settings, "kp": np.full(lib.nq, 250.0), "S": np.eye(lib.nt)})
    assert bytes(changed.state.config) == bytes(fresh.state.config)
    text = one_line_error(TypeError, lambda: changed.configure(kx=1.0))
    assert text.startswith("configure() got an unexpected keyword argument 'kx'")
    text = one_line_error(ValueError, lambda: Controller(lib, **{**settings, "kv": np.ones(lib.nq + 1)}))
    assert text.startswith(f"Controller(): kv must have shape ({lib.nq},)")
    text = one_line_error(ValueError, lambda: Controller(lib, **{**settings, "formulation": "dls"}))
    assert all(repr(label) in text for label in contract.LABELS)
    one_line_error(TypeError, lambda: Controller(lib, **{**settings, "period": "1 ms"}))
    one_line_error(TypeError, lambda: Controller(None, **settings))
    one_line_error(TypeError, lambda: Controller(lib, **settings).step(q, q, T_des, np.zeros(lib.nt)))
    for xdd_des, call in ((None, "controller_step"), (np.zeros(lib.nt), "controller_step_accel")):
        text = one_line_error(  # the method the user called, then the C function
            ValueError,
            lambda: Controller(lib, **settings).step(
                q, q, T_des, np.zeros(lib.nt + 1), np.zeros(lib.nt), xdd_des=xdd_des
            ),
        )
        assert (
            text
            == f"Controller.step(): f must have shape ({lib.nt},), got ({lib.nt + 1},) (C: {lib.name}_{call})"
        )
    with pytest.raises(HybridgenError, match="ERR_BAD_CONFIG"):  # the C refuses it, one line
        Controller(lib, **{**settings, "kp": -1.0})


@pytest.mark.parametrize("name", ARMS)
def test_controller_docstring_names_every_setting(compiled, name):
    _, lib = compiled(name)
    doc = Controller.__doc__
    flat = " ".join(doc.split())
    config = next(s for s in lib.manifest["structs"] if s["name"] == "controller_config")
    for field in config["fields"]:
        text = entry(doc, field["name"])  # there is one
        if field["name"] in contract.BROADCAST:
            assert "one number for all" in text, field["name"]
    for f in contract.FORMULATIONS:
        assert f"{f.label!r} or {f.value}: {f.meaning}" in flat
    step = " ".join(Controller.step.__doc__.split())
    spec = next(s for s in lib.manifest["functions"] if s["name"] == "controller_step")
    for a in spec["args"]:
        if a["kind"] != "struct":
            assert f" {a['name']}: " in step, a["name"]


def test_struct_arguments_are_checked(compiled):
    _, lib = compiled("an_hollerbach_2r")
    state = lib.structs["controller"]()
    text = one_line_error(TypeError, lambda: lib.controller_init(state, ctypes.c_int(0)))
    assert text.startswith("controller_init(): config must be a an_hollerbach_2r_controller_config")


def test_a_library_shows_its_arm_folder_joints_and_task(compiled):
    """repr(lib), what a session prints for ``lib``: the arm, where it was loaded from, q's joints
    in order and the task rows, as the arm file gives them (not an object address)."""
    arm, lib = compiled("planar_3r")
    text = repr(lib)
    assert text.startswith(f"<hybridgen.Library '{arm.name}' from '{lib.folder}' (double): ")
    assert f"q = [{', '.join(arm.joint_names)}], task rows {', '.join(arm.task)}>" in text


def test_a_controller_shows_its_arm_formulation_period_and_rows(compiled):
    """Pass 17: repr(Controller) was the object's address. It names the arm, the formulation as
    given (any case), the period and the position-controlled rows, and follows configure()."""
    arm, lib = compiled("planar_3r")
    S = np.diag([1.0] + [0.0] * (lib.nt - 2) + [1.0])
    ctl = Controller(lib, S, 100.0, 10.0, formulation="Original", period=2e-3)
    rows = f"{arm.task[0]} {arm.task[-1]}"
    expected = f"<hybridgen.Controller of '{arm.name}': original, period 0.002 s, position-controlled rows: "
    assert repr(ctl) == expected + rows + ">"
    ctl.configure(S=np.zeros((lib.nt, lib.nt)))
    assert repr(ctl).endswith("position-controlled rows: none>")


def test_help_of_a_library_lists_its_functions(compiled):
    """Pass 11: help(lib) showed the Library class (__init__, error_name) and none of the
    generated functions, which only dir(lib) listed. Every function of the manifest now appears
    in help(lib) with its parameters, as the C declares them, and its docstring."""
    arm, lib = compiled("planar_3r")
    text = pydoc.render_doc(lib, renderer=pydoc.plaintext)
    assert text.splitlines()[2] == "class Library_planar_3r(Library)", text[:300]
    for spec in lib.manifest["functions"]:
        fn = getattr(lib, spec["name"])
        assert (
            f" |  {spec['name']}{inspect.signature(fn)}\n |      {fn.__doc__.splitlines()[0]}" in text
        ), spec["name"]
    assert isinstance(lib, Library) and repr(lib).startswith("<hybridgen.Library 'planar_3r'")


def test_load_of_a_file_says_what_to_run(tmp_path):
    """load takes a generated folder; given an arm file or a URDF it says the codegen to run."""
    from hybridgen import NotAKitError, load

    for name, options in (("arm.yaml", ""), ("robot.urdf", " --base LINK --tip LINK")):
        path = tmp_path / name
        path.write_text("x")
        text = one_line_error(NotAKitError, lambda path=path: load(path))
        assert text.endswith(f"run `hybridgen codegen {path}{options} --out DIR`, then load DIR"), text


def test_a_mujoco_model_is_named_as_one_by_load_and_codegen(tmp_path):
    """Pass 10: load of `hybridgen mjcf`'s model said `run hybridgen codegen model.xml --base LINK
    --tip LINK`, which codegen then refused as not a URDF (and as bad YAML when named .mjcf).
    Both now say it is a MuJoCo model and name the file it was made from, as its provenance
    comment gives it; a model without one gets the same words without the name."""
    from hybridgen import NotAKitError, load
    from hybridgen.analysis import mjcf
    from hybridgen.arm import armfile
    from hybridgen.base import outdir
    from hybridgen.base.resources import bundled_arm
    from hybridgen.kit.codegen import load_arm

    arm = armfile.load(bundled_arm("planar_3r"))
    made = outdir.stamped(mjcf.model_xml(arm), outdir.MJCF_STAMP)
    for name, text, origin in (
        ("model.xml", made, "; hybridgen mjcf made it from planar_3r.yaml"),
        ("model.mjcf", made, "; hybridgen mjcf made it from planar_3r.yaml"),
        ("bare.xml", '<?xml version="1.0"?>\n<!-- mine -->\n<mujoco model="m"/>\n', ""),
    ):
        path = tmp_path / name
        path.write_text(text)
        said = one_line_error(NotAKitError, lambda path=path: load(path))
        assert f"{path} is a MuJoCo model (MJCF), and load wants a generated folder" in said, said
        assert (
            (origin + ": run `hybridgen codegen` on that") in said if origin else "it was made from" in said
        )
        refused = one_line_error(armfile.ArmFileError, lambda path=path: load_arm(path))
        assert refused == f"{path}: <mujoco>: a MuJoCo model (MJCF), not an arm file or a URDF, which is " + (
            f"what hybridgen reads{origin}" + (": give that instead" if origin else "")
        ), refused


def test_negative_gains_refused_where_the_c_does_not_check_them(compiled):
    """hybrid_step and hold take bare gains the C does not sign-check: Python refuses a negative
    one, naming it (controller_init refuses the same as ERR_BAD_CONFIG); an analysis does not."""
    arm, lib = compiled("an_hollerbach_2r")
    v = values(arm, lib, np.random.default_rng(5))
    step = [v[n] for n in ("q", "qd", "T_des", "S", "f", "f_des", "kp", "kv", "kf")]
    text = one_line_error(ValueError, lambda: lib.hybrid_step(*step[:6], [100, -1], *step[7:], "min_norm"))
    assert text.startswith("hybrid_step(): kp[1] must be >= 0, got -1 (a negative gain pushes"), text
    text = one_line_error(ValueError, lambda: lib.hybrid_step(*step[:8], -0.5, "min_norm"))
    assert text.startswith("hybrid_step(): kf must be >= 0, got -0.5"), text
    text = one_line_error(ValueError, lambda: lib.hold(v["q"], v["qd"], -10))
    assert text.startswith("hold(): kv must be >= 0, got -10"), text
    assert lib.hybrid_step(*step, "min_norm").shape == (lib.nq,)  # zero and positive gains pass
    lib.closed_loop(v["q"], v["S"], -v["kp"], v["kv"], "min_norm")  # an analysis: any gain


def test_bad_config_names_the_setting(compiled):
    """ERR_BAD_CONFIG says which setting is out of range (the header's rules: period > 0, delay 0
    or 1, gains >= 0, z_max > 0 where ki > 0), for poles_sampled and the controller."""
    arm, lib = compiled("an_hollerbach_2r")
    v = values(arm, lib, np.random.default_rng(6))
    sampled = {n: v[n] for n in ("q", "S", "kp", "kv", "kf", "Ke", "formulation", "period", "delay")}
    for change, said in (
        ({"period": -1}, "period must be > 0, got -1"),
        ({"delay": 2}, "delay must be 0 or 1, got 2"),
        ({"kd": [5, -1]}, "kd[1] must be >= 0, got -1"),
        ({"tau_f": -0.1}, "tau_f must be >= 0, got -0.1"),
    ):
        with pytest.raises(HybridgenError) as info:
            lib.poles_sampled(**{**sampled, **change})
        assert info.value.name == "ERR_BAD_CONFIG" and str(info.value).endswith(said), str(info.value)
    S, kp, kv = v["S"], v["kp"], v["kv"]
    for change, said in (
        ({"period": -1}, "period must be > 0, got -1"),
        ({"kv": [10, -2]}, "kv[1] must be >= 0, got -2"),
        ({"ki": 2.0}, "z_max[0] must be > 0 where ki[0] > 0 (the integral's clamp), got 0"),
    ):
        with pytest.raises(HybridgenError) as info:
            Controller(lib, **{"S": S, "kp": kp, "kv": kv, **change})
        assert (
            str(info.value) == f"controller_init: ERR_BAD_CONFIG (-7): the controller's configuration: {said}"
        )
