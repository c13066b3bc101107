"""Stage 6: a generated folder -> Python callables returning numpy arrays (ctypes).

Every symbol's ``argtypes``/``restype`` are declared from ``manifest.json``, so
a library that does not match its manifest fails loudly, and every array is
checked for shape before the call.

    lib = hybridgen.load("generated/panda")
    J = lib.jacobian(q)
    theta_es = lib.joint_error(q, S, xe, "min_norm")
"""

from __future__ import annotations

import ctypes
import json
from pathlib import Path

import numpy as np

from ..kit.build import library_path


def read_manifest(folder: str | Path) -> dict:
    """The manifest.json of a generated folder."""
    return json.loads((Path(folder) / "manifest.json").read_text())


class HybridgenError(RuntimeError):
    """A generated C function returned an error status."""

    def __init__(self, function: str, code: int, name: str, meaning: str):
        self.function, self.code, self.name, self.meaning = function, code, name, meaning
        super().__init__(f"{function}: {name} ({code}): {meaning}")


class Library:
    """The functions of one generated library, named as in the C API without the prefix."""

    def __init__(self, folder: str | Path, library: str | Path | None = None):
        folder = Path(folder)
        self.manifest = read_manifest(folder)
        if "formulations" not in self.manifest:
            raise ValueError(
                f"{folder / 'manifest.json'} lists no formulations: it was written by an older "
                "hybridgen; run codegen again"
            )
        self.name = self.manifest["name"]
        self.nq, self.nt = self.manifest["nq"], self.manifest["nt"]
        self.dtype = np.dtype(np.float64 if self.manifest["real"] == "double" else np.float32)
        path = Path(library) if library is not None else library_path(folder, self.name)
        if not path.exists():
            raise FileNotFoundError(
                f"{path} does not exist: run `make codegen` (or hybridgen.kit.build.compile_library)"
            )
        self._dll = ctypes.CDLL(str(path.resolve()))
        self._errors = {e["value"]: e for e in self.manifest["error_codes"]}
        # The formulations this library accepts, by label ("min_norm") -> C value, from its manifest.
        self.formulations = {f["label"]: f["value"] for f in self.manifest["formulations"]}
        # The public structs (the controller's configuration and state) as ctypes Structures.
        self.structs: dict[str, type[ctypes.Structure]] = {}
        for spec in self.manifest.get("structs", []):
            self.structs[spec["name"]] = self._struct(spec)
        for spec in self.manifest["functions"]:
            setattr(self, spec["name"], self._bind(spec))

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

    def _bind(self, spec: dict):
        symbol = getattr(self._dll, f"{self.name}_{spec['name']}")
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
        # Optional inputs are keyword arguments, zero (off) when not given.
        optional = {a["name"]: a for a in spec["args"] if a.get("optional")}
        outputs = [a for a in spec["args"] if a["dir"] == "out" and a["kind"] != "struct"]
        batched = any(a["kind"] == "size" for a in spec["args"])

        def call(*values, **keywords):
            if len(values) != len(inputs):
                names = ", ".join(a["name"] for a in inputs)
                raise TypeError(f"{spec['name']}({names}) takes {len(inputs)} arguments, got {len(values)}")
            unknown = sorted(set(keywords) - set(optional))
            if unknown:
                raise TypeError(
                    f"{spec['name']}() has no keyword argument {unknown[0]!r}; it takes {sorted(optional)}"
                )
            given = dict(zip((a["name"] for a in inputs), values))
            for name, a in optional.items():
                given[name] = keywords.get(name, np.zeros(a["shape"]) if a["shape"] else 0.0)
            n = next((len(given[a["name"]]) for a in inputs if "n" in a["shape"]), None)
            results, args = [], []
            for a in spec["args"]:
                shape = [n if d == "n" else d for d in a["shape"]]
                if a["kind"] == "struct":
                    value = given[a["name"]]
                    if not isinstance(value, self.structs[a["type"]]):
                        raise TypeError(f"{a['name']} must be a {self.name}_{a['type']} (lib.structs)")
                    args.append(ctypes.byref(value))
                elif a["kind"] == "size":
                    args.append(n)
                elif a["dir"] == "out":
                    dtype = np.intc if a["kind"] == "int" else self.dtype
                    results.append(np.zeros(shape or [1], dtype=dtype))
                    args.append(results[-1])
                elif a["kind"] == "int":
                    value = given[a["name"]]
                    args.append(
                        self._formulation(value) if a["name"] == "formulation" else _integer(value, a["name"])
                    )
                elif a["kind"] == "scalar":
                    args.append(_scalar(given[a["name"]], a["name"]))
                else:
                    args.append(_array(given[a["name"]], a["name"], shape, self.dtype))
            status = symbol(*args)
            if status != 0 and not batched:  # batch calls report per entry, in "status"
                error = self._errors.get(status, {"name": "UNKNOWN", "meaning": "status not in the manifest"})
                raise HybridgenError(spec["name"], status, error["name"], error["meaning"])
            results = [r if a["shape"] else r[0] for r, a in zip(results, outputs)]
            if not results:
                return None
            return results[0] if len(results) == 1 else tuple(results)

        call.__name__ = spec["name"]
        call.__doc__ = "\n".join(
            [
                spec["doc"],
                "",
                "Arguments:",
                *(f"  {a['name']}: {a['doc']}" for a in inputs),
                *(f"  {a['name']}: {a['doc']} (keyword, default 0)" for a in optional.values()),
                "Returns:",
                *(f"  {a['name']}: {a['doc']}" for a in outputs),
            ]
        )
        return call

    def error_name(self, status: int) -> str:
        return self._errors[int(status)]["name"]

    def _formulation(self, value) -> int:
        """A formulation given by label ("min_norm") or by its C value."""
        if isinstance(value, str):
            if value not in self.formulations:
                raise ValueError(f"formulation must be one of {sorted(self.formulations)}, got {value!r}")
            return self.formulations[value]
        return int(value)


def _ctype(arg: dict, dtype):
    if arg["kind"] == "size" or (arg["kind"] == "int" and arg["dir"] == "in"):
        return ctypes.c_int
    if arg["kind"] == "scalar":
        return ctypes.c_float if dtype == np.float32 else ctypes.c_double
    return np.ctypeslib.ndpointer(np.intc if arg["kind"] == "int" else dtype, flags="C_CONTIGUOUS")


def _scalar(value, name: str) -> float:
    array = np.asarray(value, dtype=float)
    if array.shape != ():
        raise ValueError(f"{name} must be a number, got shape {array.shape}")
    return float(array)


def _integer(value, name: str) -> int:
    if isinstance(value, bool) or int(value) != value:
        raise ValueError(f"{name} must be an integer, got {value!r}")
    return int(value)


def _array(value, name: str, shape: list, dtype) -> np.ndarray:
    array = np.ascontiguousarray(value, dtype=dtype)
    if array.shape != tuple(shape):
        raise ValueError(f"{name} must have shape {tuple(shape)}, got {array.shape}")
    return array


class NotAKitError(FileNotFoundError):
    """What :func:`load` was given is not a folder made by ``hybridgen codegen``."""


def load(folder: str | Path, library: str | Path | None = None) -> Library:
    """Load the generated library in ``folder`` (``lib<name>.so`` unless ``library`` is given).

    ``folder`` is what ``hybridgen codegen ARM --out FOLDER`` wrote; load never generates one.
    """
    folder = Path(folder)
    if not (folder / "manifest.json").is_file():
        from ..base.resources import bundled_arm  # importlib.resources only: load stays light

        what = "does not exist" if not folder.exists() else "holds no manifest.json"
        arm = folder.name if bundled_arm(folder.name) is not None else "ARM"
        raise NotAKitError(
            f"hybridgen.load({str(folder)!r}): {folder} {what}; load wants a folder made by "
            f"`hybridgen codegen {arm} --out {folder}`"
            + ("" if arm != "ARM" else " (ARM: an arm file, a URDF or a bundled arm such as panda)")
        )
    return Library(folder, library)
