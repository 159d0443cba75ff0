"""The shipped Structured Text (plc/) against the Python side: constants, struct layouts, symbols and the IK.

No TwinCAT here, so the ST is checked by reading it: its constants are parsed, its struct layouts computed with
TwinCAT's alignment rules, and the IK assignments translated by a tiny ST-expression-to-Python translator (the
subset the IK uses: ``:=``, + - * /, parentheses, SQRT, SIN, COS, ABS, comparisons, AND/OR) and evaluated
against :func:`magbot6d.inverse_kinematics`.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from magbot6d import OutOfWorkspace, PlatformGeometry, inverse_kinematics
from magbot6d.backends import ads_config as contract
from magbot6d.backends.ads_config import AdsConfig, AdsSymbols

PLC = Path(__file__).resolve().parent.parent / "plc"

# ---------------------------------------------------------------------------------------------- a tiny ST reader
_DECL = re.compile(r"^\s*(\w+)\s*:\s*(.+?)\s*(?::=\s*(.+?))?\s*;", re.MULTILINE)
_TOKEN = re.compile(
    r"\s*(?:(?P<num>\d+\.\d*(?:[eE][-+]?\d+)?|\d+(?:[eE][-+]?\d+)?)|(?P<name>[A-Za-z_]\w*)"
    r"|(?P<op>:=|<=|>=|<>|[-+*/()=<>,]))"
)
_FUNCTIONS = {"SQRT": "math.sqrt", "SIN": "math.sin", "COS": "math.cos", "ABS": "abs"}
_KEYWORDS = {"AND": "and", "OR": "or", "TRUE": "True", "FALSE": "False"}
_OPERATORS = {"=": "==", "<>": "!="}


def strip_comments(text: str) -> str:
    text = re.sub(r"\(\*.*?\*\)", "", text, flags=re.DOTALL)
    return re.sub(r"//[^\n]*", "", text)


def section(text: str, opener: str) -> str:
    """The body of the first ``opener ... END_VAR`` block (opener e.g. 'VAR CONSTANT', 'VAR_GLOBAL CONSTANT')."""
    match = re.search(rf"^\s*{opener}\s*$(.*?)^\s*END_VAR", text, re.MULTILINE | re.DOTALL)
    assert match, f"no {opener} block"
    return match.group(1)


def declarations(block: str) -> dict[str, tuple[str, str | None]]:
    """name -> (type, initial value text) for the declarations in a VAR block."""
    return {m.group(1): (m.group(2).strip(), m.group(3)) for m in _DECL.finditer(block)}


def translate(expression: str, names: set[str]) -> str:
    """An ST expression of the supported subset as Python source; anything else raises."""
    out: list[str] = []
    position = 0
    expression = expression.strip()
    while position < len(expression):
        match = _TOKEN.match(expression, position)
        if not match or match.end() == position:
            raise ValueError(f"unsupported ST at {expression[position:]!r}")
        position = match.end()
        if match.group("num"):
            out.append(match.group("num"))
        elif match.group("name"):
            word = match.group("name")
            if word.upper() in _FUNCTIONS:
                out.append(_FUNCTIONS[word.upper()])
            elif word.upper() in _KEYWORDS:
                out.append(_KEYWORDS[word.upper()])
            elif word in names:
                out.append(word)
            else:
                raise ValueError(f"unknown name {word!r} in ST expression {expression!r}")
        else:
            op = match.group("op")
            if op == ":=":
                raise ValueError("assignment inside an expression")
            out.append(_OPERATORS.get(op, op))
    return " ".join(out)


def statements(body: str) -> list[tuple[str, str]]:
    """(target, expression) for each ``target := expression;`` in ``body`` (may span lines)."""
    result = []
    for statement in body.split(";"):
        statement = " ".join(statement.split())
        if not statement:
            continue
        target, sep, expression = statement.partition(":=")
        if not sep or not re.fullmatch(r"\w+", target.strip()):
            raise ValueError(f"not a plain assignment: {statement!r}")
        result.append((target.strip(), expression))
    return result


def st_value(text: str) -> float:
    return float(eval(translate(text, set()), {"math": math}))


# ---------------------------------------------------------------------------------------------- IK
IK_SOURCE = strip_comments((PLC / "FB_MagBotIK.st").read_text())
IK_CONSTANTS = {
    name: st_value(init)
    for name, (_t, init) in declarations(section(IK_SOURCE, "VAR CONSTANT")).items()
    if init is not None
}
IK_NAMES = (
    set(IK_CONSTANTS)
    | set(declarations(section(IK_SOURCE, "VAR_INPUT")))
    | set(declarations(section(IK_SOURCE, "VAR_OUTPUT")))
    | set(declarations(section(IK_SOURCE, r"VAR")))
)


def ik_program() -> list[tuple[str, str]]:
    text = (PLC / "FB_MagBotIK.st").read_text()
    match = re.search(r"// IK begin\n(.*?)// IK end", text, re.DOTALL)
    assert match, "FB_MagBotIK.st lost its '// IK begin' / '// IK end' markers"
    return [(t, translate(e, IK_NAMES)) for t, e in statements(strip_comments(match.group(1)))]


def valid_expression() -> str:
    match = re.search(r"bValid\s*:=(.*?);", IK_SOURCE, re.DOTALL)
    assert match
    return translate(match.group(1), IK_NAMES)


def run_st_ik(pose_mm_deg: np.ndarray) -> dict[str, float]:
    env: dict[str, float] = dict(IK_CONSTANTS)
    env.update(zip(("fX", "fY", "fZ", "fAlpha", "fBeta", "fGamma"), map(float, pose_mm_deg), strict=True))
    for target, expression in ik_program():
        env[target] = eval(expression, {"math": math}, env)
    return env


def test_ik_constants_equal_the_python_geometry() -> None:
    g = PlatformGeometry()
    expected = {
        "cK": g.link_length * 1e3,
        "cXb": g.base_offset_x * 1e3,
        "cXt": g.top_offset_x * 1e3,
        "cZb": g.base_height * 1e3,
        "cZt": g.top_height * 1e3,
        "cZm": g.flight_height * 1e3,
        "cSa": g.gear_ratio_alpha,
        "cSb": g.gear_ratio_beta,
        "cZMin": g.z_min * 1e3,
        "cZMax": g.z_max * 1e3,
        "cAlphaMax": math.degrees(g.alpha_max),
        "cBetaMax": math.degrees(g.beta_max),
        "cGammaMax": math.degrees(g.gamma_max),
        "cDegToRad": math.pi / 180.0,
    }
    assert set(expected) == set(IK_CONSTANTS)
    for name, value in expected.items():
        assert IK_CONSTANTS[name] == pytest.approx(value, rel=1e-15, abs=1e-12), name


def test_the_translator_refuses_what_it_does_not_know() -> None:
    with pytest.raises(ValueError, match="unknown name"):
        translate("fZ + ATAN2(1, 2)", IK_NAMES)
    with pytest.raises(ValueError, match="unsupported"):
        translate("fZ ^ 2", IK_NAMES)
    with pytest.raises(ValueError, match="unsupported"):
        translate("fZ[1]", IK_NAMES)


def test_st_ik_equals_python_ik_on_random_poses() -> None:
    g = PlatformGeometry()
    rng = np.random.default_rng(7)
    n = 500
    poses = np.column_stack(
        [
            rng.uniform(0.0, 0.96, n),
            rng.uniform(0.0, 0.72, n),
            rng.uniform(g.z_min, g.z_max, n),
            rng.uniform(-g.alpha_max, g.alpha_max, n),
            rng.uniform(-g.beta_max, g.beta_max, n),
            rng.uniform(-g.gamma_max, g.gamma_max, n),
        ]
    )
    scale = np.array([1e3, 1e3, 1e3, 180 / math.pi, 180 / math.pi, 180 / math.pi])
    for pose in poses:
        m1, m2 = inverse_kinematics(tuple(pose))
        st = run_st_ik(pose * scale)
        assert st["fX1"] == pytest.approx(m1.x * 1e3, abs=1e-9)
        assert st["fY1"] == pytest.approx(m1.y * 1e3, abs=1e-9)
        assert st["fGamma1"] == pytest.approx(math.degrees(m1.gamma), abs=1e-9)
        assert st["fX2"] == pytest.approx(m2.x * 1e3, abs=1e-9)
        assert st["fY2"] == pytest.approx(m2.y * 1e3, abs=1e-9)
        assert st["fGamma2"] == pytest.approx(math.degrees(m2.gamma), abs=1e-9)
        assert st["fMoverDistance"] == pytest.approx(g.mover_distance(pose[2]) * 1e3, abs=1e-9)


def test_st_ik_validity_equals_the_python_limit_check() -> None:
    g = PlatformGeometry()
    rng = np.random.default_rng(8)
    check = valid_expression()
    scale = np.array([1e3, 1e3, 1e3, 180 / math.pi, 180 / math.pi, 180 / math.pi])
    agree = 0
    for _ in range(400):
        pose = np.array(
            [
                rng.uniform(0, 0.9),
                rng.uniform(0, 0.7),
                rng.uniform(g.z_min - 0.02, g.z_max + 0.02),
                rng.uniform(-1.3, 1.3) * g.alpha_max,
                rng.uniform(-1.3, 1.3) * g.beta_max,
                rng.uniform(-1.1, 1.1) * g.gamma_max,
            ]
        )
        env = dict(IK_CONSTANTS)
        env.update(zip(("fX", "fY", "fZ", "fAlpha", "fBeta", "fGamma"), pose * scale, strict=True))
        st_valid = bool(eval(check, {"math": math}, env))
        try:
            inverse_kinematics(tuple(pose))
            py_valid = True
        except OutOfWorkspace:
            py_valid = False
        assert st_valid == py_valid, pose
        agree += 1
    assert agree == 400


# ---------------------------------------------------------------------------------------------- GVL and DUTs
GVL_SOURCE = strip_comments((PLC / "GVL_MagBot.st").read_text())
GVL_CONSTANTS = {name: init for name, (_t, init) in declarations(section(GVL_SOURCE, "VAR_GLOBAL CONSTANT")).items()}
GVL_VARS = declarations(section(GVL_SOURCE, "VAR_GLOBAL"))


def const(name: str) -> float:
    init = GVL_CONSTANTS[name]
    assert init is not None
    return st_value(init)


def test_gvl_constants_equal_the_python_contract() -> None:
    cfg = AdsConfig()
    assert const("cBufferSize") == cfg.buffer_size
    assert const("cLogSize") == cfg.log_size
    assert const("cHeartbeatTimeoutCycles") * cfg.cycle_time_ms == pytest.approx(200.0)
    assert const("cRestVelocity") == cfg.rest_velocity_mm_s
    assert const("cCycleTime") == pytest.approx(cfg.cycle_period)
    pairs = {
        "cCmdNone": contract.CMD_NONE,
        "cCmdStream": contract.CMD_STREAM,
        "cCmdStop": contract.CMD_STOP,
        "cCmdReset": contract.CMD_RESET,
        "cStateIdle": contract.STATE_IDLE,
        "cStateStreaming": contract.STATE_STREAMING,
        "cStateSafeStop": contract.STATE_SAFE_STOP,
        "cStateStopping": contract.STATE_STOPPING,
        "cStopDecel": contract.STOP_DECEL_MM_S2,
        "cStopDecelRot": contract.STOP_DECEL_DEG_S2,
        "cFaultStopRequest": contract.FAULT_STOP_REQUEST,
        "cFaultUnderrun": contract.FAULT_UNDERRUN,
        "cFaultHeartbeat": contract.FAULT_HEARTBEAT,
        "cFaultSequence": contract.FAULT_SEQUENCE,
        "cFaultOverflow": contract.FAULT_OVERFLOW,
        "cFaultDriver": contract.FAULT_DRIVER,
        "cFlagRest": contract.FLAG_REST,
        "cFlagDetached": contract.FLAG_DETACHED,
        "cFeatureWrench": contract.FEATURE_WRENCH,
    }
    for name, value in pairs.items():
        assert const(name) == value, name
    version = GVL_VARS["nContractVersion"][1]
    assert version is not None and int(version) == contract.PLC_CONTRACT_VERSION


def _resolve_array(type_text: str) -> str:
    """'ARRAY [0..cBufferSize - 1] OF X' with the GVL constants substituted, as TwinCAT reports it."""

    def bound(m: re.Match[str]) -> str:
        low = int(eval(translate(m.group(1), set(GVL_CONSTANTS)), {}, {k: const(k) for k in GVL_CONSTANTS}))
        high = int(eval(translate(m.group(2), set(GVL_CONSTANTS)), {}, {k: const(k) for k in GVL_CONSTANTS}))
        return f"[{low}..{high}]"

    return re.sub(r"\[\s*([^.\]]+?)\s*\.\.\s*([^\]]+?)\s*\]", bound, type_text)


def test_gvl_symbols_match_the_default_symbol_map() -> None:
    cfg = AdsConfig()
    symbols = AdsSymbols()
    for key, (_name, _size, type_name) in {**cfg.expected_symbols(), **cfg.optional_symbols()}.items():
        scope, _, var = getattr(symbols, key).partition(".")
        assert scope == "GVL_MagBot", key
        assert var in GVL_VARS, f"{var} ([ads.symbols] {key}) is not declared in GVL_MagBot.st"
        assert " ".join(_resolve_array(GVL_VARS[var][0]).split()) == type_name, key


_SIZES = {"LREAL": 8, "UDINT": 4, "DINT": 4, "UINT": 2, "BOOL": 1}


def struct_layout(name: str) -> list[tuple[str, int, int]]:
    """(field, offset, size) of a DUT struct, with TwinCAT's natural alignment (pack mode 8)."""
    text = strip_comments((PLC / "DUT_MagBot.st").read_text())
    match = re.search(rf"TYPE\s+{name}\s*:\s*STRUCT(.*?)END_STRUCT", text, re.DOTALL)
    assert match, f"no struct {name}"
    layout = []
    offset = 0
    for field, (type_text, _init) in declarations(match.group(1)).items():
        array = re.fullmatch(r"ARRAY\s*\[(.+)\]\s*OF\s+(\w+)", type_text)
        count = 1
        base = type_text
        if array:
            base = array.group(2)
            for dim in array.group(1).split(","):
                low, high = (int(v) for v in dim.split(".."))
                count *= high - low + 1
        size = _SIZES[base]
        offset = (offset + size - 1) // size * size
        layout.append((field, offset, size * count))
        offset += size * count
    return layout


def _snake(name: str) -> str:
    bare = name[1:] if name[0] in "afnbs" and name[1].isupper() else name
    return re.sub(r"(?<!^)(?=[A-Z])", "_", bare).lower()


@pytest.mark.parametrize(
    ("struct", "dtype", "renames"),
    [
        ("ST_MagBotSetpoint", contract.SETPOINT_DTYPE, {}),
        ("ST_MagBotState", contract.STATE_DTYPE, {}),
        ("ST_MagBotStatus", contract.STATUS_DTYPE, {}),
        ("ST_MagBotImu", contract.IMU_DTYPE, {}),
    ],
)
def test_dut_layout_equals_the_python_dtype(struct: str, dtype: np.dtype, renames: dict[str, str]) -> None:
    layout = struct_layout(struct)
    assert [_snake(f) for f, _, _ in layout] == list(dtype.names or ())
    for field, offset, size in layout:
        name = _snake(field)
        assert dtype.fields is not None
        field_dtype, field_offset = dtype.fields[name][:2]
        assert (offset, size) == (field_offset, field_dtype.itemsize), field
    end = layout[-1][1] + layout[-1][2]
    assert end == dtype.itemsize and end % 8 == 0  # no tail padding under any pack mode


def test_stream_fb_uses_the_driver_calls_and_the_contract_names() -> None:
    source = strip_comments((PLC / "FB_MagBotStream.st").read_text())
    for call in ("StartExternalSetpointGeneration", "SetExternalSetpoint", "StopExternalSetpointGeneration"):
        assert f"Mover1.{call}" in source and f"Mover2.{call}" in source
    used = set(re.findall(r"GVL_MagBot\.(\w+)", source))
    declared = set(GVL_CONSTANTS) | set(GVL_VARS)
    assert used <= declared, used - declared
    status_fields = {f for f, _, _ in struct_layout("ST_MagBotStatus")}
    assert set(re.findall(r"stStatus\.(\w+)", source)) <= status_fields


def test_stop_ramp_formulas_equal_the_emulator() -> None:
    pytest.importorskip("pyads")
    from magbot6d.backends.plc_emulator import stop_ramp

    text = (PLC / "FB_MagBotStream.st").read_text()
    match = re.search(r"// ramp begin[^\n]*\n(.*?)// ramp end", text, re.DOTALL)
    assert match, "FB_MagBotStream.st lost its ramp markers"
    body = re.sub(r"(\w+)\.(\w+)\[i, j\]", r"\1_\2", strip_comments(match.group(1)))
    body = re.sub(r"(\w+)\[i, j\]", r"\1", body)
    formulas = {t: translate(e, {"aRampPos0", "aRampVel0", "fT", "fRampTime"}) for t, e in statements(body)}
    assert set(formulas) == {"stSp_aPos", "stSp_aVel", "stSp_aAcc"}
    p0 = np.array([[330.0, 360.0, 1.0, 0.0, 0.0, 10.0], [630.0, 360.0, 1.0, 0.0, 0.0, -4.0]])
    v0 = np.array([[400.0, -300.0, 0.0, 0.0, 0.0, 90.0], [380.0, -320.0, 0.0, 0.0, 0.0, 60.0]])
    pos, vel, acc = stop_ramp(p0, v0, 1e-3)
    ramp_time = max(
        np.linalg.norm(v0[:, :2], axis=1).max() / contract.STOP_DECEL_MM_S2,
        np.abs(v0[:, 3:]).max() / contract.STOP_DECEL_DEG_S2,
    )
    for k in range(len(pos)):
        t = min((k + 1) * 1e-3, ramp_time)
        env = {"aRampPos0": p0, "aRampVel0": v0, "fT": t, "fRampTime": ramp_time}
        np.testing.assert_allclose(eval(formulas["stSp_aPos"], {"math": math}, env), pos[k], atol=1e-9)
        np.testing.assert_allclose(eval(formulas["stSp_aVel"], {"math": math}, env), vel[k], atol=1e-9)
        if k < len(pos) - 1:
            np.testing.assert_allclose(eval(formulas["stSp_aAcc"], {"math": math}, env), acc[k], atol=1e-9)


def test_main_copies_the_scope_force_axes_in_contract_order() -> None:
    """MAIN.st's wrench copy: MoverVector x, y, z, a, b, c into aWrench[mover, 1..6], as the wrench columns of
    the contract (Fx, Fy, Fz, Tx, Ty, Tz); a swapped pair here would swap axes in every study silently."""
    text = strip_comments((PLC / "MAIN.st").read_text())
    assert "GetOutputForce()^" in text and "bWrenchValid := bXpuReady" in text
    pairs = re.findall(r"aWrench\[nMover,\s*(\d)\]\s*:=\s*vForce\.(\w)", text)
    assert pairs == [(str(i + 1), axis) for i, axis in enumerate("xyzabc")]
