"""The ST interpreter computes as TwinCAT 3 on x64 does where the PLC program depends on it, and refuses what it
does not know (so an unsupported construct cannot pass a test silently)."""

from __future__ import annotations

import math

import pytest

pytest.importorskip("blark")

from magbot6d.plc.interpreter import StError, StProgram, StUndefined, StUnsupported, wrap_int


def run(body: str, declarations: str = "", **natives: object) -> dict[str, object]:
    source = f"PROGRAM P\nVAR\n{declarations}\nEND_VAR\n{body}\nEND_PROGRAM\n"
    program = StProgram([("P", source)], natives=natives or None)  # type: ignore[arg-type]
    program.run("P")
    return program.program("P").vars.values


def test_udint_intermediates_are_64_bit_and_only_assignment_wraps() -> None:
    values = run(
        "bDirect := nSeq = nRead + 1;\nnNext := nRead + 1;\nbStored := nSeq = nNext;\nnFill := nW - nRead;",
        "nRead : UDINT := 4294967295;\nnSeq : UDINT := 0;\nnNext : UDINT;\nnW : UDINT := 2;\nnFill : UDINT;\n"
        "bDirect : BOOL;\nbStored : BOOL;",
    )
    assert values["bdirect"] is False  # 2^32 <> 0: the false sequence fault at the wrap
    assert values["bstored"] is True and values["nnext"] == 0
    assert values["nfill"] == 3  # UDINT subtraction into a UDINT gives the fill across the wrap


def test_integer_types_wrap_on_assignment() -> None:
    assert wrap_int(1 << 32, "UDINT") == 0
    assert wrap_int(-1, "UDINT") == (1 << 32) - 1
    assert wrap_int(1 << 31, "DINT") == -(1 << 31)
    assert wrap_int(40000, "INT") == 40000 - 65536
    values = run("i := 32767; i := i + 1;", "i : INT;")
    assert values["i"] == -32768


def test_undefined_conversions_and_operations_trap() -> None:
    with pytest.raises(StUndefined, match="non-finite"):
        run("n := LREAL_TO_UDINT(f * f * f - f * f * f);", "f : LREAL := 1.0E200;\nn : UDINT;")
    with pytest.raises(StUndefined, match="outside the range"):
        run("n := LREAL_TO_UDINT(f);", "f : LREAL := -3.0;\nn : UDINT;")
    with pytest.raises(StUndefined, match="division by zero"):
        run("f := f / z;", "f : LREAL := 1.0;\nz : LREAL;")
    with pytest.raises(StUndefined, match="SQRT"):
        run("f := SQRT(-1.0);", "f : LREAL;")


def test_nan_fails_every_ordered_comparison() -> None:
    program = StProgram(
        [
            (
                "P",
                "PROGRAM P\nVAR\nf : LREAL;\nb1 : BOOL;\nb2 : BOOL;\nb3 : BOOL;\nEND_VAR\n"
                "b1 := f > -1.0E9 AND f < 1.0E9;\nb2 := f = f;\nb3 := f <> f;\nEND_PROGRAM\n",
            )
        ]
    )
    program.program("P")["f"] = math.nan
    program.run("P")
    v = program.program("P").vars.values
    assert (v["b1"], v["b2"], v["b3"]) == (False, False, True)


def test_conversions_round_like_twincat() -> None:
    values = run(
        "a := LREAL_TO_UDINT(2.5); b := LREAL_TO_UDINT(2.4); c := LREAL_TO_DINT(-2.5);",
        "a : UDINT;\nb : UDINT;\nc : DINT;",
    )
    assert (values["a"], values["b"], values["c"]) == (3, 2, -3)


def test_structs_and_arrays_copy_on_assignment_and_bounds_are_checked() -> None:
    source = "TYPE ST_A :\nSTRUCT\n    a : ARRAY [1..2, 1..3] OF LREAL;\n    n : UDINT;\nEND_STRUCT\nEND_TYPE\n"
    program_text = (
        "PROGRAM P\nVAR\nx : ST_A;\ny : ST_A;\ni : INT := 4;\nEND_VAR\n"
        "x.a[2, 3] := 7.0;\ny := x;\nx.a[2, 3] := 1.0;\nEND_PROGRAM\n"
    )
    program = StProgram([("ST_A", source), ("P", program_text)])
    program.run("P")
    p = program.program("P")
    assert p["y"]["a"].data[5] == 7.0 and p["x"]["a"].data[5] == 1.0  # row-major: [2, 3] is the 6th
    bad = StProgram([("ST_A", source), ("P", program_text.replace("x.a[2, 3] := 7.0;", "x.a[i, 1] := 7.0;"))])
    with pytest.raises(StUndefined, match="outside"):
        bad.run("P")


def test_a_null_pointer_dereference_traps() -> None:
    with pytest.raises(StUndefined, match="NULL"):
        run("v := p^;", "p : POINTER TO LREAL;\nv : LREAL;")


def test_unknown_constructs_and_names_are_refused() -> None:
    with pytest.raises(StError, match="unknown name"):
        run("x := nothere;", "x : INT;")
    with pytest.raises(StError, match="unknown type"):
        run("", "x : FB_Unknown;")
    with pytest.raises(StUnsupported):
        run("WHILE x < 3 DO x := x + 1; END_WHILE", "x : INT;")
    with pytest.raises(StError, match="implicit LREAL"):
        run("n := f;", "n : UDINT;\nf : LREAL := 1.5;")


def test_methods_fb_calls_and_stub_objects() -> None:
    calls: list[tuple[object, ...]] = []

    class Stub:
        def Go(self, a: object, b: object) -> int:  # noqa: N802
            calls.append((a, b))
            return 5

    source = (
        "FUNCTION_BLOCK FB_T\nVAR_INPUT\n    k : INT;\nEND_VAR\nVAR_OUTPUT\n    r : INT;\nEND_VAR\n"
        "r := M_Twice(k) + 1;\nEND_FUNCTION_BLOCK\n\n"
        "METHOD PRIVATE M_Twice : INT\nVAR_INPUT\n    v : INT;\nEND_VAR\nM_Twice := 2 * v;\nEND_METHOD\n"
    )
    main = (
        "PROGRAM P\nVAR\nfb : FB_T;\ns : T_Stub;\nn : INT;\nm : INT;\nEND_VAR\n"
        "fb(k := 4);\nn := fb.r;\nm := s.Go(n, TRUE);\nEND_PROGRAM\n"
    )
    program = StProgram([("FB_T", source), ("P", main)], natives={"T_Stub": Stub})
    program.run("P")
    assert program.program("P")["n"] == 9 and program.program("P")["m"] == 5
    assert calls == [(9, True)]
