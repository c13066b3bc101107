"""Stage 6: a generated folder -> Python callables returning numpy arrays (ctypes).

Every symbol's ``argtypes``/``restype`` are declared from ``manifest.json``, so
a library that does not match its manifest fails loudly, and every array is
checked for shape before the call. Each function has the C inputs as its parameters
(``inspect.signature``), by position or keyword, and a docstring rendered from the manifest.

    lib = hybridgen.load("generated/panda")
    J = lib.jacobian(q)
    theta_es = lib.joint_error(q, S, xe, "min_norm")
    tau = lib.hybrid_step(q, qd, T_des, S, f, f_des, kp=400, kv=40, kf=0.5, formulation="DAMPED")
"""

from __future__ import annotations

import ctypes
import inspect
import json
import textwrap
from pathlib import Path

import numpy as np

from ..kit.build import default_folder, library_path
from ..kit.contract import BROADCAST


def read_manifest(folder: str | Path) -> dict:
    """The manifest.json of a generated folder."""
    return json.loads((Path(folder) / "manifest.json").read_text())


class HybridgenError(RuntimeError):
    """A generated C function returned an error status; ``detail``, where the loader can tell,
    says which input (ERR_BAD_CONFIG: the setting out of range)."""

    def __init__(self, function: str, code: int, name: str, meaning: str, detail: str | None = None):
        self.function, self.code, self.name, self.meaning = function, code, name, meaning
        self.detail = detail
        super().__init__(f"{function}: {name} ({code}): " + (detail or meaning))


# The gains of the real-time functions that take them bare, without a configuration to check:
# the C does not test their sign (its real-time path, and the statuses its header documents), so
# Python refuses a negative one, as controller_init does in C (ERR_BAD_CONFIG). The analyses
# (closed_loop, poles, ...) take any gain: where a negative one destabilises is a fair question.
SIGNED_GAINS = {"hybrid_step": ("kp", "kv", "kf"), "hold": ("kv",)}

# The settings ERR_BAD_CONFIG is about, in the order the C checks them (controller.c's
# check_config, sampled.c's poles_sampled): the first one out of range is the one named.
_SETTINGS = (
    ("period", lambda v: v > 0, "> 0"),
    ("delay", lambda v: v in (0, 1), "0 or 1"),
    ("tau_f", lambda v: v >= 0, ">= 0"),
    ("saturate", lambda v: v in (0, 1), "0 or 1"),
    *((gain, lambda v: v >= 0, ">= 0") for gain in ("kp", "kv", "kf", "kd", "ki", "z_max", "dtau_max")),
)
# The settings poles_sampled checks (sampled.c); the controller's configuration: all of them.
_SAMPLED_SETTINGS = ("period", "delay", "tau_f", "kd", "ki")


def bad_setting(values: dict, names=None) -> str | None:
    """The first setting of ``values`` (name -> number or array) out of range, as "period must be
    > 0, got -1" (an array entry by index: "kp[2] must be >= 0, got -1"), or None; ``names``:
    only those settings."""
    for name, valid, rule in _SETTINGS:
        if name not in values or (names is not None and name not in names):
            continue
        entries = np.atleast_1d(np.asarray(values[name], dtype=float))
        for i, v in enumerate(entries):
            if not valid(v):
                where = f"{name}[{i}]" if np.ndim(values[name]) else name
                return f"{where} must be {rule}, got {v:g}"
    if "ki" in values and "z_max" in values and (names is None or "z_max" in names):
        for i, (ki, z_max) in enumerate(zip(np.ravel(values["ki"]), np.ravel(values["z_max"]))):
            if ki > 0 and not z_max > 0:
                return f"z_max[{i}] must be > 0 where ki[{i}] > 0 (the integral's clamp), got {z_max:g}"
    return None


class Library:
    """The functions of one generated library, named as in the C API without the prefix.

    Each is a Python function with the C function's inputs as parameters (``inspect.signature``,
    ``help``) that returns its outputs as numpy arrays; its docstring, rendered from the
    manifest, says what it computes, each argument's shape, units and frame, what it returns
    and what it raises.
    """

    def __init__(self, folder: str | Path, library: str | Path | None = None):
        folder = Path(folder)
        self.manifest = read_manifest(folder)
        if "formulations" not in self.manifest:
            raise ValueError(
                f"{folder / 'manifest.json'} lists no formulations: it was written by an older "
                "hybridgen; run codegen again"
            )
        self.name = self.manifest["name"]
        self.folder = folder
        self.nq, self.nt = self.manifest["nq"], self.manifest["nt"]
        self.dtype = np.dtype(np.float64 if self.manifest["real"] == "double" else np.float32)
        path = Path(library) if library is not None else library_path(folder, self.name)
        if not path.exists():
            raise NotAKitError(self._missing_library(path, library is None))
        self._dll = ctypes.CDLL(str(path.resolve()))
        self._errors = {e["value"]: e for e in self.manifest["error_codes"]}
        # The formulations this library accepts, by label ("min_norm") -> C value, from its manifest.
        self.formulations = {f["label"]: f["value"] for f in self.manifest["formulations"]}
        # The same, by any spelling a caller may use, in any case: the label, the C name, and the
        # header's full names (PANDA_DAMPED in <name>.h; HG_, hybridgen_arm.h's prefix; P_DAMPED as
        # the docs write any arm's).
        self._formulation_names = {
            spelling.casefold(): f["value"]
            for f in self.manifest["formulations"]
            for spelling in (f["label"], f["name"], *(f"{p}_{f['name']}" for p in self._prefixes()))
        }
        # The public structs (the controller's configuration and state) as ctypes Structures.
        self.structs: dict[str, type[ctypes.Structure]] = {}
        for spec in self.manifest.get("structs", []):
            self.structs[spec["name"]] = self._struct(spec)
        names = {spec["name"] for spec in self.manifest["functions"]}
        for spec in self.manifest["functions"]:
            batch = spec["name"] + "_batch"  # the batch form, where the C has one
            setattr(self, spec["name"], self._bind(spec, batch if batch in names else None))
        # help(lib) documents type(lib), which knew none of them: a class of this library's own,
        # whose static methods are the bound functions, lists each with its signature and doc
        self.__class__ = type(
            f"Library_{self.name}",
            (Library,),
            {
                "__doc__": f"The generated library of {self.name} ({self.manifest['real']}), from "
                f"{folder}.\n\n{inspect.cleandoc(Library.__doc__)}",
                "__module__": Library.__module__,
                **{
                    spec["name"]: staticmethod(getattr(self, spec["name"]))
                    for spec in self.manifest["functions"]
                },
            },
        )

    def _missing_library(self, path: Path, default: bool) -> str:
        """Why a folder without its shared library cannot be loaded, and the command that makes
        it: the manifest's codegen (a pip user has no Makefile; `make codegen` was all it said)."""
        if not default:
            return f"hybridgen.load({str(self.folder)!r}): library {path} does not exist"
        command = self.manifest.get("source", {}).get("command") or "hybridgen codegen ARM"
        return (
            f"hybridgen.load({str(self.folder)!r}): {path} does not exist (the folder has the C sources, "
            f"not the shared library codegen compiles): run `{command} --out {self.folder}`"
        )

    def _prefixes(self) -> tuple[str, ...]:
        """The prefixes of the header's constants: <NAME>_ (<name>.h), HG_ (hybridgen_arm.h), and
        P_, the docs' name for any arm's."""
        return self.name.upper(), "HG", "P"

    def _struct(self, spec: dict) -> type[ctypes.Structure]:
        """The ctypes Structure of a manifest struct; its size and alignment must be the
        manifest's (what the header states and the C library checks at compile time)."""
        scalar = ctypes.c_double if self.dtype == np.float64 else ctypes.c_float
        fields = []
        for f in spec["fields"]:
            if f["kind"] == "struct":
                fields.append((f["name"], self.structs[f["type"]]))
            else:
                ctype = ctypes.c_int if f["kind"] == "int" else scalar
                count = int(np.prod(f["shape"])) if f["shape"] else 0
                fields.append((f["name"], ctype * count if count else ctype))
        cls = type(f"{self.name}_{spec['name']}", (ctypes.Structure,), {"_fields_": fields})
        if ctypes.sizeof(cls) != spec["size"] or ctypes.alignment(cls) != spec["align"]:
            raise ValueError(
                f"{spec['name']}: {ctypes.sizeof(cls)} bytes aligned to {ctypes.alignment(cls)} here, "
                f"the manifest states {spec['size']} aligned to {spec['align']}"
            )
        return cls

    def __repr__(self) -> str:
        """What a session shows for ``lib``: the arm, its folder, q's joints in order, the task rows."""
        # an arm file's joints without a name are q1, q2, ... (Arm.joint_names)
        joints = ", ".join(j["name"] or f"q{i + 1}" for i, j in enumerate(self.manifest["joints"]))
        return (
            f"<hybridgen.Library {self.name!r} from {str(self.folder)!r} ({self.manifest['real']}): "
            f"q = [{joints}], task rows {', '.join(self.manifest['task'])}>"
        )

    def _bind(self, spec: dict, batch: str | None):
        """The Python function of one manifest function; ``batch``: the name of its batch form."""
        name = spec["name"]
        symbol = getattr(self._dll, f"{self.name}_{name}")
        symbol.restype = ctypes.c_int
        symbol.argtypes = [
            ctypes.POINTER(self.structs[a["type"]]) if a["kind"] == "struct" else _ctype(a, self.dtype)
            for a in spec["args"]
        ]
        # A struct argument (the controller's state or configuration) is passed by the caller,
        # whatever its direction, and written in place.
        inputs = [
            a
            for a in spec["args"]
            if ((a["dir"] == "in" and a["kind"] != "size") or a["kind"] == "struct") and not a.get("optional")
        ]
        # Optional inputs are keyword-only, zero (off) when not given.
        optional = [a for a in spec["args"] if a.get("optional")]
        outputs = [a for a in spec["args"] if a["dir"] == "out" and a["kind"] != "struct"]
        batched = any(a["kind"] == "size" for a in spec["args"])
        signature = inspect.Signature(
            [inspect.Parameter(a["name"], inspect.Parameter.POSITIONAL_OR_KEYWORD) for a in inputs]
            + [
                inspect.Parameter(a["name"], inspect.Parameter.KEYWORD_ONLY, default=_default(a))
                for a in optional
            ]
        )
        positional = [a["name"] for a in inputs]
        defaults = {a["name"]: _default(a) for a in optional}
        # The only shape a batch call takes from its arguments: the rows of q.
        counted = next((a["name"] for a in inputs if "n" in a["shape"]), None)

        def call(*values, **keywords):
            if keywords or len(values) != len(positional):
                # Python's own messages, the unknown keyword first (as a def reports it).
                unknown = next((k for k in keywords if k not in signature.parameters), None)
                try:
                    if unknown is not None:
                        raise TypeError(f"got an unexpected keyword argument {unknown!r}")
                    bound = signature.bind(*values, **keywords)
                except TypeError as exc:
                    raise TypeError(f"{name}() {exc}; it takes {name}{signature}") from None
                given = {**defaults, **bound.arguments}
            else:
                given = {**defaults, **dict(zip(positional, values))}
            try:
                args, results = self._arguments(spec, given, counted, batch)
                signed = bad_setting({g: given[g] for g in SIGNED_GAINS.get(name, ())})
                if signed is not None:
                    raise ValueError(f"{signed} (a negative gain pushes away from the target)")
            except (TypeError, ValueError) as exc:
                raise type(exc)(f"{name}(): {exc}") from None
            try:
                status = symbol(*args)
            except ctypes.ArgumentError as exc:
                # The arguments were checked above; what ctypes still runs in Python is numpy's
                # ndpointer.from_param, and an exception raised there, Ctrl-C's
                # KeyboardInterrupt included, comes out as ArgumentError naming it: give the
                # interrupt back as itself (the CLI's exit 130, a user's except KeyboardInterrupt).
                if "KeyboardInterrupt" in str(exc):
                    raise KeyboardInterrupt from None
                raise
            if status != 0 and not batched:  # batch calls report per entry, in "status"
                error = self._errors.get(status, {"name": "UNKNOWN", "meaning": "status not in the manifest"})
                detail = self._bad_config(spec, given) if error["name"] == "ERR_BAD_CONFIG" else None
                raise HybridgenError(name, status, error["name"], error["meaning"], detail)
            results = [r if a["shape"] else r[0] for r, a in zip(results, outputs)]
            if not results:
                return None
            return results[0] if len(results) == 1 else tuple(results)

        call.__name__ = call.__qualname__ = name
        call.__signature__ = signature
        call.__doc__ = self._doc(spec, inputs, optional, outputs, batch)
        return call

    def _arguments(self, spec: dict, given: dict, counted: str | None, batch: str | None):
        """The C arguments of one call from the Python values ``given`` by name, and the output
        arrays; a batch call's count n is the number of rows of ``counted``."""
        n = None
        if counted is not None:
            given[counted] = _rows(given[counted], counted, spec, self.dtype)
            n = len(given[counted])
        results, args = [], []
        for a in spec["args"]:
            shape = [n if d == "n" else d for d in a["shape"]]
            value = given.get(a["name"])
            if a["kind"] == "struct":
                if not isinstance(value, self.structs[a["type"]]):
                    raise TypeError(
                        f"{a['name']} must be a {self.name}_{a['type']} (lib.structs[{a['type']!r}]()), "
                        f"got {type(value).__name__}"
                    )
                args.append(ctypes.byref(value))
            elif a["kind"] == "size":
                args.append(n)
            elif a["dir"] == "out":
                dtype = np.intc if a["kind"] == "int" else self.dtype
                results.append(np.zeros(shape or [1], dtype=dtype))
                args.append(results[-1])
            elif a["kind"] == "int":
                args.append(
                    self._formulation(value) if a["name"] == "formulation" else _integer(value, a["name"])
                )
            elif a["kind"] == "scalar":
                args.append(_scalar(value, a["name"]))
            elif value is None and a.get("optional"):
                args.append(np.zeros(shape, dtype=self.dtype))
            else:
                args.append(_array(value, a["name"], shape, self.dtype, batch=batch))
        return args, results

    def _doc(self, spec: dict, inputs: list, optional: list, outputs: list, batch: str | None) -> str:
        """A function's docstring, every fact from the manifest: what it computes, each argument
        (shape, units, frame), what it returns, what it raises."""
        real, batched = self.manifest["real"], any(a["kind"] == "size" for a in spec["args"])
        intro = spec["doc"]
        if batched:
            intro += " n, the number of configurations, is the number of rows of q."
        if '"' in spec["doc"] or "the top" in spec["doc"]:
            intro += f" (The sections named are in the top comment of {self.name}.h, beside the library.)"
        lines = [_wrap(intro, "", ""), "", "Arguments:"]
        for a in inputs:
            lines.append(self._argument_doc(a))
        for a in optional:
            off = "None (zeros: off)" if _default(a) is None else "0 (off)"
            lines.append(self._argument_doc(a, f"; keyword only, default {off}"))
        lines += ["", "Returns:"]
        if len(outputs) > 1:
            lines.append(f"  a tuple ({', '.join(a['name'] for a in outputs)}):")
        for a in outputs:
            lines.append(_wrap(f"{a['name']}: {a['doc']}; {_kind_text(a, real)}", "  "))
        if not outputs:
            lines.append("  None: the structs given are written in place.")
        lines += [
            "",
            "Raises:",
            "  TypeError: a missing, extra or unknown argument, or a value that is not numbers.",
        ]
        wrong = ["an array of another shape", "a fraction where an int is wanted"]
        if any(a["name"] == "formulation" for a in inputs):
            wrong.append("an unknown formulation name")
        if spec["name"] in SIGNED_GAINS:
            wrong.append(f"a negative gain ({', '.join(SIGNED_GAINS[spec['name']])}; the C does not check)")
        lines.append(_wrap(f"ValueError: {', '.join(wrong)}.", "  "))
        codes = {e["name"]: e for e in self.manifest["error_codes"]}
        # ERR_NULL cannot happen from Python: the loader passes every pointer.
        errors = [codes[e] for e in spec["errors"] if e not in ("OK", "ERR_NULL")]
        if batched:
            lines.append("  No HybridgenError: each configuration's C status is in status, 0 (OK) or")
        else:
            lines.append("  hybridgen.HybridgenError: the C function returned a non-zero status:")
        lines += [_wrap(f"{e['name']} ({e['value']}): {e['meaning']}", "    ") for e in errors]
        if batch is not None:
            lines += ["", f"Several configurations at once (q of shape (n, {self.nq})): {batch}."]
        return "\n".join(lines)

    def _argument_doc(self, a: dict, suffix: str = "") -> str:
        """One argument's entry: the manifest's text (what it is, units, frame), then its shape;
        for the formulation, each one explained (from the manifest's ``formulations``)."""
        if a["name"] == "formulation":
            return formulation_doc(self.manifest["formulations"])
        if a["kind"] == "struct":
            text = f"{a['doc']}; a {self.name}_{a['type']} (lib.structs[{a['type']!r}]())"
        else:
            text = f"{a['doc']}; {_kind_text(a, self.manifest['real'])}"
            if _broadcasts(a):
                text += f", or one number for all {a['shape'][0]}"
        return _wrap(f"{a['name']}: {text}{suffix}", "  ")

    def _bad_config(self, spec: dict, given: dict) -> str | None:
        """What an ERR_BAD_CONFIG of one call is about: the setting out of range, from the
        configuration struct given or the function's own arguments; a controller whose init
        failed; None where the loader cannot tell (then the C meaning stands alone)."""
        structs = {a["type"]: given[a["name"]] for a in spec["args"] if a["kind"] == "struct"}
        config = structs.get("controller_config")
        if config is None and "controller" in structs:
            return "the controller is not initialized: controller_init refused its configuration or never ran"
        if config is not None:
            setting = self._struct_setting(config)
            return f"the controller's configuration: {setting}" if setting else None
        return bad_setting(given, _SAMPLED_SETTINGS)

    @staticmethod
    def _struct_setting(config) -> str | None:
        values = {}
        for field, _ in config._fields_:
            value = getattr(config, field)
            values[field] = list(value) if hasattr(value, "_length_") else value
        return bad_setting(values)

    def error_name(self, status: int) -> str:
        return self._errors[int(status)]["name"]

    def _formulation(self, value) -> int:
        """A formulation given by name, in any case ("min_norm", "MIN_NORM") or by its C value
        (out of range: the C function's ERR_BAD_FORMULATION)."""
        if isinstance(value, str):
            if value.casefold() not in self._formulation_names:
                listed = ", ".join(repr(label) for label in self.formulations)
                header = ", ".join(f"{self.name.upper()}_{f['name']}" for f in self.manifest["formulations"])
                values = ", ".join(str(v) for v in self.formulations.values())
                raise ValueError(
                    f"formulation must be one of {listed}, or the header's {header} (or with HG_ or "
                    f"P_ in place of {self.name.upper()}_), in any case, or its value {values}; got {value!r}"
                )
            return self._formulation_names[value.casefold()]
        return _integer(value, "formulation")


def formulation_doc(formulations: list[dict]) -> str:
    """The docstring entry of the argument ``formulation``: every formulation explained, from the
    manifest's (or the contract's) ``formulations``."""
    lines = [
        _wrap(
            'formulation: the formulation of the position part, a name in any case ("min_norm", '
            '"MIN_NORM", or as the header writes it, "<NAME>_MIN_NORM") or its value:',
            "  ",
        )
    ]
    for f in formulations:
        lines.append(_wrap(f"{f['label']!r} or {f['value']}: {f['meaning']}", "    "))
    return "\n".join(lines)


def _wrap(text: str, indent: str, hang: str = "  ") -> str:
    """``text`` wrapped at 100 columns, its first line indented by ``indent``, the others by
    ``hang`` more."""
    return textwrap.fill(
        text, 100, initial_indent=indent, subsequent_indent=indent + hang, break_on_hyphens=False
    )


def _broadcasts(a: dict) -> bool:
    """Whether an argument takes one number for all its entries (contract.BROADCAST)."""
    return a["name"] in BROADCAST and len(a["shape"]) == 1


def _default(a: dict):
    """The value of an optional input when it is not given: 0 (off); None (zeros) for an array
    that takes no single number."""
    return None if a["shape"] and not _broadcasts(a) else 0.0


def _shape_text(shape) -> str:
    return "(" + ", ".join(str(d) for d in shape) + ("," if len(shape) == 1 else "") + ")"


def _kind_text(a: dict, real: str) -> str:
    """The kind and shape of an argument: "float64 array (7,)", "a number", "an int"."""
    if not a["shape"]:
        return "an int" if a["kind"] == "int" else "a number"
    element = "int" if a["kind"] == "int" else {"double": "float64", "float": "float32"}[real]
    return f"{element} array {_shape_text(a['shape'])}"


def _ctype(arg: dict, dtype):
    if arg["kind"] == "size" or (arg["kind"] == "int" and arg["dir"] == "in"):
        return ctypes.c_int
    if arg["kind"] == "scalar":
        return ctypes.c_float if dtype == np.float32 else ctypes.c_double
    return np.ctypeslib.ndpointer(np.intc if arg["kind"] == "int" else dtype, flags="C_CONTIGUOUS")


def _numbers(value, name: str, dtype) -> np.ndarray:
    """``value`` as an array of ``dtype``; anything that is not numbers is a TypeError naming it."""
    try:
        if value is None or isinstance(value, (str, bytes)) or np.asarray(value).dtype.kind in "USO":
            raise TypeError  # numpy would read "400" as 400.0
        return np.asarray(value, dtype=dtype)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number or an array of numbers, got {_short(value)}") from None


def _scalar(value, name: str) -> float:
    array = _numbers(value, name, float)
    if array.shape != ():
        raise ValueError(f"{name} must be a number, got shape {array.shape}")
    return float(array)


def _integer(value, name: str) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be an integer, got {_short(value)}")
    if int(value) != value:
        raise ValueError(f"{name} must be an integer, got {value!r}")
    return int(value)


def _array(value, name: str, shape: list, dtype, batch: str | None = None) -> np.ndarray:
    """``value`` as a C-contiguous array of ``shape``. A gain (contract.BROADCAST) may be one
    number, for every entry; ``batch``, the batch form, is named when several configurations
    are given to a single-configuration function."""
    array = _numbers(value, name, dtype)
    if name in BROADCAST and len(shape) == 1 and array.shape in ((), (1,)):
        return np.full(shape, array.reshape(()), dtype=dtype)
    if array.shape != tuple(shape):
        hint = ""
        if batch is not None and array.shape[1:] == tuple(shape):
            hint = f" (several configurations, one per row: call {batch})"
        elif array.ndim == len(shape) + 1 and array.shape[1:] == tuple(shape):
            hint = " (several, one per row? this function takes one and has no batch form: call it per row)"
        elif name in BROADCAST and len(shape) == 1:
            hint = " or be one number"
        raise ValueError(f"{name} must have shape {tuple(shape)}{hint}, got {array.shape}")
    return np.ascontiguousarray(array)


def _rows(value, name: str, spec: dict, dtype) -> np.ndarray:
    """The configurations of a batch call, one per row: shape (n, NQ), n >= 0."""
    arg = next(a for a in spec["args"] if a["name"] == name)
    width = tuple(arg["shape"][1:])
    array = _numbers(value, name, dtype)
    if array.ndim != len(arg["shape"]) or array.shape[1:] != width:
        single = spec["name"].removesuffix("_batch")
        hint = f" (one configuration: call {single})" if array.shape == width else ""
        raise ValueError(
            f"{name} must have shape (n, {', '.join(map(str, width))}), one configuration per row, "
            f"got {array.shape}{hint}"
        )
    return np.ascontiguousarray(array)


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


class NotAKitError(FileNotFoundError):
    """What :func:`load` was given is not a folder made by ``hybridgen codegen``."""


def other_output(folder: Path) -> tuple[str, Path | None] | None:
    """None if the manifest.json in ``folder`` is a kit's; else another command's output folder
    (outdir's manifest, of kind stability, tune, ...): the line that says so, and the kit inside
    it where it holds one (stability's library/), for load and --library to name."""
    kind = read_manifest(folder).get("kind", "library")  # older kits had no kind
    if kind == "library":
        return None
    inner = folder / "library"
    holds = (inner / "manifest.json").is_file() and read_manifest(inner).get("kind") == "library"
    return f"{folder} is the output of `hybridgen {kind}`, not a generated library", inner if holds else None


def load(folder: str | Path, library: str | Path | None = None) -> Library:
    """Load the generated library in ``folder`` (``lib<name>.so`` unless ``library`` is given).

    ``folder`` is what ``hybridgen codegen ARM --out FOLDER`` wrote; load never generates one.
    """
    folder = Path(folder)
    if not (folder / "manifest.json").is_file():
        from ..base import outdir  # the standard library only, as resources: load stays light
        from ..base.resources import bundled_arm  # importlib.resources only: load stays light

        what = "does not exist" if not folder.exists() else "holds no manifest.json"
        made = outdir.mjcf_origin(folder) if folder.is_file() else None
        if made is not None:  # a model `hybridgen mjcf` wrote: codegen does not take it either
            source = (
                f"hybridgen mjcf made it from {made}: run `hybridgen codegen` on that"
                if made
                else ("run `hybridgen codegen` on the arm file or URDF it was made from")
            )
            raise NotAKitError(
                f"hybridgen.load({str(folder)!r}): {folder} is a MuJoCo model (MJCF), and load wants a "
                f"generated folder; {source} with --out DIR, then load DIR"
            )
        if folder.is_file():  # an arm file or a URDF: what to run, then what to load
            options = " --base LINK --tip LINK" if folder.suffix.lower() in (".urdf", ".xml") else ""
            raise NotAKitError(
                f"hybridgen.load({str(folder)!r}): {folder} is a file, and load wants a generated folder: "
                f"run `hybridgen codegen {folder}{options} --out DIR`, then load DIR"
            )
        default = default_folder(folder.name)
        if not folder.exists() and len(folder.parts) == 1 and (default / "manifest.json").is_file():
            raise NotAKitError(
                f"hybridgen.load({str(folder)!r}): {folder} does not exist; {default} holds a kit "
                f"(where `hybridgen codegen {folder.name}` writes without --out): load({str(default)!r})"
            )
        arm = folder.name if bundled_arm(folder.name) is not None else "ARM"
        raise NotAKitError(
            f"hybridgen.load({str(folder)!r}): {folder} {what}; load wants a folder made by "
            f"`hybridgen codegen {arm} --out {folder}`"
            + ("" if arm != "ARM" else " (ARM: an arm file, a URDF or a bundled arm such as panda)")
        )
    other = other_output(folder)
    if other is not None:
        text, inner = other
        want = "; load wants a folder made by `hybridgen codegen ARM --out DIR`"
        tail = f"; the library it ran is {inner}: load that" if inner else want
        raise NotAKitError(f"hybridgen.load({str(folder)!r}): {text}{tail}")
    return Library(folder, library)
