"""Numbers in a scenario file: a float, or an expression of pi such as ``"2*pi/9"``.

Angles in the paper are fractions of pi; a scenario may write them so. Only numbers, ``pi``,
``+ - * / **`` and parentheses are evaluated (an ``ast`` walk, never ``eval``).
"""

from __future__ import annotations

import ast
import math
import operator
from typing import Any

_OPS = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.Pow: operator.pow,
    ast.USub: operator.neg,
    ast.UAdd: operator.pos,
}


def _evaluate(node: ast.AST) -> float:
    if isinstance(node, ast.Constant) and isinstance(node.value, int | float):
        return float(node.value)
    if isinstance(node, ast.Name) and node.id == "pi":
        return math.pi
    if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
        return _OPS[type(node.op)](_evaluate(node.left), _evaluate(node.right))
    if isinstance(node, ast.UnaryOp) and type(node.op) in _OPS:
        return _OPS[type(node.op)](_evaluate(node.operand))
    raise ValueError


def parse_number(value: Any) -> Any:
    """Turn ``"2*pi/9"`` and the like into a float; leave other values to the type check."""
    if isinstance(value, str):
        try:
            return _evaluate(ast.parse(value, mode="eval").body)
        except (SyntaxError, ValueError, ZeroDivisionError):
            raise ValueError(
                f"expected a number or an expression of pi such as 'pi/3', got {value!r}"
            ) from None
    if isinstance(value, bool):
        raise ValueError(f"expected a number, got {value!r}")
    return value
