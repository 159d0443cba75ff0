"""ST operators and standard functions with TwinCAT's x64 arithmetic: integer literals, the binary operators
(64-bit intermediates, integer division towards zero, traps for division by 0), and the standard functions the
program calls (SQRT, SEL, LIMIT, the type conversions, LREAL_TO_* rounding half away from zero and trapping
values out of range)."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from magbot6d.plc.st_errors import StError, StUndefined, StUnsupported
from magbot6d.plc.st_types import _INT_RANGES, wrap_int


def _integer(text: str) -> int:
    text = text.replace("_", "")
    if "#" in text:
        base, digits = text.split("#", 1)
        return int(digits, int(base))
    return int(text)


def _binary(op: str, a: Any, b: Any) -> Any:
    if op in ("AND", "OR", "XOR", "AND_THEN", "OR_ELSE"):
        if isinstance(a, bool) and isinstance(b, bool):
            return {"AND": a and b, "AND_THEN": a and b, "OR": a or b, "OR_ELSE": a or b, "XOR": a != b}[op]
        if isinstance(a, bool) or isinstance(b, bool):
            raise StError(f"{op} of a BOOL and a number")
        return {"AND": a & b, "OR": a | b, "XOR": a ^ b}[op]
    if isinstance(a, bool) or isinstance(b, bool):
        if op in ("=", "<>"):
            return (a == b) if op == "=" else (a != b)
        raise StError(f"arithmetic {op} on a BOOL")
    if op == "+":
        return a + b
    if op == "-":
        return a - b
    if op == "*":
        return a * b
    if op == "/":
        if b == 0:
            raise StUndefined("division by zero")
        if isinstance(a, int) and isinstance(b, int):
            q = abs(a) // abs(b)
            return q if (a >= 0) == (b >= 0) else -q
        return a / b
    if op == "MOD":
        if b == 0:
            raise StUndefined("MOD 0")
        if not (isinstance(a, int) and isinstance(b, int)):
            raise StError("MOD of an LREAL")
        return int(math.fmod(a, b))
    if op == "**":
        return float(a) ** float(b)
    if op == "=":
        return a == b
    if op == "<>":
        return a != b
    if op == "<":
        return a < b
    if op == ">":
        return a > b
    if op == "<=":
        return a <= b
    if op == ">=":
        return a >= b
    raise StUnsupported(f"operator {op}")


def _binary_fn(op: str) -> Callable[[Any, Any], Any]:
    fast = {
        "+": lambda a, b: a + b,
        "-": lambda a, b: a - b,
        "*": lambda a, b: a * b,
        "=": lambda a, b: a == b,
        "<>": lambda a, b: a != b,
        "<": lambda a, b: a < b,
        ">": lambda a, b: a > b,
        "<=": lambda a, b: a <= b,
        ">=": lambda a, b: a >= b,
    }
    if op in fast:
        plain = fast[op]

        def checked(a: Any, b: Any) -> Any:
            if (a.__class__ is bool or b.__class__ is bool) and op not in ("=", "<>"):
                raise StError(f"arithmetic {op} on a BOOL")
            return plain(a, b)

        return checked
    return lambda a, b: _binary(op, a, b)


# ---------------------------------------------------------------------------------------------- functions
def _real_to_int(type_name: str) -> Callable[[Any], int]:
    low, high = _INT_RANGES[type_name]

    def convert(value: Any) -> int:
        x = float(value)
        if not math.isfinite(x):
            raise StUndefined(f"LREAL_TO_{type_name}({x}) of a non-finite value")
        # TwinCAT rounds to the nearest integer (halves away from zero)
        n = math.floor(abs(x) + 0.5) * (1 if x >= 0 else -1)
        if not low <= n <= high:
            raise StUndefined(f"LREAL_TO_{type_name}({x}) outside the range of {type_name}")
        return n

    return convert


def _to(type_name: str) -> Callable[[Any], Any]:
    if type_name in ("REAL", "LREAL"):
        return lambda v: float(v)
    if type_name == "BOOL":
        return lambda v: bool(v)
    as_int = _real_to_int(type_name)

    def convert(value: Any) -> int:
        if isinstance(value, float):
            return as_int(value)
        return wrap_int(int(value), type_name)

    return convert


def _sqrt(x: float) -> float:
    if not x >= 0.0:
        raise StUndefined(f"SQRT({x})")
    return math.sqrt(x)


def _sel(g: bool, in0: Any, in1: Any) -> Any:
    if not isinstance(g, bool):
        raise StError("SEL needs a BOOL selector")
    return in1 if g else in0


def _builtin_functions() -> dict[str, Callable[..., Any]]:
    functions: dict[str, Callable[..., Any]] = {
        "sqrt": _sqrt,
        "abs": abs,
        "min": min,
        "max": max,
        "sin": math.sin,
        "cos": math.cos,
        "tan": math.tan,
        "atan": math.atan,
        "exp": math.exp,
        "sel": _sel,
        "limit": lambda mn, x, mx: max(mn, min(x, mx)),
        "trunc": lambda x: int(x),
    }
    names = [*_INT_RANGES, "REAL", "LREAL", "BOOL"]
    for target in names:
        functions[f"to_{target.lower()}"] = _to(target)
        for source in names:
            if source != target:
                functions[f"{source.lower()}_to_{target.lower()}"] = _to(target)
    return functions
