"""Firmware checks: the generated C cross-compiled for Cortex-M and run under QEMU.

- Compile: ``arm-none-eabi-gcc`` with the library's strict flags, Cortex-M7 with its double
  FPU for ``double``, Cortex-M4 with its single-precision FPU for ``float``. The object may
  need nothing but libm (for ``float``: only libm's float functions, no ``__aeabi_d*``
  soft-double helper) and may hold no writable static data.
- Run: a bare-metal program (``templates/firmware``: own startup code and linker script,
  semihosting for output and exit status) makes gen/evidence/verify.py's CALLS on random cases under
  ``qemu-system-arm`` (``mps2-an500`` for the M7, ``mps2-an386`` for the M4) and prints the
  results' IEEE bits; the host compares them with the numpy reference, at 1e-10 (double) or
  1000 float eps (float) scaled as in gen/evidence/verify.py.
- Cost: the instructions executed per call of each :data:`REAL_TIME` function, counted under
  ``qemu-system-arm -icount`` (see :func:`instructions_per_call`), and the flash and RAM of an
  image that calls only those functions, built for speed and for size (:func:`image_size`).
  :func:`cost_report` writes both for every bundled arm.
"""

from __future__ import annotations

import json
import shutil
import struct
import subprocess
import tempfile
from collections import defaultdict, deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..arm.armfile import Arm
from ..base.resources import template_dir
from ..kit import build, contract, footprint
from ..kit.codegen import codegen
from ..kit.emit import environment
from ..library.loader import HybridgenError, read_manifest
from ..symbolic.printer import hex_literal
from . import reference as ref
from . import verify

FIRMWARE = template_dir("firmware")
TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-nm", "arm-none-eabi-size", "qemu-system-arm")
LIBM = {
    "sin",
    "cos",
    "sincos",
    "tan",
    "asin",
    "acos",
    "atan",
    "atan2",
    "hypot",
    "sqrt",
    "exp",
    "log",
    "pow",
    "fabs",
    "fmin",
    "fmax",
}
RTOL = {"double": 1e-10, "float": 1000 * float(np.finfo(np.float32).eps)}

# The real-time path: the functions a control loop calls every tick, each counted on the target
# with MIN_NORM where it takes a formulation (adding one is one entry here; its inputs come from
# cost_cases by argument name); "name/damped" counts it with DAMPED too.
# "controller_step" is the sampled controller with every remedy off (the configuration of
# CONTROLLER_EXTRAS at zero), "controller_step/extras" with all of them on,
# "controller_step_accel" the first with a desired task acceleration fed forward; each call is a
# seeded tick (a first, untimed step on another case's inputs precedes it).
REAL_TIME = (
    "fk",
    "jacobian",
    "gravity",
    "pose_error",
    "joint_error",
    "hybrid_step",
    "hybrid_step/damped",
    "controller_step",
    "controller_step/extras",
    "controller_step_accel",
    "saturate",
    "hold",
    "null_space",
)
# The remedies of "controller_step/extras", on every row and joint: kd (N s/m), ki (1/s), z_max
# (N), tau_f (s), dtau_max (N m/s), saturate; period 1 ms.
CONTROLLER_EXTRAS = {"kd": 10.0, "ki": 5.0, "z_max": 10.0, "tau_f": 0.005, "dtau_max": 1000.0, "saturate": 1}
CONTROLLER_PERIOD = 1e-3
# DAMPED costs differ on the two sides of its threshold: "name/damped@side" counts it on cost
# cases whose selected rows' smallest singular value is above ("above": MIN_NORM's QR path, once
# the QR's bound proves it) or below ("below": the damped path, a Jacobi SVD) the threshold.
DAMPED_SIDES = ("above", "below")
COUNTED = REAL_TIME + tuple(f"hybrid_step/damped@{side}" for side in DAMPED_SIDES)
# Builds of the image: "speed" with the library's own flags, "size" for the smallest flash.
IMAGE_FLAGS = {"speed": tuple(build.CODEGEN_FLAGS), "size": ("-Os", "-fno-tree-loop-distribute-patterns")}
GC_FLAGS = ("-ffunction-sections", "-fdata-sections", "-Wl,--gc-sections")
# -icount shift=10: 1024 ns of virtual time per instruction, the largest shift QEMU accepts, so
# that SysTick (25 MHz on the mps2 boards) ticks 25.6 times per instruction: a count to better
# than one instruction from a single pair of reads.
ICOUNT_SHIFT = 10
SPINS = (1000, 3000)  # iterations of the calibration loop (2 instructions each)


@dataclass(frozen=True)
class Target:
    cpu: str
    flags: tuple[str, ...]
    machine: str


TARGETS = {
    "double": Target(
        "Cortex-M7", ("-mthumb", "-mcpu=cortex-m7", "-mfpu=fpv5-d16", "-mfloat-abi=hard"), "mps2-an500"
    ),
    "float": Target(
        "Cortex-M4", ("-mthumb", "-mcpu=cortex-m4", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"), "mps2-an386"
    ),
}


def missing_tools() -> list[str]:
    return [tool for tool in TOOLS if shutil.which(tool) is None]


def cross_compile(folder: Path, name: str, real: str) -> dict:
    """Footprint of the library built for the target of ``real``; ``allowed`` says whether its
    undefined symbols are libm only (float functions only, for float) and it has no static state."""
    spec = read_manifest(folder)
    manifest_functions = [f"{name}_{f['name']}" for f in spec["functions"]]
    target = TARGETS[real]
    compiler = ["arm-none-eabi-gcc", *build.STRICT_FLAGS, *build.CODEGEN_FLAGS, *target.flags]
    result = footprint.measure(
        compiler,
        Path(folder) / f"{name}.c",
        manifest_functions,
        "arm-none-eabi-",
        analysis=footprint.analysis_functions(spec),
    )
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
    return (
        environment(FIRMWARE)
        .get_template("driver.c.jinja")
        .render(m=spec, P=spec["name"], cases=cases, inputs=inputs, calls=calls, max_outputs=widest)
    )


def run_on_target(folder: Path, cases: list[dict], timeout: float = 300) -> list[str]:
    """Build the driver with the library for the target of the folder's precision, run it
    under QEMU; its output lines."""
    folder = Path(folder).resolve()
    spec = read_manifest(folder)
    with tempfile.TemporaryDirectory() as tmp:
        driver, elf = Path(tmp) / "driver.c", Path(tmp) / "check.elf"
        driver.write_text(driver_source(folder, cases))
        _link(folder, driver, elf, spec["real"], ["-O2", *build.CODEGEN_FLAGS], ["-ffreestanding"])
        ran = _qemu(elf, spec["real"], timeout)
    # Semihosting output reaches QEMU's stderr or stdout depending on its version; keep the
    # program's own lines (they start with a function name, or say "done").
    names = {name for name, _, _ in verify.CALLS} | {"done", "FAULT"}
    lines = [
        line
        for line in (ran.stdout + ran.stderr).splitlines()
        if line.split()[:1] and line.split()[0] in names
    ]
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
            numbers = np.array(
                [struct.unpack(self._format, int(v, 16).to_bytes(len(v) // 2, "little"))[0] for v in values]
            )
            outs, offset = [], 0
            for arg in (a for a in self._functions[name]["args"] if a["dir"] == "out"):
                size = int(np.prod(arg["shape"])) if arg["shape"] else 1
                part = numbers[offset : offset + size]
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
        for function, ratio in verify.check_case(
            arm, recorded, case, RTOL[spec["real"]], spec["numerics"]
        ).items():
            worst[function] = max(worst.get(function, 0.0), ratio)
    return worst


def check_arm(arm_path: Path, real: str, out: Path) -> dict:
    """One row of `hybridgen firmware-check`."""
    from ..arm.armfile import load

    arm = load(arm_path)
    folder = codegen(arm_path, out / f"{arm.name}-{real}", real)
    row = {"arm": arm.name, "real": real, "target": TARGETS[real].cpu}
    row.update(cross_compile(folder, arm.name, real))
    try:
        worst = compare_on_target(arm, folder)
        row["qemu"] = f"ok, worst {max(worst.values()):.2g} of tolerance"
    except (verify.Mismatch, RuntimeError, HybridgenError) as exc:
        row["qemu"] = f"FAILED: {str(exc).splitlines()[0]}"
    try:
        row["cost"] = cost(arm, folder)
    except (RuntimeError, HybridgenError) as exc:
        row["cost_error"] = f"FAILED: {str(exc).splitlines()[0]}"
    return row


def cost_cases(arm: Arm, n_cases: int = 8, seed: int = 3, side: str | None = None) -> list[dict]:
    """Inputs for the cost runs: gen/evidence/verify.py's random cases with a 0/1 diagonal S (the usual
    selection, which takes the fast path); cost_source rounds them to float for a float library.
    ``side`` "above" or "below" keeps only the cases whose selected rows' smallest singular value
    sigma_min (numpy's SVD) is >= or < the damping threshold, drawing until there are
    ``n_cases`` (S = 0, which has none, is skipped)."""
    rng = np.random.default_rng(seed)
    cases = []
    for _ in range(100000 * n_cases):
        if len(cases) == n_cases:
            return cases
        case = verify.random_case(arm, rng)
        case["S"] = np.diag(rng.integers(0, 2, arm.nt).astype(float))
        case["tau_in"] = 10 * case["tau"]  # beyond some effort limits, so saturate clamps
        case["xd_des"] = np.zeros(arm.nt)  # a set-point, as hybrid_step
        case["xdd_des"] = rng.normal(size=arm.nt)  # m/s^2, rad/s^2: a feed-forward to compute
        if side is not None:
            sigma = ref.damping(arm, case["q"], case["S"])[0]
            if not (sigma >= arm.damping.threshold if side == "above" else sigma < arm.damping.threshold):
                continue  # S = 0 (sigma nan) is on neither side
        cases.append(case)
    raise HybridgenError(f"{arm.name}: fewer than {n_cases} cost cases {side} the damping threshold")


def _calls(spec: dict, names, argument) -> tuple[list[dict], int]:
    """C argument lists of one call of each function in ``names``: ``argument(arg, side)`` for
    each input array (side: "" or the DAMPED_SIDES entry after "@"), the formulation after "/"
    (MIN_NORM without one) for an int input, ``out + offset`` for the outputs."""
    functions = {f["name"]: f for f in spec["functions"]}
    unknown = [n for n in names if _function(n) not in functions]
    if unknown:
        raise HybridgenError(f"real-time functions {unknown} are not in the manifest of {spec['name']}")
    calls, widest = [], 0
    for name in names:
        offset, args = 0, []
        variant, _, side = name.partition("/")[2].partition("@")
        label = variant if variant in contract.LABELS else contract.MIN_NORM.label
        formulation = contract.formulation(label).name
        for arg in functions[_function(name)]["args"]:
            if arg["kind"] == "struct":  # the controller: one per case and variant (cost.c.jinja)
                args.append(f"&{_controller_variable(name)}[k]")
            elif arg["dir"] == "in" and arg["kind"] == "int":
                args.append(f"{spec['name'].upper()}_{formulation}")
            elif arg["dir"] == "in":
                args.append(argument(arg, side))
            else:
                args.append(f"out + {offset}")
                offset += int(np.prod(arg["shape"])) if arg["shape"] else 1
        calls.append(
            {
                "name": name,
                "function": _function(name),
                "controller": _is_controller(name),
                "args": args,
                # the same controller, another case's inputs
                "warmup": [
                    a if a.startswith("&ctl_") else a.replace("[k]", "[(k + 1) % NCASES]") for a in args
                ],
                "n_out": offset,
            }
        )
        widest = max(widest, offset)
    return calls, widest


def _controller_variable(name: str) -> str:
    """The C array of controllers of a controller entry: ctl_plain (controller_step,
    controller_step_accel) or ctl_extras."""
    return "ctl_" + (name.partition("/")[2] or "plain")


def _is_controller(name: str) -> bool:
    """A controller_step or controller_step_accel entry: its call needs a seeded controller."""
    return _function(name).startswith("controller_step")


def _controllers(names) -> list[dict]:
    """The controllers cost.c.jinja sets up, one per variable: variable, and the remedies (0 = off)."""
    off = {k: 0 for k in CONTROLLER_EXTRAS}
    variables = dict.fromkeys(_controller_variable(n) for n in names if _is_controller(n))
    return [
        {"var": var, "period": CONTROLLER_PERIOD, **(off if var == "ctl_plain" else CONTROLLER_EXTRAS)}
        for var in variables
    ]


def _function(name: str) -> str:
    """The library function of a COUNTED entry ("hybrid_step/damped@above" -> "hybrid_step")."""
    return name.partition("/")[0]


def _inputs(spec: dict, names) -> list[dict]:
    functions = {f["name"]: f for f in spec["functions"]}
    return [
        a for n in names for a in functions[_function(n)]["args"] if a["dir"] == "in" and a["kind"] == "array"
    ]


def cost_source(folder: Path, cases: list[dict], names=REAL_TIME, sides: dict | None = None) -> str:
    """The on-target program that counts the instructions per call of ``names``: on ``cases``,
    those named "function/formulation@side" on ``sides[side]`` (as many cases each)."""
    spec = read_manifest(folder)
    single = spec["real"] == "float"
    controllers = _controllers(names)
    configured = {"S", "kp", "kv", "kf"} if controllers else set()  # the controllers' configuration
    sets = {"": cases, **(sides or {})}
    if any(len(c) != len(cases) for c in sets.values()):
        raise HybridgenError("every set of cost cases needs as many cases")
    missing = sorted(({a["name"] for a in _inputs(spec, names)} | configured) - set(cases[0]))
    if missing:
        raise HybridgenError(f"no cost input for {missing}: add them to firmware.cost_cases")
    used = sorted({a["name"] for a in _inputs(spec, names)} | configured)
    inputs = {
        f"{side}_{a}" if side else a: [[hex_literal(v, single) for v in np.ravel(case[a])] for case in chosen]
        for side, chosen in sets.items()
        for a in used
        if not side or any(n.endswith(f"@{side}") for n in names)
    }
    calls, widest = _calls(spec, names, lambda arg, side: f"in_{side + '_' if side else ''}{arg['name']}[k]")
    return (
        environment(FIRMWARE)
        .get_template("cost.c.jinja")
        .render(
            m=spec,
            P=spec["name"],
            U=spec["name"].upper(),
            cases=cases,
            inputs=inputs,
            calls=calls,
            controllers=controllers,
            max_outputs=widest,
            shift=ICOUNT_SHIFT,
            spins=SPINS,
        )
    )


def image_source(folder: Path, names=REAL_TIME) -> str:
    """A main() that calls each of ``names`` once (zero inputs): the real-time image."""
    spec = read_manifest(folder)
    arrays = {a["name"]: int(np.prod(a["shape"])) for a in _inputs(spec, names)}
    calls, widest = _calls(spec, names, lambda arg, side: arg["name"])
    arrays["out"] = widest
    return (
        environment(FIRMWARE)
        .get_template("image.c.jinja")
        .render(
            m=spec,
            P=spec["name"],
            U=spec["name"].upper(),
            arrays=arrays,
            calls=calls,
            controllers=_controllers(names),
        )
    )


def _link(folder: Path, main: Path, elf: Path, real: str, optimization, extra=()) -> None:
    """Link ``main`` with the library of ``folder``, startup code and newlib's libm/libc. The cost
    images are not -ffreestanding, as a firmware project compiles the library: that would turn
    off GCC's builtins (fabsf, sqrtf become calls) and count code no user runs; ``extra`` adds
    flags (the check's driver build, run_on_target, is -ffreestanding)."""
    name = read_manifest(folder)["name"]
    command = [
        "arm-none-eabi-gcc",
        *TARGETS[real].flags,
        "-std=c99",
        *optimization,
        *extra,
        "-nostdlib",
        "-T",
        str(FIRMWARE / "link.ld"),
        f"-I{folder}",
        str(FIRMWARE / "startup.c"),
        str(main),
        str(Path(folder) / f"{name}.c"),
        "-lm",
        "-lc",
        "-lgcc",
        "-o",
        str(elf),
    ]
    built = subprocess.run(command, capture_output=True, text=True)
    if built.returncode != 0:
        raise RuntimeError(f"{' '.join(command)}\n{built.stderr}")


def _qemu(elf: Path, real: str, timeout: float, icount: bool = False) -> subprocess.CompletedProcess:
    return subprocess.run(
        [
            "qemu-system-arm",
            "-M",
            TARGETS[real].machine,
            "-nographic",
            "-monitor",
            "none",
            "-semihosting-config",
            "enable=on,target=native",
            *(["-icount", f"shift={ICOUNT_SHIFT}"] if icount else []),
            "-kernel",
            str(elf),
        ],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def instructions_per_call(
    folder: Path, cases: list[dict], names=REAL_TIME, timeout: float = 300, sides: dict | None = None
) -> dict[str, int]:
    """Instructions executed per call of each of ``names``, the mean over ``cases`` (over
    ``sides[side]`` for a name "function/formulation@side"), in the library built with its own
    flags for the target of the folder's precision.

    Under -icount the virtual clock is the instruction count times 2^shift ns, and SysTick
    counts it down at the board's clock: ticks = instructions x a constant. The constant is
    measured on spin(n), 2 n instructions: the difference of two spins (so the call and the
    reads cancel) must give 2^shift x 25 MHz = 25.6 ticks per instruction, else the count is
    not an instruction count and this raises. Two back-to-back reads (the "empty" cost) are
    subtracted from every call."""
    folder = Path(folder).resolve()
    real = read_manifest(folder)["real"]
    with tempfile.TemporaryDirectory() as tmp:
        main, elf = Path(tmp) / "cost.c", Path(tmp) / "cost.elf"
        main.write_text(cost_source(folder, cases, names, sides))
        _link(folder, main, elf, real, ("-O2", *build.CODEGEN_FLAGS))
        ran = _qemu(elf, real, timeout, icount=True)
    lines = (ran.stdout + ran.stderr).splitlines()
    counts = dict(line.split() for line in lines if len(line.split()) == 2)
    errors = {k: v for k, v in counts.items() if k.startswith("error_")}
    if ran.returncode != 0 or "done" not in lines or errors or not all(n in counts for n in names):
        raise RuntimeError(
            f"cost run failed (QEMU exit {ran.returncode}, errors {errors}): "
            f"{(ran.stdout + ran.stderr)[-300:]}"
        )
    ticks_per_instruction = (int(counts[f"spin{SPINS[1]}"]) - int(counts[f"spin{SPINS[0]}"])) / (
        2 * (SPINS[1] - SPINS[0])
    )
    expected = 2**ICOUNT_SHIFT * 25e6 / 1e9
    if abs(ticks_per_instruction - expected) > 1e-3 * expected:
        raise RuntimeError(
            f"calibration: {ticks_per_instruction} SysTick ticks per instruction, expected {expected}"
        )
    empty = int(counts["empty"])
    return {n: round((int(counts[n]) - empty) / ticks_per_instruction / len(cases)) for n in names}


def image_size(folder: Path, names=REAL_TIME) -> dict[str, dict[str, int]]:
    """Flash (text + data) and static RAM (data + bss) in bytes of an image calling only
    ``names``, for each build of IMAGE_FLAGS; startup code and vector table included, stack not."""
    folder = Path(folder).resolve()
    real = read_manifest(folder)["real"]
    sizes = {}
    with tempfile.TemporaryDirectory() as tmp:
        main = Path(tmp) / "image.c"
        main.write_text(image_source(folder, names))
        for build_name, flags in IMAGE_FLAGS.items():
            elf = Path(tmp) / f"{build_name}.elf"
            _link(folder, main, elf, real, flags, GC_FLAGS)
            out = subprocess.run(
                ["arm-none-eabi-size", str(elf)], capture_output=True, text=True, check=True
            ).stdout
            text, data, bss = (int(v) for v in out.splitlines()[1].split()[:3])
            sizes[build_name] = {"flash": text + data, "ram": data + bss}
    return sizes


def cost(arm: Arm, folder: Path) -> dict:
    """{"functions": {name: {"instructions": n}}, "image": {"speed"|"size": {"flash", "ram"}}}:
    the COUNTED functions, the image of the REAL_TIME ones."""
    sides = {side: cost_cases(arm, side=side) for side in DAMPED_SIDES}
    counts = instructions_per_call(folder, cost_cases(arm), COUNTED, sides=sides)
    return {"functions": {n: {"instructions": c} for n, c in counts.items()}, "image": image_size(folder)}


def report_markdown(report: dict) -> str:
    """report.md: per precision, the instructions per call and the real-time image's size."""
    text = [
        "# Cost of the real-time path on the target",
        "",
        "Instructions executed per call (QEMU -icount, the mean over 8 random cases with a 0/1 "
        "diagonal S, MIN_NORM unless /damped; @above and @below: 8 such cases whose selected rows' "
        "smallest singular value is above, or below, the damping threshold; libm included), and "
        "flash / static RAM in bytes of an image that "
        "calls only these functions (--gc-sections; startup code included, stack not), built for "
        "speed ("
        + " ".join(IMAGE_FLAGS["speed"])
        + ") and for size ("
        + " ".join(IMAGE_FLAGS["size"])
        + ").",
        "",
    ]
    for real in ("float", "double"):
        rows = {arm: r[real] for arm, r in report.items() if real in r}
        if not rows:
            continue
        names = list(next(iter(rows.values()))["functions"])
        text += [
            f"## {real} on the {TARGETS[real].cpu} (`{TARGETS[real].machine}`)",
            "",
            "| arm | " + " | ".join(names) + " | flash speed | flash size | RAM |",
            "|---|" + "---:|" * (len(names) + 3),
        ]
        for arm, r in rows.items():
            image = r["image"]
            text.append(
                f"| {arm} | "
                + " | ".join(str(r["functions"][n]["instructions"]) for n in names)
                + f" | {image['speed']['flash']} | {image['size']['flash']} | {image['speed']['ram']} |"
            )
        text.append("")
    return "\n".join(text)


def write_report(report: dict, out: Path) -> None:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.json").write_text(json.dumps(report, indent=2, sort_keys=True) + "\n")
    (out / "report.md").write_text(report_markdown(report))
