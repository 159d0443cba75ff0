"""Executing ST: one activation frame (a method's locals, the instance, the globals): name lookup, the
statements, and the calls of functions, FB instances, methods and the Beckhoff stubs."""

from __future__ import annotations

import contextlib
import copy
from typing import TYPE_CHECKING, Any

from magbot6d.plc.st_compile import _expr_fn, _list_fns, _ref_fn
from magbot6d.plc.st_errors import StError, StUndefined, StUnsupported, _Exit, _Return
from magbot6d.plc.st_types import (
    ArrayValue,
    Instance,
    Pointer,
    StructType,
    StructValue,
    get_item_any,
    native_attribute,
    set_item_any,
)

if TYPE_CHECKING:
    from magbot6d.plc.st_program import Pou, StProgram


class _Frame:
    """One activation: local variables (a method's), the instance, the globals."""

    __slots__ = ("instance", "local", "program", "scope")

    def __init__(self, program: StProgram, instance: Instance | None, local: StructValue, scope: Any) -> None:
        self.program = program
        self.instance = instance
        self.local = local
        self.scope = scope  # an extra namespace (a GVL while its own declarations are evaluated)

    # ------------------------------------------------------------------ names
    def lookup(self, key: str) -> tuple[Any, Any]:
        """(container, key) of a simple name."""
        if key in self.local.values:
            return self.local, key
        inst = self.instance
        if inst is not None and inst.vars is not self.local and key in inst.vars.values:
            return inst.vars, key
        if self.scope is not None and key in self.scope.values:
            return self.scope, key
        if key in self.program.globals:
            return self.program.globals, key
        raise StError(f"unknown name {key!r}")

    def ref(self, var: Any) -> tuple[Any, Any]:
        """(container, key) of a variable expression (an lvalue)."""
        return _ref_fn(var)(self)

    @staticmethod
    def _deref(pointer: Any) -> tuple[Any, Any]:
        if not isinstance(pointer, Pointer):
            raise StUndefined("dereference of a NULL pointer")
        return pointer.container, pointer.key

    # ------------------------------------------------------------------ statements
    def run_body(self, body: Any) -> None:
        if body is None:
            return
        with contextlib.suppress(_Return):
            self.run_list(body.statements if hasattr(body, "statements") else body)

    def run_list(self, statements: Any) -> None:
        if statements is None:
            return
        for fn in _list_fns(statements):
            fn(self)

    def execute(self, st: Any) -> None:
        kind = type(st).__name__
        if kind == "AssignmentStatement":
            value = self.eval(st.expression)
            for target in st.variables:
                container, key = self.ref(target)
                set_item_any(container, key, value)
        elif kind == "IfStatement":
            if self.truth(st.if_expression):
                self.run_list(st.statements)
                return
            for clause in st.else_ifs:
                if self.truth(clause.if_expression):
                    self.run_list(clause.statements)
                    return
            if st.else_clause is not None:
                self.run_list(st.else_clause.statements)
        elif kind == "ForStatement":
            container, key = self.ref(st.control)
            start, stop = self.eval(st.from_), self.eval(st.to)
            step = 1 if st.step is None else self.eval(st.step)
            if step == 0:
                raise StUndefined("FOR with step 0")
            set_item_any(container, key, start)
            try:
                while True:
                    i = get_item_any(container, key)
                    if (step > 0 and i > stop) or (step < 0 and i < stop):
                        break
                    self.run_list(st.statements)
                    set_item_any(container, key, get_item_any(container, key) + step)
            except _Exit:
                pass
        elif kind == "CaseStatement":
            value = self.eval(st.expression)
            for case in st.cases:
                for match in case.matches:
                    if self._case_match(match, value):
                        self.run_list(case.statements)
                        return
            if st.else_clause is not None:
                self.run_list(st.else_clause.statements)
        elif kind == "FunctionCallStatement":
            self.call(st)
        elif kind == "ReturnStatement":
            raise _Return()
        elif kind == "ExitStatement":
            raise _Exit()
        else:
            raise StUnsupported(f"statement {kind}")

    def _case_match(self, match: Any, value: Any) -> bool:
        if type(match).__name__ == "Subrange" or hasattr(match, "start"):
            return bool(self.eval(match.start) <= value <= self.eval(match.stop))
        return bool(self.eval(match) == value)

    def truth(self, expr: Any) -> bool:
        value = self.eval(expr)
        if not isinstance(value, bool):
            raise StError(f"condition {value!r} is not a BOOL")
        return value

    # ------------------------------------------------------------------ expressions
    def eval(self, expr: Any) -> Any:
        return _expr_fn(expr)(self)

    # ------------------------------------------------------------------ calls
    def _arguments(self, parameters: list[Any]) -> tuple[list[Any], dict[str, Any], list[tuple[str, Any]]]:
        positional: list[Any] = []
        named: dict[str, Any] = {}
        outputs: list[tuple[str, Any]] = []
        for p in parameters:
            pkind = type(p).__name__
            if pkind == "OutputParameterAssignment":
                outputs.append((str(p.name.name).lower(), p.value))
            elif p.name is None:
                positional.append(self.eval(p.value))
            else:
                named[str(p.name.name).lower()] = p
        return positional, named, outputs

    def call(self, node: Any) -> Any:
        if type(node).__name__ == "ChainedFunctionCall":
            target: Any = None
            result: Any = None
            for invocation in node.invocations:
                result = self._invoke(invocation, base=target)
                target = result
            return result
        return self._invoke(node, base=None)

    def _invoke(self, node: Any, base: Any) -> Any:
        name = node.name
        positional, named, outputs = self._arguments(list(node.parameters))
        kind = type(name).__name__
        if base is None and kind == "SimpleVariable":
            key = str(name.name).lower()
            if key in self.program.functions and not self._is_variable(key):
                return self.program.functions[key](*positional)
            inst = self.instance
            if inst is not None and key in inst.pou.methods and key not in self.local.values:
                return self._call_method(inst, inst.pou.methods[key], positional, named)
            container, k = self.lookup(key)
            target = get_item_any(container, k)
            return self._call_value(target, positional, named, outputs)
        # a method of an object: the last field is the method name
        if kind == "MultiElementVariable" and name.elements and type(name.elements[-1]).__name__ == "FieldSelector":
            method = str(name.elements[-1].field.name).lower()
            prefix = copy.copy(name)
            prefix.elements = list(name.elements[:-1])
            obj = self._value_with_base(prefix, base)
            result = self._call_member(obj, method, positional, named, node)
        elif kind == "SimpleVariable" and base is not None:
            result = self._call_member(base, str(name.name).lower(), positional, named, node)
        else:
            target = self._value_with_base(name, base)
            result = self._call_value(target, positional, named, outputs)
        if node.dereferenced:
            container, key = self._deref(result)
            return get_item_any(container, key)
        return result

    def _is_variable(self, key: str) -> bool:
        try:
            self.lookup(key)
        except StError:
            return False
        return True

    def _value_with_base(self, var: Any, base: Any) -> Any:
        if base is None:
            container, key = self.ref(var)
            return get_item_any(container, key)
        value = base
        kind = type(var).__name__
        first = var if kind == "SimpleVariable" else var.name
        value = get_item_any(value, str(first.name).lower())
        for element in getattr(var, "elements", []):
            if type(element).__name__ == "FieldSelector":
                value = get_item_any(value, str(element.field.name).lower())
            else:
                value = get_item_any(value, tuple(self.eval(s) for s in element.subscripts))
        return value

    def _call_member(self, obj: Any, method: str, positional: list[Any], named: dict[str, Any], node: Any) -> Any:
        if isinstance(obj, Instance):
            pou = obj.pou.methods.get(method)
            if pou is None:
                raise StError(f"{obj.pou.name} has no method {method!r}")
            return self._call_method(obj, pou, positional, named)
        if named:
            raise StUnsupported(f"named parameters to the stub method {method!r}")
        fn = native_attribute(obj, method)
        return fn(*positional)

    def _call_value(self, target: Any, positional: list[Any], named: dict[str, Any], outputs: list[Any]) -> Any:
        if isinstance(target, Instance):  # an FB call: inputs, body, outputs
            pou = target.pou
            for i, value in enumerate(positional):
                target.vars[pou.inputs[i]] = value
            for key, p in named.items():
                if key in pou.in_outs:
                    container, k = self.ref(p.value)
                    target.vars.values[key] = get_item_any(container, k)
                else:
                    target.vars[key] = self.eval(p.value)
            _Frame(self.program, target, target.vars, None).run_body(pou.body)
            for key, dest in outputs:
                container, k = self.ref(dest)
                set_item_any(container, k, target.vars[key])
            return None
        if callable(target):
            return target(*positional)
        raise StError(f"{target!r} is not callable")

    def _call_method(self, inst: Instance, pou: Pou, positional: list[Any], named: dict[str, Any]) -> Any:
        template = pou.__dict__.get("_template")
        if template is None:
            probe = StructValue(StructType(pou.name), {})
            self.program._declare_into(probe, pou.declarations)
            if pou.return_type is not None:
                t = self.program._type_of(pou.return_type, scope=None)
                probe.type.fields.append((pou.name, t))
                probe.values[pou.name.lower()] = t.default()
            template = (probe.type, probe.values)
            pou.__dict__["_template"] = template
        struct_type, values = template
        local = StructValue(struct_type, {k: _fresh(v) for k, v in values.items()})
        for i, value in enumerate(positional):
            local[pou.inputs[i]] = value
        for key, p in named.items():
            local[key] = self.eval(p.value)
        _Frame(self.program, inst, local, None).run_body(pou.body)
        return local.values.get(pou.name.lower())


def _fresh(value: Any) -> Any:
    """A new copy of a method's initial local value (locals start afresh in every call)."""
    if value.__class__ in (ArrayValue, StructValue):
        return copy.deepcopy(value)
    return value
