"""Firmware checks: the generated C cross-compiled for Cortex-M and run under QEMU.

- Compile: ``arm-none-eabi-gcc`` with the library's strict flags, Cortex-M7 with its double
  FPU for ``double``, Cortex-M4 with its single-precision FPU for ``float``. The object may
  need nothing but libm (for ``float``: only libm's float functions, no ``__aeabi_d*``
  soft-double helper) and may hold no writable static data.
- Run: a bare-metal program (``templates/firmware``: own startup code and linker script,
  semihosting for output and exit status) makes gen/verify.py's CALLS on random cases under
  ``qemu-system-arm`` (``mps2-an500`` for the M7, ``mps2-an386`` for the M4) and prints the
  results' IEEE bits; the host compares them with the numpy reference, at 1e-10 (double) or
  1000 float eps (float) scaled as in gen/verify.py.
"""
from __future__ import annotations

import shutil
import struct
import subprocess
import tempfile
from collections import defaultdict, deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import build, footprint, verify
from .emit import environment
from .printer import hex_literal
from .resources import template_dir
from .armfile import Arm
from .codegen import codegen
from .loader import HybridgenError, read_manifest

FIRMWARE = template_dir("firmware")
TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-nm", "arm-none-eabi-size", "qemu-system-arm")
LIBM = {"sin", "cos", "sincos", "tan", "asin", "acos", "atan", "atan2", "hypot", "sqrt", "exp", "log", "pow",
        "fabs", "fmin", "fmax"}
RTOL = {"double": 1e-10, "float": 1000 * float(np.finfo(np.float32).eps)}


@dataclass(frozen=True)
class Target:
    cpu: str
    flags: tuple[str, ...]
    machine: str


TARGETS = {
    "double": Target("Cortex-M7", ("-mthumb", "-mcpu=cortex-m7", "-mfpu=fpv5-d16", "-mfloat-abi=hard"), "mps2-an500"),
    "float": Target("Cortex-M4", ("-mthumb", "-mcpu=cortex-m4", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"), "mps2-an386"),
}


def missing_tools() -> list[str]:
    return [tool for tool in TOOLS if shutil.which(tool) is None]


def cross_compile(folder: Path, name: str, real: str) -> dict:
    """Footprint of the library built for the target of ``real``; ``allowed`` says whether its
    undefined symbols are libm only (float functions only, for float) and it has no static state."""
    manifest_functions = [f"{name}_{f['name']}" for f in read_manifest(folder)["functions"]]
    target = TARGETS[real]
    compiler = ["arm-none-eabi-gcc", *build.STRICT_FLAGS, *build.CODEGEN_FLAGS, *target.flags]
    result = footprint.measure(compiler, Path(folder) / f"{name}.c", manifest_functions, "arm-none-eabi-")
    libm = {f + "f" for f in LIBM} if real == "float" else LIBM
    result["foreign"] = [s for s in result["undefined"] if s not in libm]
    result["allowed"] = not result["foreign"] and not result["mutable"]
    return result


def driver_source(folder: Path, cases: list[dict]) -> str:
    """The on-target program for ``cases`` (rendered from templates/firmware/driver.c.jinja)."""
    spec = read_manifest(folder)
    functions = {f["name"]: f for f in spec["functions"]}
    used = sorted({a for _, args, _ in verify.CALLS for a in args})
    single = spec["real"] == "float"
    inputs = {a: [[hex_literal(v, single) for v in np.ravel(case[a])] for case in cases] for a in used}
    calls, widest = [], 0
    for name, args, formulation in verify.CALLS:
        given, offset, out_args = iter(args), 0, []
        for arg in functions[name]["args"]:
            if arg["dir"] == "in" and arg["kind"] == "int":
                out_args.append(str(formulation))
            elif arg["dir"] == "in":
                out_args.append(f"in_{next(given)}[k]")
            else:
                out_args.append(f"out + {offset}")
                offset += int(np.prod(arg["shape"])) if arg["shape"] else 1
        calls.append({"name": name, "args": out_args, "n_out": offset})
        widest = max(widest, offset)
    return environment(FIRMWARE).get_template("driver.c.jinja").render(m=spec, P=spec["name"], cases=cases, inputs=inputs,
                                                      calls=calls, max_outputs=widest)


def run_on_target(folder: Path, cases: list[dict], timeout: float = 300) -> list[str]:
    """Build the driver with the library for the target of the folder's precision, run it
    under QEMU; its output lines."""
    folder = Path(folder).resolve()
    spec = read_manifest(folder)
    target, name = TARGETS[spec["real"]], spec["name"]
    with tempfile.TemporaryDirectory() as tmp:
        driver, elf = Path(tmp) / "driver.c", Path(tmp) / "check.elf"
        driver.write_text(driver_source(folder, cases))
        command = ["arm-none-eabi-gcc", *target.flags, "-std=c99", "-O2", *build.CODEGEN_FLAGS, "-ffreestanding",
                   "-nostdlib", "-T", str(FIRMWARE / "link.ld"), f"-I{folder}", str(FIRMWARE / "startup.c"),
                   str(driver), str(Path(folder) / f"{name}.c"), "-lm", "-lc", "-lgcc", "-o", str(elf)]
        built = subprocess.run(command, capture_output=True, text=True)
        if built.returncode != 0:
            raise RuntimeError(f"{' '.join(command)}\n{built.stderr}")
        ran = subprocess.run(["qemu-system-arm", "-M", target.machine, "-nographic", "-monitor", "none",
                              "-semihosting-config", "enable=on,target=native", "-kernel", str(elf)],
                             capture_output=True, text=True, timeout=timeout)
    # Semihosting output reaches QEMU's stderr or stdout depending on its version; keep the
    # program's own lines (they start with a function name, or say "done").
    names = {name for name, _, _ in verify.CALLS} | {"done", "FAULT"}
    lines = [line for line in (ran.stdout + ran.stderr).splitlines() if line.split()[:1] and line.split()[0] in names]
    if ran.returncode != 0 or not lines or lines[-1] != "done":
        raise RuntimeError(f"QEMU exit {ran.returncode}; output ends: {lines[-3:]}")
    return lines[:-1]


class Recorded:
    """The target's printed results, served in call order as if from a loaded library."""

    def __init__(self, folder: Path, lines: list[str]):
        spec = read_manifest(folder)
        self._functions = {f["name"]: f for f in spec["functions"]}
        self._errors = {e["value"]: e for e in spec["error_codes"]}
        self._format = "<d" if spec["real"] == "double" else "<f"
        self._queue: dict[str, deque] = defaultdict(deque)
        for line in lines:
            name, _, status, *values = line.split()
            self._queue[name].append((int(status), values))

    def __getattr__(self, name):
        def call(*_inputs):
            status, values = self._queue[name].popleft()
            if status != 0:
                error = self._errors[status]
                raise HybridgenError(name, status, error["name"], error["meaning"])
            numbers = np.array([struct.unpack(self._format, int(v, 16).to_bytes(len(v) // 2, "little"))[0]
                                for v in values])
            outs, offset = [], 0
            for arg in (a for a in self._functions[name]["args"] if a["dir"] == "out"):
                size = int(np.prod(arg["shape"])) if arg["shape"] else 1
                part = numbers[offset:offset + size]
                outs.append(part.reshape(arg["shape"]) if arg["shape"] else part[0])
                offset += size
            return outs[0] if len(outs) == 1 else tuple(outs)

        return call


def compare_on_target(arm: Arm, folder: Path, n_cases: int = 8, seed: int = 1) -> dict[str, float]:
    """Worst error / tolerance per function over ``n_cases`` random cases run under QEMU."""
    spec = read_manifest(folder)
    dtype = np.float64 if spec["real"] == "double" else np.float32
    rng = np.random.default_rng(seed)
    cases = [verify.random_case(arm, rng, dtype) for _ in range(n_cases)]
    recorded = Recorded(folder, run_on_target(folder, cases))
    worst: dict[str, float] = {}
    for case in cases:
        for function, ratio in verify.check_case(arm, recorded, case, RTOL[spec["real"]], spec["numerics"]).items():
            worst[function] = max(worst.get(function, 0.0), ratio)
    return worst


def check_arm(arm_path: Path, real: str, out: Path) -> dict:
    """One row of `hybridgen firmware-check`."""
    from .armfile import load

    arm = load(arm_path)
    folder = codegen(arm_path, out / f"{arm.name}-{real}", real)
    row = {"arm": arm.name, "real": real, "target": TARGETS[real].cpu}
    row.update(cross_compile(folder, arm.name, real))
    try:
        worst = compare_on_target(arm, folder)
        row["qemu"] = f"ok, worst {max(worst.values()):.2g} of tolerance"
    except (verify.Mismatch, RuntimeError, HybridgenError) as exc:
        row["qemu"] = f"FAILED: {str(exc).splitlines()[0]}"
    return row
