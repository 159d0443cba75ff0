"""The shipped Structured Text (plc/) against the Python side: constants, struct layouts, symbols and the IK.

Everything is read through blark, a TwinCAT ST parser (the ``plc`` extra), not by regular expressions: the GVL's
constants are evaluated from its parse tree, the struct layouts computed from the parsed DUT declarations with
TwinCAT's alignment rules and compared with the numpy dtypes Python reads and writes over ADS, and FB_MagBotIK is
executed by the ST interpreter (magbot6d.plc.interpreter) against magbot6d.inverse_kinematics.
"""

from __future__ import annotations

import math
from functools import cache
from typing import Any

import numpy as np
import pytest

pytest.importorskip("blark")

from magbot6d import OutOfWorkspace, PlatformGeometry, inverse_kinematics
from magbot6d.backends import ads_config as contract
from magbot6d.backends.ads_config import AdsConfig, AdsSymbols
from magbot6d.backends.plc_runtime import StHarness
from magbot6d.plc import PLC_DIR, st_sources
from magbot6d.plc.interpreter import ArrayType, StProgram, StructType, layout, parse_st, type_size


@cache
def program() -> StProgram:
    """The contract's DUTs and GVL, parsed and evaluated (no POU needs to run here)."""
    names = [p for p in st_sources() if p.stem.startswith(("ST_", "GVL_"))]
    return StProgram(names)


def gvl(name: str) -> Any:
    return program().gvl("GVL_MagBot")[name]


# ---------------------------------------------------------------------------------------------- IK
IK_INPUTS = ("fX", "fY", "fZ", "fAlpha", "fBeta", "fGamma")


@cache
def ik_program() -> StProgram:
    return StProgram([PLC_DIR / "FB_MagBotIK.st"])


def run_st_ik(pose_mm_deg: np.ndarray) -> Any:
    p = ik_program()
    fb = p.new("FB_MagBotIK")
    p.call(fb, **{name: float(v) for name, v in zip(IK_INPUTS, pose_mm_deg, strict=True)})
    return fb


def test_ik_constants_equal_the_python_geometry() -> None:
    g = PlatformGeometry()
    fb = ik_program().new("FB_MagBotIK")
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
    declared = {name for name, _ in fb.vars.type.fields if name.startswith("c")}
    assert declared == set(expected)
    for name, value in expected.items():
        assert fb[name] == pytest.approx(value, rel=1e-15, abs=1e-12), name


def test_st_ik_equals_python_ik_on_random_poses() -> None:
    g = PlatformGeometry()
    rng = np.random.default_rng(7)
    n = 200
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
        assert st["bValid"] is True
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
    scale = np.array([1e3, 1e3, 1e3, 180 / math.pi, 180 / math.pi, 180 / math.pi])
    for _ in range(300):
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
        st_valid = run_st_ik(pose * scale)["bValid"]
        try:
            inverse_kinematics(tuple(pose))
            py_valid = True
        except OutOfWorkspace:
            py_valid = False
        assert st_valid == py_valid, pose


# ---------------------------------------------------------------------------------------------- GVL and DUTs
def test_gvl_constants_equal_the_python_contract() -> None:
    cfg = AdsConfig()
    assert gvl("cBufferSize") == cfg.buffer_size
    assert gvl("cLogSize") == cfg.log_size
    assert gvl("cHeartbeatTimeoutCycles") * cfg.cycle_time_ms == pytest.approx(200.0)
    assert gvl("cRestVelocity") == cfg.rest_velocity_mm_s
    assert gvl("cCycleTime") == pytest.approx(cfg.cycle_period)
    pairs = {
        "cMovers": contract.PLC_MOVERS,
        "cCmdNone": contract.CMD_NONE,
        "cCmdStream": contract.CMD_STREAM,
        "cCmdStop": contract.CMD_STOP,
        "cCmdReset": contract.CMD_RESET,
        "cStateIdle": contract.STATE_IDLE,
        "cStateStreaming": contract.STATE_STREAMING,
        "cStateSafeStop": contract.STATE_SAFE_STOP,
        "cStateStopping": contract.STATE_STOPPING,
        "cStateStarting": contract.STATE_STARTING,
        "cStopDecel": contract.STOP_DECEL_MM_S2,
        "cStopDecelRot": contract.STOP_DECEL_DEG_S2,
        "cMaxRampTime": contract.PLC_MAX_RAMP_TIME,
        "cMaxVelocity": contract.PLC_MAX_VELOCITY_MM_S,
        "cMaxVelocityRot": contract.PLC_MAX_VELOCITY_DEG_S,
        "cLimitMargin": contract.PLC_LIMIT_MARGIN,
        "cStartToleranceLin": contract.PLC_START_TOLERANCE_MM,
        "cStartToleranceRot": contract.PLC_START_TOLERANCE_DEG,
        "cFiniteLimit": contract.PLC_FINITE_LIMIT,
        "cStartTimeoutCycles": contract.PLC_START_TIMEOUT_CYCLES,
        "cCommandModeExternal": contract.COMMAND_MODE_EXTERNAL,
        "cFaultStopRequest": contract.FAULT_STOP_REQUEST,
        "cFaultUnderrun": contract.FAULT_UNDERRUN,
        "cFaultHeartbeat": contract.FAULT_HEARTBEAT,
        "cFaultSequence": contract.FAULT_SEQUENCE,
        "cFaultOverflow": contract.FAULT_OVERFLOW,
        "cFaultDriver": contract.FAULT_DRIVER,
        "cFaultSetpoint": contract.FAULT_SETPOINT,
        "cFlagRest": contract.FLAG_REST,
        "cFlagDetached": contract.FLAG_DETACHED,
        "cFeatureWrench": contract.FEATURE_WRENCH,
    }
    for name, value in pairs.items():
        assert gvl(name) == value, name
    faults = {v for k, v in pairs.items() if k.startswith("cFault")}
    assert faults == set(contract.FAULT_TEXT), "every PLC fault bit has a text in Python"
    assert gvl("nContractVersion") == contract.PLC_CONTRACT_VERSION


def test_the_plc_limits_are_looser_than_the_movers_spec() -> None:
    """The PLC's check is the last line of defence: it must never refuse what Python's (tighter) check allows."""
    from magbot6d.geometry import LAB_PLANT

    mover = LAB_PLANT.mover
    assert mover.velocity_max * 1e3 * 1.05 <= contract.PLC_MAX_VELOCITY_MM_S * contract.PLC_LIMIT_MARGIN
    assert math.degrees(mover.yaw_velocity_max) * 1.05 <= contract.PLC_MAX_VELOCITY_DEG_S * contract.PLC_LIMIT_MARGIN
    cfg = AdsConfig()
    assert cfg.start_tolerance_mm <= contract.PLC_START_TOLERANCE_MM
    assert cfg.start_tolerance_deg <= contract.PLC_START_TOLERANCE_DEG


def test_gvl_symbols_match_the_default_symbol_map() -> None:
    cfg = AdsConfig()
    symbols = AdsSymbols()
    declared = {name.lower(): t for name, t in program().gvl("GVL_MagBot").type.fields}
    for key, (_name, size, type_name) in {**cfg.expected_symbols(), **cfg.optional_symbols()}.items():
        scope, _, var = getattr(symbols, key).partition(".")
        if key == "online_change":  # TwinCAT's own, not the program's
            assert getattr(symbols, key) == "TwinCAT_SystemInfoVarList._AppInfo.OnlineChangeCnt"
            continue
        assert scope == "GVL_MagBot", key
        assert var.lower() in declared, f"{var} ([ads.symbols] {key}) is not declared in GVL_MagBot.st"
        t = declared[var.lower()]
        shown = str(t) if isinstance(t, ArrayType) else t.name
        assert " ".join(shown.split()) == type_name, key
        assert type_size(t) == size, key  # the size Python checks, from the parsed declaration


def _dtype_leaves(dtype: np.dtype, prefix: str = "", base: int = 0) -> list[tuple[str, int, int, str]]:
    """(path, offset, size, kind) of every scalar of a numpy dtype, arrays flattened in C order."""
    out = []
    assert dtype.fields is not None
    for name in dtype.names or ():
        sub, offset = dtype.fields[name][:2]
        shape = sub.shape
        scalar = sub.base
        for k in range(int(np.prod(shape)) if shape else 1):
            path = f"{prefix}{name}" + (f"[{k}]" if shape else "")
            out.append((path, base + offset + k * scalar.itemsize, scalar.itemsize, scalar.kind))
    return out


_KIND = {"LREAL": "f", "REAL": "f", "UDINT": "u", "DWORD": "u", "UINT": "u", "DINT": "i", "INT": "i", "BOOL": "b"}


@pytest.mark.parametrize(
    ("struct", "dtype"),
    [
        ("ST_MagBotSetpoint", contract.SETPOINT_DTYPE),
        ("ST_MagBotState", contract.STATE_DTYPE),
        ("ST_MagBotStatus", contract.STATUS_DTYPE),
        ("ST_MagBotImu", contract.IMU_DTYPE),
    ],
)
def test_dut_layout_equals_the_python_dtype(struct: str, dtype: np.dtype) -> None:
    """Every scalar of the parsed DUT at the offset, size and kind of the dtype's, under every pack mode."""
    t = program().types[struct.lower()]
    assert isinstance(t, StructType)
    assert [_snake(name) for name, _ in t.fields] == list(dtype.names or ())
    expected = [(offset, size, kind) for _, offset, size, kind in _dtype_leaves(dtype)]
    for pack in (1, 2, 4, 8):  # the "no padding under any pack mode" rule of CONTRACT.md
        leaves = layout(t, pack=pack)
        assert [(o, s, _KIND[k]) for _, o, s, k in leaves] == expected, pack
        assert type_size(t, pack=pack) == dtype.itemsize
    assert dtype.itemsize % 8 == 0


def _snake(name: str) -> str:
    import re

    bare = name[1:] if name[0] in "afnbs" and name[1].isupper() else name
    return re.sub(r"(?<!^)(?=[A-Z])", "_", bare).lower()


def test_stream_fb_uses_the_driver_calls_and_the_contract_names() -> None:
    """Every GVL_MagBot.x and stStatus.x the stream FB and MAIN use is declared (found in the parse tree)."""
    h = StHarness()
    fb = h.program.pous["fb_magbotstream"]
    calls = _called_members(fb)
    for call in ("StartExternalSetpointGeneration", "SetExternalSetpoint", "StopExternalSetpointGeneration"):
        assert call.lower() in calls
    used = _qualified_names(fb) | _qualified_names(h.program.pous["main"])
    declared = {name.lower() for name, _ in h.gvl.type.fields}
    assert used["gvl_magbot"] <= declared, used["gvl_magbot"] - declared


def _walk(node: Any) -> Any:
    import dataclasses

    if dataclasses.is_dataclass(node):
        yield node
        for f in dataclasses.fields(node):
            if f.name != "meta":
                yield from _walk(getattr(node, f.name))
    elif isinstance(node, list | tuple):
        for item in node:
            yield from _walk(item)


def _pou_nodes(pou: Any) -> Any:
    yield from _walk(pou.body)
    for method in pou.methods.values():
        yield from _walk(method.body)


def _called_members(pou: Any) -> set[str]:
    names = set()
    for node in _pou_nodes(pou):
        if type(node).__name__ in ("FunctionCallStatement", "FunctionCall"):
            name = node.name
            if type(name).__name__ == "MultiElementVariable" and name.elements:
                last = name.elements[-1]
                if type(last).__name__ == "FieldSelector":
                    names.add(str(last.field.name).lower())
    return names


def _qualified_names(pou: Any) -> dict[str, set[str]]:
    out: dict[str, set[str]] = {"gvl_magbot": set()}
    for node in _pou_nodes(pou):
        if type(node).__name__ == "MultiElementVariable" and str(node.name.name).lower() == "gvl_magbot":
            first = node.elements[0]
            out["gvl_magbot"].add(str(first.field.name).lower())
    return out


def test_stop_ramp_formulas_equal_the_emulator() -> None:
    """The ST ramp (M_PlanStop/M_StopStep, executed) against plc_emulator.stop_ramp, sample by sample."""
    pytest.importorskip("pyads")
    from magbot6d.backends.plc_emulator import stop_ramp

    p0 = np.array([[330.0, 360.0, 1.0, 0.0, 0.0, 10.0], [630.0, 360.0, 1.0, 0.0, 0.0, -4.0]])
    v0 = np.array([[400.0, -300.0, 0.0, 0.0, 0.0, 90.0], [380.0, -320.0, 0.0, 0.0, 0.0, 60.0]])
    pos, vel, acc = stop_ramp(p0, v0, 1e-3)
    h = StHarness()
    fb = h.program.program("MAIN")["fbStream"]
    fb["aLastPos"].data[:] = list(p0.ravel())
    fb["aLastVel"].data[:] = list(v0.ravel())
    fb["bExternalActive"] = True
    frame_call = h.program.pous["fb_magbotstream"].methods
    from magbot6d.plc.interpreter import _Frame

    frame = _Frame(h.program, fb, fb.vars, None)
    frame._call_method(fb, frame_call["m_planstop"], [], {})
    assert fb["nRampCycles"] == len(pos)
    for k in range(len(pos)):
        frame._call_method(fb, frame_call["m_stopstep"], [], {})
        np.testing.assert_allclose(np.reshape(fb["aOutPos"].data, (2, 6)), pos[k], atol=1e-9)
        np.testing.assert_allclose(np.reshape(fb["aOutVel"].data, (2, 6)), vel[k], atol=1e-9)
        np.testing.assert_allclose(np.reshape(fb["aOutAcc"].data, (2, 6)), acc[k], atol=1e-9)
    assert fb["bStopAfterSend"] is True  # the last sample and the stop share a cycle


def test_main_copies_the_scope_force_axes_in_contract_order() -> None:
    """MAIN's wrench copy, executed: MoverVector x, y, z, a, b, c into aWrench[mover, 1..6], the wrench columns
    of the contract (Fx, Fy, Fz, Tx, Ty, Tz); a swapped pair here would swap axes in every study silently."""
    h = StHarness()
    h.xpu.forces = {1: (1.0, 2.0, 3.0, 4.0, 5.0, 6.0), 2: (11.0, 12.0, 13.0, 14.0, 15.0, 16.0)}
    h.cycle(25)
    wrench = np.reshape(h.gvl["stStatus"]["aWrench"].data, (2, 6))
    np.testing.assert_array_equal(wrench, [[1, 2, 3, 4, 5, 6], [11, 12, 13, 14, 15, 16]])


def test_every_plc_source_parses_with_blark() -> None:
    """blark (a TwinCAT ST parser) accepts every shipped source, with no item it could not place."""
    for path in st_sources():
        code = parse_st(path.read_text(encoding="utf-8"), path.name)
        assert code.items, path.name
