"""Stack and code size of generated C, measured by the compiler that builds it.

Stack: GCC's ``-fcallgraph-info=su`` gives every function's frame ("static", or
"dynamic,bounded" with its bound) and its calls; the worst case of a public function is its
frame plus the worst of its callees, over the (acyclic) call graph. libm's own frames are
not included. Code size: ``size`` of the object.

codegen writes the host compiler's figures into :data:`REPORT` beside the sources, not into
them: they depend on the compiler, and the sources must be the same on every machine.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

from . import build
from .build import BuildError

REPORT = "footprint.json"

_NODE = re.compile(r'node: \{ title: "(?P<title>[^"]+)" label: "(?P<label>[^"]+)"')
_EDGE = re.compile(r'edge: \{ sourcename: "(?P<source>[^"]+)" targetname: "(?P<target>[^"]+)"')
_FRAME = re.compile(r"\\n(\d+) bytes \((static|dynamic|dynamic,bounded)\)")


class FootprintError(BuildError):
    """The code could not be compiled for measuring, or its call graph has a frame of
    unbounded size."""


def worst_stack(callgraph: str, functions: list[str]) -> dict[str, int]:
    """Worst-case stack bytes of each named function, from a ``-fcallgraph-info=su`` file."""
    frames, calls = {}, {}
    for m in _NODE.finditer(callgraph):
        name = m["label"].split("\\n")[0]
        frame = _FRAME.search(m["label"])
        if frame is not None:
            if frame[2] == "dynamic":  # "dynamic,bounded" reports its bound, which is what we want
                raise FootprintError(f"{name} has a frame of unbounded dynamic size")
            frames[m["title"]] = (name, int(frame[1]))
    for m in _EDGE.finditer(callgraph):
        calls.setdefault(m["source"], set()).add(m["target"])
    memo: dict[str, int] = {}

    def depth(title: str) -> int:
        if title not in memo:
            own = frames.get(title, (title, 0))[1]  # 0: a libm or builtin function
            memo[title] = own + max((depth(t) for t in calls.get(title, ())), default=0)
        return memo[title]

    by_name = {name: title for title, (name, _) in frames.items()}
    missing = [f for f in functions if f not in by_name]
    if missing:
        raise FootprintError(f"no call-graph entry for {missing}")
    return {f: depth(by_name[f]) for f in functions}


def measure(
    compiler: list[str],
    source: Path,
    functions: list[str],
    binutils_prefix: str = "",
    keep: Path | None = None,
    analysis=(),
) -> dict:
    """Compile ``source`` to an object with ``compiler`` (command and flags): worst stack per
    function, section sizes, the undefined symbols (what it needs from outside) and any
    writable data or bss symbol (mutable static state). The worst stack is over the functions
    not in ``analysis`` (those the manifest marks as analysis code, kept out of the real-time
    path: the sampled-data poles); theirs is reported apart, as ``analysis_stack_bytes``.
    ``keep``: where to copy the object, for a caller that links it (``-fcallgraph-info`` only
    writes the call graph beside it; the code is the same as without it)."""
    with tempfile.TemporaryDirectory() as tmp:
        obj = Path(tmp) / "unit.o"
        command = [*compiler, "-c", str(Path(source).resolve()), "-o", str(obj), "-fcallgraph-info=su"]
        result = subprocess.run(command, capture_output=True, text=True, cwd=tmp)
        if result.returncode != 0:
            raise FootprintError(f"{' '.join(command)}\n{result.stderr}")
        stack = worst_stack((Path(tmp) / "unit.ci").read_text(), functions)
        sizes = _tool(f"{binutils_prefix}size", obj)
        symbols = [line.split() for line in _tool(f"{binutils_prefix}nm", obj).splitlines()]
        if keep is not None:
            shutil.copyfile(obj, keep)
    text, data, bss = (int(v) for v in sizes.splitlines()[1].split()[:3])
    real_time = {f: b for f, b in stack.items() if f not in analysis}
    worst = max(real_time, key=real_time.get)
    return {
        "stack_bytes": stack,
        "worst_stack_bytes": stack[worst],
        "worst_stack_function": worst,
        "analysis_stack_bytes": max((stack[f] for f in analysis), default=0),
        "code_bytes": text,
        "data_bytes": data,
        "bss_bytes": bss,
        "undefined": sorted({s[-1] for s in symbols if s[-2] == "U"}),
        "mutable": sorted({s[-1] for s in symbols if len(s) == 3 and s[1] in "dDbB"}),
    }


def _tool(tool: str, obj: Path) -> str:
    return subprocess.run([tool, str(obj)], capture_output=True, text=True, check=True).stdout


def compiler_id(cc: str) -> str:
    version = subprocess.run(
        [cc, "-dumpfullversion"], capture_output=True, text=True, check=True
    ).stdout.strip()
    machine = subprocess.run([cc, "-dumpmachine"], capture_output=True, text=True, check=True).stdout.strip()
    return f"{Path(cc).name} {version} {machine}"


def report(folder: Path, spec: dict, keep: Path | None = None) -> dict:
    """The footprint of the library in ``folder`` (its manifest ``spec``), measured with the
    host compiler and the library's own flags: the content of :data:`REPORT`. ``keep``: where
    to copy the measured object, which :func:`hybridgen.kit.build.link_library` turns into the
    library (codegen compiles the source once)."""
    cc = build.compiler()
    flags = build.library_flags()
    name = spec["name"]
    functions = [f"{name}_{f['name']}" for f in spec["functions"]]
    measured = measure(
        [cc, *flags], Path(folder) / f"{name}.c", functions, keep=keep, analysis=analysis_functions(spec)
    )
    return {"compiler": compiler_id(cc), "flags": " ".join(flags), **measured}


def analysis_functions(spec: dict) -> list[str]:
    """The C names of the functions a manifest marks as analysis code (not real-time)."""
    return [f"{spec['name']}_{f['name']}" for f in spec["functions"] if f.get("analysis")]


def read_report(folder: str | Path) -> dict:
    """The :data:`REPORT` codegen wrote into ``folder``."""
    return json.loads((Path(folder) / REPORT).read_text())
