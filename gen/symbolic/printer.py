"""Stage 3b: print a CasADi SX function as one static C99 function.

CasADi builds, differentiates and simplifies the expression graph and sorts it
into an instruction list (with common subexpressions shared). This printer
walks that list and writes straight-line C: row-major dense arrays in and out,
scalar locals, no allocation, no globals, no branches. CasADi's own
``CodeGenerator`` is not used because its output carries external-linkage
boilerplate and unused parameters that fail ``-Wextra -Werror``.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass

import casadi as ca
import numpy as np

_UNARY = {
    ca.OP_ASSIGN: "{0}",
    ca.OP_NEG: "-{0}",
    ca.OP_SQ: "{0}*{0}",
    ca.OP_TWICE: "{0}+{0}",
    ca.OP_INV: "1/{0}",
    ca.OP_SIN: "sin({0})",
    ca.OP_COS: "cos({0})",
    ca.OP_TAN: "tan({0})",
    ca.OP_SQRT: "sqrt({0})",
    ca.OP_EXP: "exp({0})",
    ca.OP_LOG: "log({0})",
    ca.OP_FABS: "fabs({0})",
    ca.OP_ASIN: "asin({0})",
    ca.OP_ACOS: "acos({0})",
    ca.OP_ATAN: "atan({0})",
}
_BINARY = {
    ca.OP_ADD: "{0}+{1}",
    ca.OP_SUB: "{0}-{1}",
    ca.OP_MUL: "{0}*{1}",
    ca.OP_DIV: "{0}/{1}",
    ca.OP_POW: "pow({0},{1})",
    ca.OP_CONSTPOW: "pow({0},{1})",
    ca.OP_ATAN2: "atan2({0},{1})",
    ca.OP_FMIN: "fmin({0},{1})",
    ca.OP_FMAX: "fmax({0},{1})",
}


@functools.lru_cache(maxsize=None)
def _libm(form: str, single: bool) -> str:
    """``sin({0})`` -> ``sinf({0})`` for float code."""
    return re.sub(r"\b([a-z0-9]+)\(", r"\1f(", form) if single else form


@dataclass(frozen=True)
class Port:
    name: str
    rows: int
    cols: int

    @property
    def size(self) -> int:
        return self.rows * self.cols


@dataclass(frozen=True)
class Kernel:
    """One printed symbolic function: ``static void <c_name>(inputs..., outputs...)``."""

    c_name: str
    doc: str
    inputs: tuple[Port, ...]
    outputs: tuple[Port, ...]
    n_operations: int
    source: str


def literal(value: float, single: bool = False) -> str:
    """A C literal of ``value``: shortest round-trip double, or float with an ``f`` suffix."""
    if single:
        value = float(np.float32(value))
        text = repr(float(value))  # exact in double, so it parses to the same float
    else:
        text = repr(float(value))
    if text in ("inf", "-inf", "nan"):
        raise ValueError(f"non-finite constant {text} in a symbolic expression")
    return text + "f" if single else text


def hex_literal(value: float, single: bool = False) -> str:
    """An exact C99 hexadecimal floating literal (with ``f`` and rounded to float if ``single``)."""
    return float(np.float32(value)).hex() + "f" if single else float(value).hex()


def _ports(function: ca.Function, count, name, sparsity) -> tuple[Port, ...]:
    return tuple(Port(name(i), sparsity(i).size1(), sparsity(i).size2()) for i in range(count))


def _row_major(sparsity: ca.Sparsity) -> list[int]:
    """The row-major index of each structural nonzero (CasADi stores them column-major)."""
    rows, cols = sparsity.get_triplet()
    return [r * sparsity.size2() + c for r, c in zip(rows, cols)]


def _instructions(function: ca.Function) -> list[tuple[int, list[int], list[int]]]:
    """(operation, inputs, outputs) of every instruction, read from CasADi once (each read is a
    call through the Python binding, which is most of the printing time of a big kernel)."""
    return [
        (function.instruction_id(k), function.instruction_input(k), function.instruction_output(k))
        for k in range(function.n_instructions())
    ]


def _sin_cos_pairs(instructions) -> dict[int, int]:
    """Instruction -> the instruction that wrote its argument, for every sin and cos whose
    argument (the same value, not just the same work variable, which CasADi reuses) has both."""
    writer, seen, argument = {}, {}, {}
    for k, (op, args, res) in enumerate(instructions):
        if op in (ca.OP_SIN, ca.OP_COS):
            value = writer.get(args[0])
            argument[k] = value
            seen.setdefault(value, set()).add(op)
        if op != ca.OP_OUTPUT:
            for r in res:
                writer[r] = k
    return {k: v for k, v in argument.items() if v is not None and len(seen[v]) == 2}


def print_kernel(function: ca.Function, c_name: str, doc: str, real: str, single: bool) -> Kernel:
    """``single``: print float literals and libm's float functions (sinf, ...), so no
    arithmetic is silently promoted to double.

    The sine and cosine of one value are computed together by ``sin_cos`` (templates/
    runtime/sin_cos.c: one argument reduction for both, cheaper than libm's two calls on a
    microcontroller): at the first of the two, into ``s<k>`` and ``c<k>``, k the instruction that
    wrote the argument; the second only reads its half."""
    inputs = _ports(function, function.n_in(), function.name_in, function.sparsity_in)
    outputs = _ports(function, function.n_out(), function.name_out, function.sparsity_out)
    lines, work, reads = [], set(), set()
    instructions = _instructions(function)
    pairs, paired = _sin_cos_pairs(instructions), []
    in_index = [_row_major(function.sparsity_in(i)) for i in range(function.n_in())]
    out_index = [_row_major(function.sparsity_out(i)) for i in range(function.n_out())]
    for k, (op, args, res) in enumerate(instructions):
        if k in pairs:
            value = pairs[k]
            if value not in paired:
                paired.append(value)
                lines.append(f"sin_cos(w{args[0]}, &s{value}, &c{value});")
            lines.append(f"w{res[0]} = {'s' if op == ca.OP_SIN else 'c'}{value};")
            work.add(res[0])
            continue
        if op == ca.OP_INPUT:
            lines.append(f"w{res[0]} = {inputs[args[0]].name}[{in_index[args[0]][args[1]]}];")
            reads.add(args[0])
        elif op == ca.OP_OUTPUT:
            lines.append(f"{outputs[res[0]].name}[{out_index[res[0]][res[1]]}] = w{args[0]};")
            continue
        elif op == ca.OP_CONST:
            lines.append(f"w{res[0]} = {literal(function.instruction_constant(k), single)};")
        elif op in _UNARY:
            lines.append(f"w{res[0]} = {_libm(_UNARY[op], single).format(f'w{args[0]}')};")
        elif op in _BINARY:
            lines.append(f"w{res[0]} = {_libm(_BINARY[op], single).format(f'w{args[0]}', f'w{args[1]}')};")
        else:
            raise NotImplementedError(f"{c_name}: CasADi operation {op} has no C form in this printer")
        work.add(res[0])
    params = [f"const {real} *{p.name}" for p in inputs] + [f"{real} *{p.name}" for p in outputs]
    body = []
    names = [f"w{i}" for i in sorted(work)]
    names += [f"{half}{value}" for value in paired for half in "sc"]
    for start in range(0, len(names), 12):
        body.append(f"{real} {', '.join(names[start:start + 12])};")
    body += [
        f"(void){p.name}; /* this arm's result does not depend on {p.name} */"
        for i, p in enumerate(inputs)
        if i not in reads
    ]
    for i, p in enumerate(outputs):
        # Structural zeros are not in the instruction list: set them (only them: each entry is
        # written once, which spares a microcontroller a store per entry).
        written = set(out_index[i])
        zeros = [e for e in range(p.size) if e not in written]
        if len(zeros) == p.size:
            body.append(f"for (int i = 0; i < {p.size}; ++i) {p.name}[i] = 0;")
        else:
            body += [f"{p.name}[{e}] = 0;" for e in zeros]
    body += lines
    source = (
        f"/* {doc} ({function.n_instructions()} instructions) */\n"
        # NOINLINE: a kernel's temporaries stay out of its caller's frame (the caller's own
        # callees, e.g. the damped map's SVD, would otherwise stack on top of them).
        f"static NOINLINE void {c_name}({', '.join(params)})\n{{\n"
        + "".join(f"  {line}\n" for line in body)
        + "}\n"
    )
    return Kernel(c_name, doc, inputs, outputs, function.n_instructions(), source)
