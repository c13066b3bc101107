"""Safe arithmetic expressions of arm files (``pi/2``, ``-0.5*pi + 0.1``).

A string in an arm file is data. It is parsed with :mod:`ast` (parsing, not
evaluation) and only these nodes are accepted: numbers, the name ``pi``, the
binary operators ``+ - * /``, unary ``+``/``-`` and parentheses. Accepted trees
are rebuilt as exact sympy expressions (numbers as rationals, ``pi`` as
``sympy.pi``) and rounded once to the nearest double.

An angle may end with a unit that applies to the whole expression: ``-90 deg``,
``(180 - 30) deg``, ``pi/2 rad``. Radians are the default; ``deg`` is multiplied by
``pi/180`` exactly, before the rounding.
"""

from __future__ import annotations

import ast
import math
import operator
import re
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import sympy

# sympy is imported on the first expression, not with the module: a command that reads no
# expression (a URDF, a refused option) starts without it.
_BINARY = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv}
MAX_LENGTH = 200
_UNIT = re.compile(r"^(?P<expr>.*?)\s*(?<![A-Za-z_])(?P<unit>deg|rad)\s*$", re.S)


class ExpressionError(ValueError):
    """The text is not an accepted arithmetic expression."""


def to_sympy(text: str) -> sympy.Expr:
    """Parse ``text`` into an exact sympy expression, refusing anything but arithmetic."""
    import sympy

    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"expression longer than {MAX_LENGTH} characters")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"not an arithmetic expression: {text!r}") from exc
    return _build(tree.body, text, sympy)


def _build(node: ast.AST, text: str, sympy) -> sympy.Expr:
    if isinstance(node, ast.Constant) and type(node.value) in (int, float):
        return sympy.Rational(repr(node.value))
    if isinstance(node, ast.Name) and node.id == "pi":
        return sympy.pi
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        inner = _build(node.operand, text, sympy)
        return -inner if isinstance(node.op, ast.USub) else inner
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        left, right = _build(node.left, text, sympy), _build(node.right, text, sympy)
        if isinstance(node.op, ast.Div) and right == 0:
            raise ExpressionError(f"division by zero in {text!r}")
        return _BINARY[type(node.op)](left, right)
    raise ExpressionError(
        f"{text!r}: only numbers, pi, + - * / and parentheses are allowed " f"(found {type(node).__name__})"
    )


def evaluate(text: str, units: bool = False) -> tuple[float, str | None]:
    """The double nearest to the exact value of ``text``, and its unit (``deg``, ``rad`` or
    None when none is written). ``units=False`` (a length, a mass) refuses a unit."""
    import sympy

    match = _UNIT.match(text)
    unit = match["unit"] if match else None
    if unit is not None and not units:
        raise ExpressionError(f"{text!r}: a unit ({unit}) is allowed only on angles")
    scale = {"deg": sympy.pi / 180, "rad": sympy.Integer(1), None: sympy.Integer(1)}[unit]
    exact = to_sympy(match["expr"]) * scale if match else to_sympy(text)
    value = float(sympy.N(exact, 30))
    if not math.isfinite(value):
        raise ExpressionError(f"{text!r} is not finite")
    return value, unit
