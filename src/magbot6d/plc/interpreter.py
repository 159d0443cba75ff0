"""An interpreter for the Structured Text subset of ``plc/``, over blark's parse tree, with TwinCAT's arithmetic.

The tests execute the shipped PLC program with it (not a Python twin of it): ``FB_MagBotStream``, ``MAIN`` and
the rest run cycle by cycle against stubs of the Beckhoff interfaces (:mod:`magbot6d.plc.stubs`). What it models
of TwinCAT 3 on x64, because the program's correctness depends on it:

* Integer intermediate results are not truncated to the operands' type (x64: 64-bit intermediates); only an
  assignment truncates to the target's type (UDINT wraps mod 2^32, DINT to its signed range). So
  ``nSeq = nReadCount + 1`` is FALSE at the UDINT wrap, as on the machine.
* Conversions of a non-finite or out-of-range LREAL to an integer (``LREAL_TO_UDINT``) are undefined in TwinCAT;
  here they raise :class:`StUndefined`. So do a division by zero, SQRT of a negative number, a NULL pointer
  dereference and an array index out of its bounds (TwinCAT's CheckBounds/CheckPointer would trap them too).
* NaN compares unequal to everything and fails every ordered comparison (IEEE 754), as on the x64 FPU.
* Structs and arrays are copied by value on assignment and as VAR_INPUT; VAR_IN_OUT and FB instances are
  references. ``AND``/``OR`` evaluate both sides (ST has no short-circuit outside ``AND_THEN``/``OR_ELSE``).

The subset: declarations (VAR, VAR_INPUT, VAR_OUTPUT, VAR_IN_OUT, VAR CONSTANT, VAR_GLOBAL [CONSTANT], located
``AT %I*`` variables, arrays with constant bounds, POINTER TO, struct DUTs), FUNCTION_BLOCK with METHODs,
PROGRAM, assignments, IF/ELSIF/ELSE, FOR, CASE, RETURN, FB and method calls (named and positional parameters),
chained method calls, the standard functions the program uses. Anything else raises :class:`StUnsupported`, so
a construct the interpreter does not know cannot pass silently. Identifiers are case-insensitive, as in ST.

blark (``pip install 'magbot6d[plc]'``) parses the sources; nothing here needs TwinCAT.
"""

from __future__ import annotations

import contextlib
import copy
import hashlib
import math
import os
import pickle
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

try:
    import lark
    from blark import __version__ as blark_version
    from blark.parse import parse_source_code
except ImportError as _exc:  # pragma: no cover - depends on the installation
    raise ImportError(
        f"the ST interpreter needs blark ({_exc}); install it with: pip install 'magbot6d[plc]'"
    ) from None


class StError(Exception):
    """An error while loading or running Structured Text."""


class StUnsupported(StError):
    """A construct outside the interpreter's subset."""


class StUndefined(StError):
    """Behaviour TwinCAT leaves undefined or traps (NaN to integer, NULL dereference, bounds, division by 0)."""


# ---------------------------------------------------------------------------------------------- parsing
_PARSED: dict[str, Any] = {}


def _cache_dir() -> Path:
    base = os.environ.get("MAGBOT6D_ST_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "magbot6d", "st"
    )
    return Path(base)


def parse_st(text: str, name: str = "") -> Any:
    """blark's parse tree (``blark.transform.SourceCode``) of an ST source; raises StError if it does not parse.

    blark's Earley parser needs about 50 ms a line, so trees are cached: in memory, and on disk (pickled, keyed
    by the text and blark's and lark's versions; ``MAGBOT6D_ST_CACHE`` overrides the folder, default
    ~/.cache/magbot6d/st).
    """
    key = hashlib.sha256(f"{blark_version}\0{lark.__version__}\0{text}".encode()).hexdigest()
    if key in _PARSED:
        return _PARSED[key]
    path = _cache_dir() / f"{key}.pickle"
    code = None
    if path.is_file():
        try:
            code = pickle.loads(path.read_bytes())
        except Exception:  # a damaged or foreign cache file: parse again
            code = None
    if code is None:
        result = parse_source_code(text, fn=name or "<source>")
        if result.exception is not None:
            raise StError(f"blark could not parse {name or 'the source'}: {result.exception}")
        code = result.transform()
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_bytes(pickle.dumps(code))
            os.replace(tmp, path)
        except OSError:
            pass  # no cache, only slower
    _PARSED[key] = code
    return code


# ---------------------------------------------------------------------------------------------- types
_INT_RANGES: dict[str, tuple[int, int]] = {
    "SINT": (-(1 << 7), (1 << 7) - 1),
    "INT": (-(1 << 15), (1 << 15) - 1),
    "DINT": (-(1 << 31), (1 << 31) - 1),
    "LINT": (-(1 << 63), (1 << 63) - 1),
    "USINT": (0, (1 << 8) - 1),
    "BYTE": (0, (1 << 8) - 1),
    "UINT": (0, (1 << 16) - 1),
    "WORD": (0, (1 << 16) - 1),
    "UDINT": (0, (1 << 32) - 1),
    "DWORD": (0, (1 << 32) - 1),
    "ULINT": (0, (1 << 64) - 1),
    "LWORD": (0, (1 << 64) - 1),
    "HRESULT": (-(1 << 31), (1 << 31) - 1),
}
_ELEMENTARY_SIZE = {"BOOL": 1, "REAL": 4, "LREAL": 8, "SINT": 1, "USINT": 1, "BYTE": 1, "INT": 2, "UINT": 2}
_ELEMENTARY_SIZE |= {"WORD": 2, "DINT": 4, "UDINT": 4, "DWORD": 4, "HRESULT": 4, "LINT": 8, "ULINT": 8, "LWORD": 8}


def wrap_int(value: int, type_name: str) -> int:
    """``value`` stored into an integer variable of ``type_name`` (two's complement truncation)."""
    low, high = _INT_RANGES[type_name]
    span = high - low + 1
    return (int(value) - low) % span + low


class StType:
    """A declared ST type."""

    name = "?"

    def default(self) -> Any:
        raise NotImplementedError

    def coerce(self, value: Any) -> Any:
        """The value as stored into a variable of this type (a copy for structs and arrays)."""
        raise NotImplementedError


@dataclass
class Elementary(StType):
    name: str

    def default(self) -> Any:
        if self.name == "BOOL":
            return False
        if self.name in ("REAL", "LREAL"):
            return 0.0
        return 0

    def coerce(self, value: Any) -> Any:
        cls = value.__class__
        if cls is float and (self.name == "LREAL" or self.name == "REAL"):
            return value
        if cls is int and self.name in _INT_RANGES:
            low, high = _INT_RANGES[self.name]
            return value if low <= value <= high else wrap_int(value, self.name)
        if self.name == "BOOL":
            if isinstance(value, bool):
                return value
            if isinstance(value, int):
                return value != 0
            raise StError(f"cannot store {value!r} into a BOOL")
        if self.name in ("REAL", "LREAL"):
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise StError(f"cannot store {value!r} into an {self.name}")
            return float(value)
        if isinstance(value, bool):
            return int(value)
        if isinstance(value, float):
            raise StError(f"implicit LREAL to {self.name} conversion of {value!r} (TwinCAT needs an explicit one)")
        if not isinstance(value, int):
            raise StError(f"cannot store {value!r} into a {self.name}")
        return wrap_int(value, self.name)


@dataclass
class PointerType(StType):
    target: str
    name: str = "POINTER"

    def default(self) -> Any:
        return 0

    def coerce(self, value: Any) -> Any:
        if value == 0 or isinstance(value, Pointer):
            return value
        raise StError(f"cannot store {value!r} into a POINTER TO {self.target}")


@dataclass
class ArrayType(StType):
    bounds: list[tuple[int, int]]
    element: StType
    name: str = "ARRAY"

    @property
    def count(self) -> int:
        return math.prod(high - low + 1 for low, high in self.bounds)

    def default(self) -> ArrayValue:
        return ArrayValue(self, [self.element.default() for _ in range(self.count)])

    def coerce(self, value: Any) -> ArrayValue:
        if not isinstance(value, ArrayValue) or value.type.count != self.count:
            raise StError(f"cannot store {value!r} into an {self}")
        return ArrayValue(self, [self.element.coerce(v) for v in value.data])

    def __str__(self) -> str:
        dims = ", ".join(f"{low}..{high}" for low, high in self.bounds)
        return f"ARRAY [{dims}] OF {self.element.name}"


@dataclass
class StructType(StType):
    name: str
    fields: list[tuple[str, StType]] = field(default_factory=list)

    def default(self) -> StructValue:
        return StructValue(self, {key.lower(): t.default() for key, t in self.fields})

    def field_type(self, key: str) -> StType:
        index = self.__dict__.get("_index")
        if index is None or len(index) != len(self.fields):
            index = {name.lower(): t for name, t in self.fields}
            self.__dict__["_index"] = index
        try:
            return index[key]
        except KeyError:
            raise StError(f"{self.name} has no field {key!r}") from None

    def coerce(self, value: Any) -> StructValue:
        if not isinstance(value, StructValue) or value.type.name.lower() != self.name.lower():
            raise StError(f"cannot store {value!r} into a {self.name}")
        return StructValue(self, {key.lower(): t.coerce(value.values[key.lower()]) for key, t in self.fields})


@dataclass
class NativeType(StType):
    """A Beckhoff type provided by a Python stub (MC_PlanarMover, interfaces, ...): values are references."""

    name: str
    factory: Callable[[], Any] | None = None

    def default(self) -> Any:
        return 0 if self.factory is None else self.factory()

    def coerce(self, value: Any) -> Any:
        return value  # FB instances and interface pointers are references


@dataclass
class Pointer:
    """A non-NULL ST pointer: a (container, key) cell."""

    container: Any
    key: Any

    def get(self) -> Any:
        return get_item(self.container, self.key)

    def set(self, value: Any) -> None:
        set_item(self.container, self.key, value)


class ArrayValue:
    """An ARRAY: a flat row-major list (the last index varies fastest, as TwinCAT lays them out)."""

    __slots__ = ("data", "type")

    def __init__(self, type_: ArrayType, data: list[Any]) -> None:
        self.type = type_
        self.data = data

    def flat_index(self, index: tuple[int, ...]) -> int:
        spec = self.type.__dict__.get("_spec")
        if spec is None:
            bounds = self.type.bounds
            spec = tuple(
                (low, high, math.prod(h - lo + 1 for lo, h in bounds[k + 1 :])) for k, (low, high) in enumerate(bounds)
            )
            self.type.__dict__["_spec"] = spec
        if len(index) != len(spec):
            raise StError(f"{len(index)} subscripts for an {self.type}")
        flat = 0
        for i, (low, high, stride) in zip(index, spec):  # noqa: B905 - lengths checked above
            if i.__class__ is not int or not low <= i <= high:
                raise StUndefined(f"index {i!r} outside [{low}..{high}] of an {self.type}")
            flat += (i - low) * stride
        return flat

    def __repr__(self) -> str:
        return f"ArrayValue({self.type}, {self.data!r})"


class StructValue:
    """A struct instance; also the namespace of a GVL, a POU instance or a method call (``values`` by lower name)."""

    __slots__ = ("type", "values")

    def __init__(self, type_: StructType, values: dict[str, Any]) -> None:
        self.type = type_
        self.values = values

    def __getitem__(self, key: str) -> Any:
        return self.values[key.lower()]

    def __setitem__(self, key: str, value: Any) -> None:
        set_item(self, key.lower(), value)

    def __repr__(self) -> str:
        return f"{self.type.name}({self.values!r})"


def get_item(container: Any, key: Any) -> Any:
    if isinstance(container, Instance):
        container = container.vars
    if isinstance(container, ArrayValue):
        return container.data[container.flat_index(key)]
    if isinstance(container, StructValue):
        try:
            return container.values[key]
        except KeyError:
            raise StError(f"{container.type.name} has no member {key!r}") from None
    return native_attribute(container, key)


def set_item(container: Any, key: Any, value: Any) -> None:
    if isinstance(container, Instance):
        container = container.vars
    if isinstance(container, ArrayValue):
        container.data[container.flat_index(key)] = container.type.element.coerce(value)
    elif isinstance(container, StructValue):
        if key not in container.values:
            raise StError(f"{container.type.name} has no member {key!r}")
        container.values[key] = container.type.field_type(key).coerce(value)
    else:
        name = _native_name(container, key)
        setattr(container, name, value)


_NATIVE_NAMES: dict[type, dict[str, str]] = {}


def _native_name(obj: Any, key: str) -> str:
    """The Python attribute of a stub object for an ST member name (case-insensitive)."""
    names = _NATIVE_NAMES.get(type(obj))
    if names is None:
        names = {n.lower(): n for n in dir(type(obj)) if not n.startswith("_")}
        _NATIVE_NAMES[type(obj)] = names
    if key in names:
        return names[key]
    for name in vars(obj) if hasattr(obj, "__dict__") else ():
        if name.lower() == key:
            return str(name)
    raise StError(f"{type(obj).__name__} has no member {key!r} (stub of a Beckhoff type)")


def native_attribute(obj: Any, key: str) -> Any:
    if obj == 0 or obj is None:
        raise StUndefined(f"member {key!r} of a NULL interface or pointer")
    return getattr(obj, _native_name(obj, key))


def to_plain(value: Any) -> Any:
    """A struct or array value as nested Python lists and dicts (for tests)."""
    if isinstance(value, ArrayValue):
        return [to_plain(v) for v in value.data]
    if isinstance(value, StructValue):
        return {k: to_plain(v) for k, v in value.values.items()}
    return value


# ---------------------------------------------------------------------------------------------- control flow
class _Return(Exception):
    pass


class _Exit(Exception):
    pass


class _Pending(Exception):
    pass


# ---------------------------------------------------------------------------------------------- POUs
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


class Instance:
    """A FUNCTION_BLOCK or PROGRAM instance: its variables (``vars``) and its POU."""

    def __init__(self, pou: Pou, program: StProgram) -> None:
        self.pou = pou
        self.program = program
        self.vars = StructValue(StructType(pou.name), {})
        program._declare_into(self.vars, pou.declarations)

    def __getitem__(self, key: str) -> Any:
        return self.vars[key]

    def __setitem__(self, key: str, value: Any) -> None:
        self.vars[key] = value

    def __repr__(self) -> str:
        return f"<{self.pou.kind} {self.pou.name}>"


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
            for element in value.elements:
                count = 1 if element.count is None else int(str(element.count.value))
                flat.extend([frame.eval(element.element)] * count)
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


# ---------------------------------------------------------------------------------------------- execution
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


def get_item_any(container: Any, key: Any) -> Any:
    cls = container.__class__
    if cls is StructValue:
        try:
            return container.values[key]
        except KeyError:
            raise StError(f"{container.type.name} has no member {key!r}") from None
    if cls is ArrayValue:
        return container.data[container.flat_index(key)]
    if cls is dict:
        return container[key]
    return get_item(container, key)


def set_item_any(container: Any, key: Any, value: Any) -> None:
    if isinstance(container, dict):
        raise StError(f"cannot assign to the global {key!r}")
    set_item(container, key, value)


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


# ---------------------------------------------------------------------------------------------- layouts
def layout(t: StType, *, pack: int = 8) -> list[tuple[str, int, int, str]]:
    """(path, byte offset, size, elementary type) of every leaf of a struct or array type, TwinCAT's natural
    alignment (an element aligned to min(its size, ``pack``); structs to their largest member)."""
    out: list[tuple[str, int, int, str]] = []

    def alignment(t: StType) -> int:
        if isinstance(t, Elementary):
            return min(_ELEMENTARY_SIZE[t.name], pack)
        if isinstance(t, ArrayType):
            return alignment(t.element)
        if isinstance(t, StructType):
            return max((alignment(ft) for _, ft in t.fields), default=1)
        raise StError(f"no layout for {t}")

    def size(t: StType) -> int:
        if isinstance(t, Elementary):
            return _ELEMENTARY_SIZE[t.name]
        if isinstance(t, ArrayType):
            return size(t.element) * t.count
        if isinstance(t, StructType):
            end = 0
            for _, ft in t.fields:
                a = alignment(ft)
                end = (end + a - 1) // a * a + size(ft)
            a = alignment(t)
            return (end + a - 1) // a * a
        raise StError(f"no layout for {t}")

    def walk(t: StType, path: str, offset: int) -> None:
        if isinstance(t, Elementary):
            out.append((path, offset, _ELEMENTARY_SIZE[t.name], t.name))
        elif isinstance(t, ArrayType):
            step = size(t.element)
            for k in range(t.count):
                walk(t.element, f"{path}[{k}]", offset + k * step)
        elif isinstance(t, StructType):
            end = 0
            for name, ft in t.fields:
                a = alignment(ft)
                end = (end + a - 1) // a * a
                walk(ft, f"{path}.{name}" if path else name, offset + end)
                end += size(ft)
        else:
            raise StError(f"no layout for {t}")

    walk(t, "", 0)
    return out


def type_size(t: StType, *, pack: int = 8) -> int:
    """sizeof of a type under TwinCAT's natural alignment."""
    leaves = layout(t, pack=pack)
    if not leaves:
        return 0
    end = max(offset + size for _, offset, size, _ in leaves)
    align = max(min(size, pack) for _, _, size, _ in leaves)
    return (end + align - 1) // align * align
