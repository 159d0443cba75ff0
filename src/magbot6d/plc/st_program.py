"""An ST program: its sources loaded together (POUs, struct DUTs, GVLs), its declarations turned into types and
initial values, its PROGRAM instances, and the entry points that run a cycle or call an FB."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from magbot6d.plc.st_errors import StError, StUnsupported, _Pending
from magbot6d.plc.st_frame import _Frame
from magbot6d.plc.st_operators import _builtin_functions
from magbot6d.plc.st_parse import parse_st
from magbot6d.plc.st_types import (
    _ELEMENTARY_SIZE,
    ArrayType,
    ArrayValue,
    Elementary,
    Instance,
    NativeType,
    PointerType,
    StructType,
    StructValue,
    StType,
)


@dataclass
class Pou:
    """A FUNCTION_BLOCK, PROGRAM or FUNCTION with its methods."""

    name: str
    kind: str  # "FUNCTION_BLOCK", "PROGRAM", "METHOD", "FUNCTION"
    declarations: list[Any]
    body: Any
    methods: dict[str, Pou] = field(default_factory=dict)
    return_type: Any = None
    inputs: list[str] = field(default_factory=list)
    in_outs: list[str] = field(default_factory=list)
    source: str = ""


_BLOCK_KINDS = {
    "InputDeclarations": "input",
    "OutputDeclarations": "output",
    "InputOutputDeclarations": "in_out",
    "VariableDeclarations": "var",
    "TemporaryVariableDeclarations": "var",
    "StaticDeclarations": "var",
    "MethodInstanceVariableDeclarations": "var",
}


class StProgram:
    """A set of ST sources (DUTs, GVLs, POUs) loaded together: types, globals, program instances.

    Args:
        sources: ST sources: paths (a GVL takes its name from its file, as in TwinCAT), (name, text) pairs or
            texts.
        natives: Beckhoff type name -> factory of a stub instance (a Python object whose attributes and methods
            the ST uses); ``None`` as factory: an interface or handle that is 0 until assigned.
        constants: namespace name -> {member: value} for enumerations of the Beckhoff libraries.
    """

    def __init__(
        self,
        sources: Iterable[str | Path | tuple[str, str]],
        *,
        natives: dict[str, Callable[[], Any] | None] | None = None,
        native_structs: dict[str, list[tuple[str, str]]] | None = None,
        constants: dict[str, dict[str, Any]] | None = None,
    ) -> None:
        self.types: dict[str, StType] = {}
        self.pous: dict[str, Pou] = {}
        self.globals: dict[str, Any] = {}
        self._gvl_decls: list[tuple[str, Any]] = []
        self._struct_decls: list[Any] = []
        self._natives = {k.lower(): v for k, v in (natives or {}).items()}
        for name, members in (constants or {}).items():
            ns = StructValue(StructType(name, [(k, Elementary("DINT")) for k in members]), {})
            ns.values = {k.lower(): v for k, v in members.items()}
            self.globals[name.lower()] = ns
        for name, fields_ in (native_structs or {}).items():
            self.types[name.lower()] = StructType(name, [(f, Elementary(t)) for f, t in fields_])
        self.functions: dict[str, Callable[..., Any]] = dict(_builtin_functions())
        self._resolved: set[str] = set()
        for source in sources:
            if isinstance(source, tuple):
                name, text = source
            elif isinstance(source, Path):
                name, text = source.stem, source.read_text(encoding="utf-8")
            else:
                name, text = "", source
            self._load(name, text)
        self._build_globals()
        self.instances: dict[str, Instance] = {}
        for pou in self.pous.values():
            if pou.kind == "PROGRAM":
                self.instances[pou.name.lower()] = Instance(pou, self)
                self.globals[pou.name.lower()] = self.instances[pou.name.lower()]

    # ------------------------------------------------------------------ loading
    def _load(self, name: str, text: str) -> None:
        code = parse_st(text, name)
        owner: Pou | None = None
        for item in code.items:
            kind = type(item).__name__
            if kind == "DataTypeDeclaration":
                decl = item.declaration
                if type(decl).__name__ != "StructureTypeDeclaration":
                    raise StUnsupported(f"type declaration {type(decl).__name__}")
                self._struct_decls.append(decl)
                self.types[str(decl.name).lower()] = StructType(str(decl.name))
            elif kind == "GlobalVariableDeclarations":
                # a plain .st GVL has no name in the source: the file's name is the GVL's (as in TwinCAT)
                self._gvl_decls.append((str(item.name) if item.name else name, item))
            elif kind in ("FunctionBlock", "Program", "Function"):
                pou = Pou(str(item.name), _KIND_NAMES[kind], list(item.declarations), item.body, source=text)
                pou.return_type = getattr(item, "return_type", None)
                self._note_parameters(pou)
                self.pous[pou.name.lower()] = pou
                owner = pou if kind == "FunctionBlock" else None
            elif kind == "Method":
                if owner is None:
                    raise StError(f"METHOD {item.name} outside a FUNCTION_BLOCK")
                method = Pou(str(item.name), "METHOD", list(item.declarations), item.body, source=text)
                method.return_type = item.return_type
                self._note_parameters(method)
                owner.methods[method.name.lower()] = method
            else:
                raise StUnsupported(f"top-level {kind}")

    @staticmethod
    def _note_parameters(pou: Pou) -> None:
        for block in pou.declarations:
            kind = _BLOCK_KINDS.get(type(block).__name__)
            if kind in ("input", "in_out"):
                for decl in block.items:
                    for var in decl.variables:
                        (pou.inputs if kind == "input" else pou.in_outs).append(str(var.variable.name).lower())

    def _build_globals(self) -> None:
        """GVL constants first (struct bounds use them), then the structs, then the GVL variables."""
        blocks: list[tuple[StructValue, Any, bool]] = []
        for name, item in self._gvl_decls:
            if not name:
                raise StError("a VAR_GLOBAL block without a GVL name (give the source as (name, text))")
            ns = self.globals.get(name.lower())
            if ns is None:
                ns = StructValue(StructType(name), {})
                self.globals[name.lower()] = ns
            constant = item.attrs is not None and "CONSTANT" in str(item.attrs).upper()
            blocks.append((ns, item, constant))
        for ns, item, constant in blocks:
            if constant:
                self._declare_globals(ns, item)
        self._resolve_structs()
        for ns, item, constant in blocks:
            if not constant:
                self._declare_globals(ns, item)

    def _declare_globals(self, ns: StructValue, item: Any) -> None:
        for decl in item.items:
            t = self._type_of(decl.init, scope=ns)
            value = self._initial(decl.init, t, scope=ns)
            for var in decl.spec.variables:
                ns.type.fields.append((str(var), t))
                ns.values[str(var).lower()] = value if value is not None else t.default()

    def _resolve_structs(self) -> None:
        pending = list(self._struct_decls)
        while pending:
            left = []
            for decl in pending:
                fields_ = []
                try:
                    for element in decl.declarations:
                        t = self._type_of(element.init, scope=None)
                        inner = t.element if isinstance(t, ArrayType) else t
                        if (
                            isinstance(inner, StructType)
                            and inner.name.lower() not in self._resolved
                            and any(str(d.name).lower() == inner.name.lower() for d in self._struct_decls)
                        ):
                            raise _Pending()
                        for var in element.variables:
                            fields_.append((str(var.variable.name), t))
                except _Pending:
                    left.append(decl)
                    continue
                self.types[str(decl.name).lower()] = StructType(str(decl.name), fields_)
                self._resolved.add(str(decl.name).lower())
            if len(left) == len(pending):
                raise StError(f"struct types that depend on each other: {[str(d.name) for d in left]}")
            pending = left

    # ------------------------------------------------------------------ declarations
    def type_named(self, name: str) -> StType:
        key = name.lower()
        upper = name.upper()
        if upper in _ELEMENTARY_SIZE:
            return Elementary(upper)
        if key in self.types:
            return self.types[key]
        if key in self.pous and self.pous[key].kind == "FUNCTION_BLOCK":
            pou = self.pous[key]
            return NativeType(pou.name, lambda: Instance(pou, self))
        if key in self._natives:
            return NativeType(name, self._natives[key])
        raise StError(f"unknown type {name!r} (declare a stub for Beckhoff types)")

    def _type_of(self, init: Any, scope: StructValue | None) -> StType:
        kind = type(init).__name__
        if kind == "TypeInitialization":
            spec = init.spec
            if type(spec).__name__ == "IndirectSimpleSpecification":
                if spec.indirection.reference:
                    raise StUnsupported("REFERENCE TO")
                return PointerType(str(spec.type.type))
            return self.type_named(str(spec.type))
        if kind == "ArrayTypeInitialization":
            spec = init.spec
            bounds = []
            for sub in spec.subranges:
                if type(sub).__name__ != "PartialSubrange":
                    raise StUnsupported("ARRAY [*]")
                bounds.append((self._const_int(sub.start, scope), self._const_int(sub.stop, scope)))
            return ArrayType(bounds, self.type_named(str(spec.type.type_name)))
        if kind in ("LocatedVariableSpecInit",):
            return self._type_of(init.init, scope)
        raise StUnsupported(f"declaration {kind}")

    def _const_int(self, expr: Any, scope: StructValue | None) -> int:
        frame = _Frame(self, None, StructValue(StructType("<const>"), {}), scope)
        value = frame.eval(expr)
        if not isinstance(value, int) or isinstance(value, bool):
            raise StError(f"array bound {value!r} is not an integer")
        return value

    def _initial(self, init: Any, t: StType, scope: StructValue | None) -> Any:
        value = getattr(init, "value", None)
        if value is None:
            return None
        frame = _Frame(self, None, StructValue(StructType("<init>"), {}), scope)
        if isinstance(t, ArrayType):
            flat: list[Any] = []

            def add(elements: Any, times: int) -> None:
                for element in elements:
                    count = times * (1 if element.count is None else int(str(element.count.value)))
                    inner = element.element
                    if type(inner).__name__ == "ArrayInitialization":
                        # blark groups a long list [1, 2, 3, 4] as nested lists [[1, 2], [3, 4]] (an ambiguity
                        # of its grammar); the initial values are the flat sequence either way
                        for _ in range(count):
                            add(inner.elements, 1)
                    else:
                        flat.extend([frame.eval(inner)] * count)

            add(value.elements, 1)
            if len(flat) != t.count:
                raise StError(f"{len(flat)} initial values for an {t}")
            return ArrayValue(t, [t.element.coerce(v) for v in flat])
        return t.coerce(frame.eval(value))

    def _declare_into(self, ns: StructValue, declarations: list[Any], skip_in_out: bool = False) -> None:
        for block in declarations:
            kind = _BLOCK_KINDS.get(type(block).__name__)
            if kind is None:
                raise StUnsupported(f"declaration block {type(block).__name__}")
            for decl in block.items:
                t = self._type_of(decl.init, scope=None)
                for var in decl.variables:
                    key = str(var.variable.name)
                    ns.type.fields.append((key, t if kind != "in_out" else NativeType(str(t), None)))
                    init = self._initial(decl.init, t, scope=None) if kind != "in_out" else None
                    ns.values[key.lower()] = init if init is not None else (0 if kind == "in_out" else t.default())

    # ------------------------------------------------------------------ running
    def program(self, name: str) -> Instance:
        return self.instances[name.lower()]

    def run(self, name: str) -> None:
        """One cycle of PROGRAM ``name``."""
        instance = self.program(name)
        _Frame(self, instance, instance.vars, None).run_body(instance.pou.body)

    def new(self, fb_name: str) -> Instance:
        """A new instance of FUNCTION_BLOCK ``fb_name``."""
        return Instance(self.pous[fb_name.lower()], self)

    def call(self, instance: Instance, **inputs: Any) -> None:
        """Call an FB instance with inputs by name (VAR_IN_OUT by reference)."""
        for key, value in inputs.items():
            if key.lower() in instance.pou.in_outs:
                instance.vars.values[key.lower()] = value
            else:
                instance.vars[key] = value
        _Frame(self, instance, instance.vars, None).run_body(instance.pou.body)

    def gvl(self, name: str) -> StructValue:
        value = self.globals[name.lower()]
        assert isinstance(value, StructValue)
        return value


_KIND_NAMES = {"FunctionBlock": "FUNCTION_BLOCK", "Program": "PROGRAM", "Function": "FUNCTION"}
