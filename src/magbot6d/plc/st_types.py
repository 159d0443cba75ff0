"""ST types and the values they hold, with TwinCAT's x64 integer storage and memory layout.

The declared types (:class:`Elementary`, :class:`ArrayType`, :class:`StructType`, :class:`PointerType`,
:class:`NativeType` for the Beckhoff stubs), their values (:class:`ArrayValue`, :class:`StructValue`,
:class:`Pointer`, FB and PROGRAM :class:`Instance` s), member access on them (``get_item``/``set_item``), the
truncation of an integer stored into a variable (:func:`wrap_int`) and TwinCAT's natural-alignment layout
(:func:`layout`, :func:`type_size`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from magbot6d.plc.st_errors import StError, StUndefined

if TYPE_CHECKING:
    from magbot6d.plc.st_program import Pou, StProgram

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
