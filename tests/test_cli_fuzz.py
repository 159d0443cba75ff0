"""A property-based fuzz of the command line over options, plant files, plan files and CSVs (hypothesis).

Whatever a user types or hands in, the command ends with exit 0 or 2, never a traceback, prints strict JSON
with ``--json`` when it succeeds, leaves every input file as it was and overwrites no file that was there.
The default set runs the cheap commands (ik, fk, check, calibrate gear-ratio, analyze accuracy, plant loading)
on 40 inputs (about 4 s); ``-m slow`` runs a few thousand, workspace (a PNG per run) included.
"""

from __future__ import annotations

import functools
import hashlib
import io
import json
import math
import os
import tempfile
from dataclasses import dataclass, fields
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
import typer.main
import typer.testing
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from magbot6d.backends.ads_config import AdsConfig
from magbot6d.cell import Plan
from magbot6d.cli import app
from magbot6d.config import plant_to_dict
from magbot6d.geometry import LAB_PLANT

runner = CliRunner()

# ---------------------------------------------------------------------------------------------- strategies
NASTY_TEXT = ["", " ", "abc", "nan", "-nan", "inf", "-inf", "1e308", "-1e308", "1e-320", "1e400", "0x10", "1,5",
              "[/]", "[bold]x[/]", ":abc:", ":smile:", "-0", "1_0", "\x00", "é", "9" * 40]  # fmt: skip
number_text = st.one_of(
    st.sampled_from(NASTY_TEXT),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(10**30), 10**30).map(str),
    st.floats(-1000.0, 1000.0).map(lambda v: f"{v:g}"),
)
# Poses near the workspace (so that some pass) and anywhere else.
near_ik = st.tuples(
    st.floats(200, 760).map(str),
    st.floats(100, 620).map(str),
    st.floats(195, 290).map(str),
    st.floats(-20, 20).map(str),
    st.floats(-20, 20).map(str),
    st.floats(-400, 400).map(str),
)
near_fk = st.tuples(
    st.floats(100, 500).map(str),
    st.floats(100, 620).map(str),
    st.floats(-200, 200).map(str),
    st.floats(350, 900).map(str),
    st.floats(100, 620).map(str),
    st.floats(-200, 200).map(str),
)
six_numbers = st.one_of(near_ik, near_fk, st.tuples(*[number_text] * 6))

_LAB = plant_to_dict(LAB_PLANT)
PLANT_KEYS = {table: list(values) for table, values in _LAB.items()}
PLANT_KEYS["ads"] = [f.name for f in fields(AdsConfig) if f.name != "symbols"]
TOML_VALUES = ["nan", "inf", "-inf", "1e400", "-0.0", "0", "-1", "1e-300", "1e300", "50", "0.12", "100000",
               "99999999999999999999", "true", '"x"', '"[/]"', '":abc:"', "[1, 2]", "[[0, 0]]", "[[99, 99]]",
               '"1.2.3"', '"192.168.0.10:70000"', '"192.168.0.10"', "65536", "851", '"""\nmulti\nline"""',
               "{a = 1}", "2024-01-01"]  # fmt: skip


def _toml_value(table: str, key: str) -> st.SearchStrategy[str]:
    lab = _LAB.get(table, {}).get(key)
    plausible = st.floats(0.5 * lab, 2.0 * lab).map(repr) if isinstance(lab, float) and lab > 0 else st.just(repr(lab))
    return st.one_of(st.sampled_from(TOML_VALUES), plausible, st.floats().map(lambda v: repr(v).replace("nan", "nan")))


@st.composite
def plant_text(draw: st.DrawFn) -> bytes:
    kind = draw(st.sampled_from(["toml", "toml", "toml", "bytes", "text"]))
    if kind == "bytes":
        return draw(st.binary(max_size=200))
    if kind == "text":
        return draw(st.text(max_size=200)).encode("utf-8", "surrogatepass")
    lines: list[str] = []
    for table in draw(st.lists(st.sampled_from([*PLANT_KEYS, "bogus"]), max_size=4, unique=True)):
        lines.append(f"[{table}]")
        keys = PLANT_KEYS.get(table, ["x_mm"])
        for key in draw(st.lists(st.sampled_from([*keys, "columns", "nonsense", "size_x"]), max_size=4, unique=True)):
            lines.append(f"{key} = {draw(_toml_value(table, key))}")
    newline = draw(st.sampled_from(["\n", "\r\n"]))
    return newline.join(lines).encode("utf-8")


@st.composite
def calibration_csv(draw: st.DrawFn) -> bytes:
    header = draw(
        st.sampled_from(
            [
                "axis,mover_deg,tilt_deg",
                "axis,mover_deg,tilt_deg,tilt_deg",
                "axis,mover_deg",
                "",
                "time_s,axis,mover_deg,tilt_deg",
            ]
        )
    )
    rows = []
    for k in range(draw(st.integers(0, 8))):
        axis = draw(st.sampled_from(["alpha", "beta", "gamma", ""]))
        mover = draw(st.one_of(st.just(str(10 * k)), number_text))
        tilt = draw(st.one_of(st.just(f"{-0.12 * 10 * k:.3f}"), st.just("1"), number_text))
        extra = draw(st.sampled_from(["", ",5", ",,"]))
        time = draw(st.sampled_from([str(k), "0", "x"])) + "," if header.startswith("time_s") else ""
        rows.append(f"{time}{axis},{mover},{tilt}{extra}")
    return "\n".join([header, *rows]).encode("utf-8")


@st.composite
def accuracy_csv(draw: st.DrawFn) -> bytes:
    header = draw(
        st.sampled_from(
            [
                "time_s,x_set_mm,x_meas_mm",
                "time_s,x_set_mm,x_meas_mm,x_meas_mm",
                "x_set_m,x_meas_m",
                "time_s,z_set_mm",
                "time_s,z_set_mm,z_meas_mm,segment",
                "a,b",
            ]
        )
    )
    width = len(header.split(","))
    rows = []
    for k in range(draw(st.integers(0, 8))):
        cells = [draw(st.one_of(st.just(str(k)), st.just("250"), number_text)) for _ in range(width)]
        if draw(st.booleans()):
            cells[0] = str(k * 0.001)
        if draw(st.integers(0, 5)) == 0:
            cells.append("7")  # a row longer than the header
        rows.append(",".join(cells))
    return "\n".join([header, *rows]).encode("utf-8")


def _valid_plan() -> Plan:
    n = 20
    t = np.arange(n) * 0.001
    pos = np.zeros((n, 2, 6))
    half = 0.5 * LAB_PLANT.platform.mover_distance(0.24)
    pos[:, 0, :3] = (0.48 - half, 0.36, LAB_PLANT.platform.flight_height)
    pos[:, 1, :3] = (0.48 + half, 0.36, LAB_PLANT.platform.flight_height)
    zeros = np.zeros_like(pos)
    return Plan(t, pos, zeros, zeros.copy(), np.array([[0, 1]]), np.ones((n, 1), bool), name="rest")


@functools.cache
def _valid_plan_bytes() -> bytes:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "p.npz"
        _valid_plan().save(path)
        return path.read_bytes()


@st.composite
def plan_bytes(draw: st.DrawFn) -> bytes:
    data = _valid_plan_bytes()
    kind = draw(st.sampled_from(["valid", "array", "array", "truncate", "bytes"]))
    if kind == "valid":
        return data
    if kind == "truncate":
        return data[: draw(st.integers(0, len(data) - 1))]
    if kind == "bytes":
        return draw(st.binary(max_size=300))
    with np.load(io.BytesIO(data), allow_pickle=False) as npz:
        arrays = {k: np.array(npz[k]) for k in npz.files}
    key = draw(st.sampled_from(sorted(arrays)))
    value = arrays[key]
    change = draw(st.sampled_from(["nan", "huge", "shape", "text", "negative"]))
    if change == "nan" and value.dtype.kind == "f" and value.size:
        value = value.copy()
        value.flat[draw(st.integers(0, value.size - 1))] = math.nan
    elif change == "huge" and value.dtype.kind in "fi" and value.size:
        value = value * 1e30 if value.dtype.kind == "f" else value + 10**9
    elif change == "shape":
        value = value.reshape(-1)[: max(0, value.size - 1)]
    elif change == "text":
        value = np.array("[/] :abc:")
    elif change == "negative" and value.dtype.kind == "f":
        value = -value
    arrays[key] = value
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)  # type: ignore[arg-type]
    return buffer.getvalue()


@dataclass
class Case:
    args: list[str]
    files: dict[str, bytes]


@st.composite
def cheap_case(draw: st.DrawFn) -> Case:
    files: dict[str, bytes] = {}
    plant_arg: list[str] = []
    plant_kind = draw(st.sampled_from(["none", "lab", "file", "file", "dir", "missing", "markup"]))
    if plant_kind == "lab":
        plant_arg = ["--plant", "lab"]
    elif plant_kind == "file":
        files["plant.toml"] = draw(plant_text())
        plant_arg = ["--plant", "plant.toml"]
    elif plant_kind == "dir":
        plant_arg = ["--plant", "."]
    elif plant_kind == "missing":
        plant_arg = ["--plant", "nowhere.toml"]
    elif plant_kind == "markup":
        files["[red]p[/]:abc:.toml"] = draw(plant_text())
        plant_arg = ["--plant", "[red]p[/]:abc:.toml"]
    as_json = ["--json"] if draw(st.booleans()) else []
    command = draw(st.sampled_from(["ik", "fk", "check", "gear", "accuracy"]))
    if command == "ik":
        return Case(["ik", *draw(six_numbers), *plant_arg, *as_json], files)
    if command == "fk":
        z_mover = draw(st.one_of(st.just([]), number_text.map(lambda v: ["--z-mover", v])))
        return Case(["fk", *draw(six_numbers), *z_mover, *plant_arg, *as_json], files)
    if command == "check":
        files["plan.npz"] = draw(plan_bytes())
        return Case(["check", "plan.npz", *plant_arg, *as_json], files)
    if command == "gear":
        files["cal.csv"] = draw(calibration_csv())
        return Case(["calibrate", "gear-ratio", "cal.csv", *as_json], files)
    files["log.csv"] = draw(accuracy_csv())
    return Case(["analyze", "accuracy", "log.csv", *as_json], files)


@st.composite
def slow_case(draw: st.DrawFn) -> Case:
    if draw(st.integers(0, 9)) == 0:  # a PNG per run: a tenth of the slow set
        out = draw(st.sampled_from(["w.png", "existing.png", "[/]:abc:.png", ".", "sub/w.png", "existing.png/x.png"]))
        files = {"existing.png": b"the user's picture"}
        plant = draw(st.one_of(st.just([]), plant_text().map(lambda _: ["--plant", "lab"])))
        return Case(["workspace", "--out", out, *plant, "--json"], files)
    return draw(cheap_case())


# ---------------------------------------------------------------------------------------------- the property
def _no_nan(value: str) -> object:
    raise ValueError(f"not strict JSON: {value}")


def _digests(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@functools.cache
def _command() -> object:
    return typer.main.get_command(app)


def check_case(case: Case) -> None:
    # typer builds the click command tree on every CliRunner.invoke (about a second for magbot6d's ~30 commands
    # here); the fuzz builds it once. Nothing in a command depends on a fresh tree.
    with mock.patch.object(typer.testing, "_get_command", lambda _app: _command()):
        _check_case(case)


def _check_case(case: Case) -> None:
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        for rel, data in case.files.items():
            (folder / rel).parent.mkdir(parents=True, exist_ok=True)  # "[red]p[/]..." is a folder "[red]p[" too
            (folder / rel).write_bytes(data)
        before = _digests(folder)
        cwd = os.getcwd()
        os.chdir(folder)
        try:
            result = runner.invoke(app, case.args)
        finally:
            os.chdir(cwd)
        output = result.stdout + result.stderr
        assert result.exit_code in (0, 2), (case.args, result.exit_code, output, result.exception)
        assert result.exception is None or isinstance(result.exception, SystemExit), (case.args, result.exception)
        assert "Traceback" not in output and "internal error" not in output, (case.args, output)
        if result.exit_code == 2:
            assert "error:" in result.stderr, (case.args, output)
        if "--json" in case.args and result.exit_code == 0:
            json.loads(result.stdout, parse_constant=_no_nan)  # exactly one strict JSON object
        after = _digests(folder)
        changed = [rel for rel, digest in before.items() if after.get(rel) != digest]
        assert not changed, (case.args, "changed or removed an input", changed)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow], database=None)
@given(cheap_case())
def test_fuzz_cheap_commands(case: Case) -> None:
    check_case(case)


@pytest.mark.slow
@settings(max_examples=3000, deadline=None, suppress_health_check=[HealthCheck.too_slow], database=None)
@given(slow_case())
def test_fuzz_few_thousand_inputs(case: Case) -> None:
    check_case(case)
