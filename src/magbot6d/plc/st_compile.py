"""ST expressions and statements compiled to Python closures of the activation frame (cached per parse-tree
node): variable references to (container, key) cells, expressions to values, assignments, IF and FOR to
statements; the other statements run through :meth:`magbot6d.plc.st_frame._Frame.execute`."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from magbot6d.plc.st_errors import StError, StUndefined, StUnsupported, _Exit
from magbot6d.plc.st_operators import _binary_fn, _integer
from magbot6d.plc.st_types import Pointer, StructValue, get_item_any, set_item_any

if TYPE_CHECKING:
    from magbot6d.plc.st_frame import _Frame

_REFS: dict[int, tuple[Any, Callable[[_Frame], tuple[Any, Any]]]] = {}
_EXPRS: dict[int, tuple[Any, Callable[[_Frame], Any]]] = {}


def _deref_cell(pointer: Any) -> tuple[Any, Any]:
    if not isinstance(pointer, Pointer):
        raise StUndefined("dereference of a NULL pointer")
    return pointer.container, pointer.key


def _ref_fn(var: Any) -> Callable[[_Frame], tuple[Any, Any]]:
    """The variable expression ``var`` compiled to a function frame -> (container, key) (cached per node)."""
    cached = _REFS.get(id(var))
    if cached is not None and cached[0] is var:
        return cached[1]
    kind = type(var).__name__
    fn: Callable[[_Frame], tuple[Any, Any]]
    if kind == "SimpleVariable":
        key = str(var.name).lower()
        if var.dereferenced:

            def fn(f: _Frame) -> tuple[Any, Any]:
                return _deref_cell(get_item_any(*f.lookup(key)))

        else:

            def fn(f: _Frame) -> tuple[Any, Any]:
                return f.lookup(key)

    elif kind == "MultiElementVariable":
        base = _ref_fn(var.name)
        steps: list[tuple[bool, Any, bool]] = []
        for element in var.elements:
            ekind = type(element).__name__
            if ekind == "FieldSelector":
                steps.append((True, str(element.field.name).lower(), bool(element.dereferenced)))
            elif ekind == "SubscriptList":
                steps.append((False, [_expr_fn(e) for e in element.subscripts], bool(element.dereferenced)))
            else:
                raise StUnsupported(f"variable element {ekind}")
        deref_all = bool(var.dereferenced) and not steps

        def fn(f: _Frame) -> tuple[Any, Any]:
            c, k = base(f)
            if deref_all:
                return _deref_cell(get_item_any(c, k))
            for is_field, arg, deref in steps:
                value = get_item_any(c, k)
                if is_field:
                    c, k = value, arg
                else:
                    c, k = value, tuple([e(f) for e in arg])
                if deref:
                    c, k = _deref_cell(get_item_any(c, k))
            return c, k

    else:
        raise StUnsupported(f"variable {kind}")
    _REFS[id(var)] = (var, fn)
    return fn


def _expr_fn(expr: Any) -> Callable[[_Frame], Any]:
    """The expression compiled to a function frame -> value (cached per node)."""
    cached = _EXPRS.get(id(expr))
    if cached is not None and cached[0] is expr:
        return cached[1]
    kind = type(expr).__name__
    fn: Callable[[_Frame], Any]
    if kind in ("SimpleVariable", "MultiElementVariable"):
        ref = _ref_fn(expr)

        def fn(f: _Frame) -> Any:
            return get_item_any(*ref(f))

    elif kind in ("Integer", "Real", "Boolean"):
        if kind == "Integer":
            constant: Any = _integer(str(expr.value))
        elif kind == "Real":
            constant = float(str(expr.value).replace("_", ""))
        else:
            constant = str(expr.value).upper() == "TRUE"

        def fn(f: _Frame) -> Any:
            return constant

    elif kind == "ParenthesizedExpression":
        fn = _expr_fn(expr.expr)
    elif kind == "UnaryOperation":
        inner = _expr_fn(expr.expr)
        op = str(expr.op).upper()
        if op == "-":

            def fn(f: _Frame) -> Any:
                return -inner(f)

        elif op == "NOT":

            def fn(f: _Frame) -> Any:
                value = inner(f)
                return (not value) if isinstance(value, bool) else ~value

        else:
            raise StUnsupported(f"unary {op}")
    elif kind == "BinaryOperation":
        left, right = _expr_fn(expr.left), _expr_fn(expr.right)
        apply = _binary_fn(str(expr.op).upper())

        def fn(f: _Frame) -> Any:
            return apply(left(f), right(f))

    elif kind in ("FunctionCall", "ChainedFunctionCall"):

        def fn(f: _Frame) -> Any:
            return f.call(expr)

    else:
        raise StUnsupported(f"expression {kind}")
    _EXPRS[id(expr)] = (expr, fn)
    return fn


_LISTS: dict[int, tuple[Any, list[Callable[[_Frame], None]]]] = {}


def _list_fns(statements: Any) -> list[Callable[[_Frame], None]]:
    """A statement list compiled to functions of the frame (cached per node)."""
    cached = _LISTS.get(id(statements))
    if cached is not None and cached[0] is statements:
        return cached[1]
    items = statements.statements if hasattr(statements, "statements") else statements
    fns = [_stmt_fn(st) for st in items]
    _LISTS[id(statements)] = (statements, fns)
    return fns


def _stmt_fn(st: Any) -> Callable[[_Frame], None]:
    """One statement compiled (assignments, IF and FOR; the rest through :meth:`_Frame.execute`)."""
    kind = type(st).__name__
    if kind == "AssignmentStatement" and len(st.variables) == 1:
        target, value = _ref_fn(st.variables[0]), _expr_fn(st.expression)

        def assign(f: _Frame) -> None:
            v = value(f)
            container, key = target(f)
            if container.__class__ is StructValue:
                if key not in container.values:
                    raise StError(f"{container.type.name} has no member {key!r}")
                container.values[key] = container.type.field_type(key).coerce(v)
            else:
                set_item_any(container, key, v)

        return assign
    if kind == "IfStatement":
        branches = [(_expr_fn(st.if_expression), st.statements)]
        branches += [(_expr_fn(c.if_expression), c.statements) for c in st.else_ifs]
        otherwise = st.else_clause.statements if st.else_clause is not None else None

        def if_(f: _Frame) -> None:
            for condition, body in branches:
                value = condition(f)
                if value is True:
                    if body is not None:
                        for fn in _list_fns(body):
                            fn(f)
                    return
                if value is not False:
                    raise StError(f"condition {value!r} is not a BOOL")
            if otherwise is not None:
                for fn in _list_fns(otherwise):
                    fn(f)

        return if_
    if kind == "ForStatement":
        control, start, stop = _ref_fn(st.control), _expr_fn(st.from_), _expr_fn(st.to)
        step_fn = None if st.step is None else _expr_fn(st.step)
        body = st.statements

        def for_(f: _Frame) -> None:
            container, key = control(f)
            first, last = start(f), stop(f)
            step = 1 if step_fn is None else step_fn(f)
            if step == 0:
                raise StUndefined("FOR with step 0")
            set_item_any(container, key, first)
            fns = _list_fns(body)
            try:
                while True:
                    i = get_item_any(container, key)
                    if (step > 0 and i > last) or (step < 0 and i < last):
                        break
                    for fn in fns:
                        fn(f)
                    set_item_any(container, key, get_item_any(container, key) + step)
            except _Exit:
                pass

        return for_

    def other(f: _Frame) -> None:
        f.execute(st)

    return other
