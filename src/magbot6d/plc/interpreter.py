"""An interpreter for the Structured Text subset of ``plc/``, over blark's parse tree, with TwinCAT's arithmetic.

The tests execute the shipped PLC program with it (not a Python twin of it): ``FB_MagBotStream``, ``MAIN`` and
the rest run cycle by cycle against stubs of the Beckhoff interfaces (:mod:`magbot6d.backends.plc_runtime`). What
it models of TwinCAT 3 on x64, because the program's correctness depends on it:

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

Its parts, one concept a module (every name is importable from here):

* :mod:`magbot6d.plc.st_errors`: the errors raised and the control-flow signals;
* :mod:`magbot6d.plc.st_parse`: blark's parse trees, cached;
* :mod:`magbot6d.plc.st_types`: the types and values, the integer storage and the memory layout;
* :mod:`magbot6d.plc.st_operators`: the operators and standard functions, TwinCAT's x64 arithmetic;
* :mod:`magbot6d.plc.st_compile`: expressions and statements compiled to closures;
* :mod:`magbot6d.plc.st_frame`: an activation frame, executing statements and calls;
* :mod:`magbot6d.plc.st_program`: the program, its declarations and instances (:class:`StProgram`).
"""

from __future__ import annotations

from magbot6d.plc.st_errors import StError, StUndefined, StUnsupported
from magbot6d.plc.st_frame import _Frame as _Frame
from magbot6d.plc.st_parse import parse_st
from magbot6d.plc.st_program import Pou, StProgram
from magbot6d.plc.st_types import (
    ArrayType,
    ArrayValue,
    Elementary,
    Instance,
    NativeType,
    Pointer,
    PointerType,
    StructType,
    StructValue,
    StType,
    get_item,
    get_item_any,
    layout,
    native_attribute,
    set_item,
    set_item_any,
    to_plain,
    type_size,
    wrap_int,
)

__all__ = [
    "ArrayType",
    "ArrayValue",
    "Elementary",
    "Instance",
    "NativeType",
    "Pointer",
    "PointerType",
    "Pou",
    "StError",
    "StProgram",
    "StType",
    "StUndefined",
    "StUnsupported",
    "StructType",
    "StructValue",
    "get_item",
    "get_item_any",
    "layout",
    "native_attribute",
    "parse_st",
    "set_item",
    "set_item_any",
    "to_plain",
    "type_size",
    "wrap_int",
]
