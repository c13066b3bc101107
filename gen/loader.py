"""Stage 6: a generated folder -> Python callables returning numpy arrays (ctypes).

Every symbol's ``argtypes``/``restype`` are declared from ``manifest.json``, so
a library that does not match its manifest fails loudly, and every array is
checked for shape before the call.

    lib = gen.load("generated/panda")
    J = lib.jacobian(q)
    theta_es = lib.joint_error(q, S, xe, "min_norm")
"""
from __future__ import annotations

import ctypes
import json
from pathlib import Path

import numpy as np

FORMULATIONS = {"original": 0, "min_norm": 1}


class HybridgenError(RuntimeError):
    """A generated C function returned an error status."""

    def __init__(self, function: str, code: int, name: str, meaning: str):
        self.function, self.code, self.name, self.meaning = function, code, name, meaning
        super().__init__(f"{function}: {name} ({code}): {meaning}")


class Library:
    """The functions of one generated library, named as in the C API without the prefix."""

    def __init__(self, folder: str | Path, library: str | Path | None = None):
        folder = Path(folder)
        self.manifest = json.loads((folder / "manifest.json").read_text())
        self.name = self.manifest["name"]
        self.nq, self.nt = self.manifest["nq"], self.manifest["nt"]
        self.dtype = np.dtype(np.float64 if self.manifest["real"] == "double" else np.float32)
        path = Path(library) if library is not None else folder / f"lib{self.name}.so"
        if not path.exists():
            raise FileNotFoundError(f"{path} does not exist: run `make codegen` (or gen.build.compile_library)")
        self._dll = ctypes.CDLL(str(path.resolve()))
        self._errors = {e["value"]: e for e in self.manifest["error_codes"]}
        for spec in self.manifest["functions"]:
            setattr(self, spec["name"], self._bind(spec))

    def _bind(self, spec: dict):
        symbol = getattr(self._dll, f"{self.name}_{spec['name']}")
        symbol.restype = ctypes.c_int
        symbol.argtypes = [
            ctypes.c_int if a["kind"] == "int" else np.ctypeslib.ndpointer(self.dtype, flags="C_CONTIGUOUS")
            for a in spec["args"]
        ]
        inputs = [a for a in spec["args"] if a["dir"] == "in"]
        outputs = [a for a in spec["args"] if a["dir"] == "out"]

        def call(*values):
            if len(values) != len(inputs):
                names = ", ".join(a["name"] for a in inputs)
                raise TypeError(f"{spec['name']}({names}) takes {len(inputs)} arguments, got {len(values)}")
            given = iter(values)
            results, args = [], []
            for a in spec["args"]:
                if a["dir"] == "out":
                    results.append(np.zeros(a["shape"], dtype=self.dtype))
                    args.append(results[-1])
                elif a["kind"] == "int":
                    args.append(_formulation(next(given)))
                else:
                    args.append(_array(next(given), a, self.dtype))
            status = symbol(*args)
            if status != 0:
                error = self._errors.get(status, {"name": "UNKNOWN", "meaning": "status not in the manifest"})
                raise HybridgenError(spec["name"], status, error["name"], error["meaning"])
            return results[0] if len(outputs) == 1 else tuple(results)

        call.__name__ = spec["name"]
        call.__doc__ = spec["doc"]
        return call


def _formulation(value) -> int:
    if isinstance(value, str):
        if value not in FORMULATIONS:
            raise ValueError(f"formulation must be one of {sorted(FORMULATIONS)}, got {value!r}")
        return FORMULATIONS[value]
    return int(value)


def _array(value, arg: dict, dtype) -> np.ndarray:
    array = np.ascontiguousarray(value, dtype=dtype)
    if array.shape != tuple(arg["shape"]):
        raise ValueError(f"{arg['name']} must have shape {tuple(arg['shape'])}, got {array.shape}")
    return array


def load(folder: str | Path, library: str | Path | None = None) -> Library:
    """Load the generated library in ``folder`` (``lib<name>.so`` unless ``library`` is given)."""
    return Library(folder, library)
