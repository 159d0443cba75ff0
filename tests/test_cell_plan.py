"""The one plan and record types: validation, NPZ round trips, derived rates, bad files, atomic writes."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from magbot6d.cell import Plan, Record, Segment
from magbot6d.errors import ConfigError

PERIOD = 0.001


def _arrays(n: int = 50, k: int = 4, m: int = 2, seed: int = 0) -> dict[str, np.ndarray]:
    """Random but well-formed plan arrays (n rows, k movers, m MagBots on movers (0, 1), (2, 3), ...)."""
    rng = np.random.default_rng(seed)
    return {
        "time": 0.25 + PERIOD * np.arange(n),
        "position": rng.normal(size=(n, k, 6)),
        "velocity": rng.normal(size=(n, k, 6)),
        "acceleration": rng.normal(size=(n, k, 6)),
        "magbots": np.arange(2 * m).reshape(m, 2),
        "coupled": rng.random((n, m)) > 0.3,
        "platform": rng.normal(size=(n, m, 6)),
    }


def _plan(**over: object) -> Plan:
    a: dict[str, object] = dict(_arrays())
    a.update(over)
    return Plan(
        a["time"],  # type: ignore[arg-type]
        a["position"],  # type: ignore[arg-type]
        a["velocity"],  # type: ignore[arg-type]
        a["acceleration"],  # type: ignore[arg-type]
        a["magbots"],  # type: ignore[arg-type]
        a["coupled"],  # type: ignore[arg-type]
        a.get("platform"),  # type: ignore[arg-type]
        a.get("phases", (Segment("approach", 0, 20), Segment("work", 20, 50))),  # type: ignore[arg-type]
        str(a.get("name", "random")),
    )


def _same_plan(a: Plan, b: Plan) -> None:
    for key in ("time", "position", "velocity", "acceleration", "magbots", "coupled"):
        x, y = getattr(a, key), getattr(b, key)
        assert x.dtype == y.dtype, key
        np.testing.assert_array_equal(x, y, err_msg=key)  # bit-exact
    if a.platform is None:
        assert b.platform is None
    else:
        np.testing.assert_array_equal(a.platform, b.platform)
    assert a.phases == b.phases and a.name == b.name and a.derived == b.derived


# ---------------------------------------------------------------------------------------------- validation
def test_valid_plan_shape_and_readonly() -> None:
    plan = _plan()
    assert (len(plan), plan.mover_count, plan.magbot_count) == (50, 4, 2)
    assert plan.period == pytest.approx(PERIOD) and plan.duration == pytest.approx(49 * PERIOD)
    assert plan.phase("work") == slice(20, 50)
    with pytest.raises(ValueError):
        plan.position[0, 0, 0] = 1.0  # arrays are frozen
    with pytest.raises(ConfigError, match="no phase 'nope'"):
        plan.phase("nope")


@pytest.mark.parametrize(
    ("over", "match"),
    [
        ({"position": np.zeros((50, 4, 5))}, r"position must have shape \(50, \?, 6\), got \(50, 4, 5\)"),
        ({"position": np.zeros((49, 4, 6))}, r"position must have shape \(50, \?, 6\)"),
        ({"position": np.zeros((50, 0, 6))}, "at least one mover"),
        ({"velocity": np.zeros((50, 3, 6))}, r"velocity must have shape \(50, 4, 6\), got \(50, 3, 6\)"),
        ({"acceleration": np.zeros((50, 4))}, r"acceleration must have shape \(50, 4, 6\)"),
        ({"coupled": np.ones((50, 3), bool)}, r"coupled must have shape \(50, 2\), got \(50, 3\)"),
        ({"platform": np.zeros((50, 1, 6))}, r"platform must have shape \(50, 2, 6\)"),
        ({"time": np.zeros((50, 1))}, r"time must have shape \(\?\)"),
        ({"time": np.array([])}, "at least one row"),
        ({"position": [["a"] * 6] * 4}, "must be numbers"),
    ],
)
def test_shape_errors(over: dict[str, object], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        _plan(**over)


def test_time_must_be_even_and_increasing() -> None:
    time = 0.25 + PERIOD * np.arange(50)
    uneven = time.copy()
    uneven[30:] += 0.0004  # one step of 1.4 ms
    with pytest.raises(ConfigError, match=r"evenly spaced.*rows 29-30 are 1\.4 ms apart"):
        _plan(time=uneven)
    with pytest.raises(ConfigError, match="time must increase"):
        _plan(time=time[::-1].copy())
    with pytest.raises(ConfigError, match="time must increase"):
        _plan(time=np.full(50, 0.3))
    # round-off in the spacing (well below the 1e-6 relative tolerance) is accepted
    jitter = time + np.random.default_rng(1).uniform(-1e-13, 1e-13, 50)
    assert len(_plan(time=jitter)) == 50


@pytest.mark.parametrize(
    ("magbots", "match"),
    [
        ([[0, 4], [2, 3]], r"name mover indices \[\[0, 4\], \[2, 3\]\], but the plan has movers 0..3"),
        ([[-1, 1], [2, 3]], "but the plan has movers 0..3"),
        ([[0, 1], [1, 2]], "use a mover twice"),
        ([[0, 0], [2, 3]], "use a mover twice"),
    ],
)
def test_bad_magbots(magbots: list[list[int]], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        _plan(magbots=np.array(magbots))


@pytest.mark.parametrize("key", ["time", "position", "velocity", "acceleration"])
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_setpoints(key: str, bad: float) -> None:
    values = np.array(_arrays()[key], dtype=float)
    values.flat[17] = bad
    with pytest.raises(ConfigError, match=f"plan {key} holds NaN or inf"):
        _plan(**{key: values})


def test_platform_may_hold_nan_where_uncoupled_and_phases_are_checked() -> None:
    platform = _arrays()["platform"].copy()
    platform[3, 1] = np.nan
    assert np.isnan(_plan(platform=platform).platform[3, 1]).all()  # type: ignore[index]
    with pytest.raises(ConfigError, match="phase 'late' covers rows 40:51, outside 0:50"):
        _plan(phases=(Segment("late", 40, 51),))


# ---------------------------------------------------------------------------------------------- files
def test_save_load_round_trip_is_exact(tmp_path: Path) -> None:
    plan = _plan()
    path = plan.save(tmp_path / "sub" / "plan.npz")
    assert path == tmp_path / "sub" / "plan.npz" and path.is_file()
    back = Plan.load(path)
    _same_plan(plan, back)
    assert back.derived == ()
    # no platform, no MagBots
    bare = Plan(plan.time, plan.position, plan.velocity, plan.acceleration, np.zeros((0, 2), int), np.ones((50, 0)))
    again = Plan.load(bare.save(tmp_path / "bare.npz"))
    _same_plan(bare, again)
    assert again.magbot_count == 0 and again.platform is None
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["bare.npz", "plan.npz", "sub"]  # no temporaries left


def test_save_refuses_other_suffix(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"\.npz, not '\.csv'"):
        _plan().save(tmp_path / "plan.csv")
    assert not (tmp_path / "plan.csv").exists()


def test_minimal_file_defaults(tmp_path: Path) -> None:
    """A planner that writes only time and position: no MagBots, velocity and acceleration derived."""
    a = _arrays(n=30, k=3, m=0)
    np.savez(tmp_path / "min.npz", time=a["time"], position=a["position"])
    plan = Plan.load(tmp_path / "min.npz")
    assert plan.magbot_count == 0 and plan.coupled.shape == (30, 0) and plan.platform is None
    assert plan.derived == ("velocity", "acceleration") and plan.name == "min"
    # magbots given, coupled absent: always coupled
    np.savez(tmp_path / "pair.npz", time=a["time"], position=a["position"], magbots=np.array([[2, 0]]))
    pair = Plan.load(tmp_path / "pair.npz")
    assert pair.magbots.tolist() == [[2, 0]] and pair.coupled.all() and pair.coupled.shape == (30, 1)


def test_derived_rates_match_an_analytic_motion(tmp_path: Path) -> None:
    """x = A sin(w t), y = B cos(w t), gamma = G sin(w t): the derived rates are within the difference error.

    Second-order central differences err by about A w^3 dt^2 / 6 inside and A w^3 dt^2 / 3 at the (one-sided)
    ends: 1.3e-5 m/s here. The acceleration differentiates the derived velocity again: inside A w^4 dt^2 / 4,
    at the ends dominated by the velocity's end error over one period (about 2e-2 m/s^2 on A w^2 = 3.9)."""
    n, dt = 2001, PERIOD
    t = dt * np.arange(n)
    a_x, b_y, g, w = 0.1, 0.05, 0.15, 2.0 * math.pi
    pos = np.zeros((n, 2, 6))
    pos[:, 0, 0] = 0.5 + a_x * np.sin(w * t)
    pos[:, 0, 1] = 0.4 + b_y * np.cos(w * t)
    pos[:, 1, 5] = g * np.sin(w * t)
    pos[:, :, 2] = 0.001
    np.savez_compressed(tmp_path / "sine.npz", time=t, position=pos)
    plan = Plan.load(tmp_path / "sine.npz")
    assert plan.derived == ("velocity", "acceleration")
    vel = np.zeros_like(pos)
    acc = np.zeros_like(pos)
    vel[:, 0, 0], acc[:, 0, 0] = a_x * w * np.cos(w * t), -a_x * w * w * np.sin(w * t)
    vel[:, 0, 1], acc[:, 0, 1] = -b_y * w * np.sin(w * t), -b_y * w * w * np.cos(w * t)
    vel[:, 1, 5], acc[:, 1, 5] = g * w * np.cos(w * t), -g * w * w * np.sin(w * t)
    amp = max(a_x, b_y, g)
    v_err = np.abs(plan.velocity - vel)
    assert v_err.max() <= amp * w**3 * dt**2 / 3 * 1.1
    assert v_err[1:-1].max() <= amp * w**3 * dt**2 / 6 * 1.1
    a_err = np.abs(plan.acceleration - acc)
    assert a_err[2:-2].max() <= amp * w**4 * dt**2 / 4 * 1.5  # about 6e-5 inside
    assert a_err.max() <= 0.01 * amp * w * w  # within 1 % of the amplitude at the ends
    # only the absent one is derived
    np.savez_compressed(tmp_path / "v.npz", time=t, position=pos, velocity=vel)
    half = Plan.load(tmp_path / "v.npz")
    assert half.derived == ("acceleration",)
    np.testing.assert_array_equal(half.velocity, vel)
    assert np.abs(half.acceleration - acc)[1:-1].max() <= amp * w**4 * dt**2 / 6 * 1.1


def test_derived_survives_a_round_trip(tmp_path: Path) -> None:
    a = _arrays(n=30, k=2, m=0)
    np.savez(tmp_path / "min.npz", time=a["time"], position=a["position"])
    plan = Plan.load(tmp_path / "min.npz")
    assert plan.derived == ("velocity", "acceleration")
    assert Plan.load(plan.save(tmp_path / "again.npz")).derived == ("velocity", "acceleration")


def test_one_row_file_derives_zero_rates(tmp_path: Path) -> None:
    a = _arrays(n=1, k=2, m=1)
    np.savez(tmp_path / "one.npz", time=a["time"], position=a["position"], magbots=a["magbots"])
    plan = Plan.load(tmp_path / "one.npz")
    assert plan.period == 0.0 and not plan.velocity.any() and not plan.acceleration.any()


def test_record_round_trip(tmp_path: Path) -> None:
    plan = _plan()
    rng = np.random.default_rng(5)
    record = Record(
        plan,
        plan.position + rng.normal(scale=1e-4, size=plan.position.shape),
        rng.normal(size=(50, 4, 6)),
        rng.normal(size=(50, 2, 6)),
        {"backend": "sim", "cycle": "0.001"},
    )
    path = record.save(tmp_path / "run.npz")
    back = Record.load(path)
    _same_plan(plan, back.plan)
    for key in ("actual_position", "wrench", "platform_actual"):
        np.testing.assert_array_equal(getattr(record, key), getattr(back, key), err_msg=key)
    assert back.metadata == {"backend": "sim", "cycle": "0.001"}
    np.testing.assert_allclose(back.following_error(), record.following_error(), rtol=0, atol=0)
    # a record file is also a plan file of what ran
    _same_plan(plan, Plan.load(path))
    # optional parts absent
    bare = Record(plan, np.array(plan.position))
    again = Record.load(bare.save(tmp_path / "bare.npz"))
    assert again.wrench is None and again.platform_actual is None and again.metadata == {}
    np.testing.assert_array_equal(again.actual_position, plan.position)


def test_record_shape_errors(tmp_path: Path) -> None:
    plan = _plan()
    with pytest.raises(ConfigError, match=r"actual_position must have shape \(50, 4, 6\)"):
        Record(plan, np.zeros((50, 3, 6)))
    with pytest.raises(ConfigError, match=r"wrench must have shape \(50, 4, 6\)"):
        Record(plan, np.zeros((50, 4, 6)), np.zeros((49, 4, 6)))
    with pytest.raises(ConfigError, match=r"platform_actual must have shape \(50, 2, 6\)"):
        Record(plan, np.zeros((50, 4, 6)), None, np.zeros((50, 1, 6)))
    # a record file with the wrong actual_position names the file
    arrays = plan.arrays()
    arrays["actual_position"] = np.zeros((50, 3, 6))
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(ConfigError, match=r"bad\.npz: record actual_position must have shape"):
        Record.load(tmp_path / "bad.npz")
    # a plan file is not a record
    with pytest.raises(ConfigError, match="needs 'actual_position'"):
        Record.load(plan.save(tmp_path / "plan.npz"))


@pytest.mark.parametrize("cls", [Plan, Record])
def test_bad_files(tmp_path: Path, cls: type) -> None:
    text = tmp_path / "text.npz"
    text.write_text("time,x\n0,1\n")
    with pytest.raises(ConfigError, match=r"text\.npz is not a readable \.npz file"):
        cls.load(text)
    with pytest.raises(ConfigError, match=r"is a directory; give a \.npz plan or record file"):
        cls.load(tmp_path)
    with pytest.raises(ConfigError, match="does not exist"):
        cls.load(tmp_path / "missing.npz")
    a = _arrays()
    np.savez(tmp_path / "nopos.npz", time=a["time"], velocity=a["velocity"], actual_position=a["position"])
    with pytest.raises(ConfigError, match=r"nopos\.npz: a plan file needs the array 'position'; it has"):
        cls.load(tmp_path / "nopos.npz")
    np.savez(tmp_path / "pickle.npz", time=a["time"], position=np.array([{"x": 1}], dtype=object))
    with pytest.raises(ConfigError, match=r"pickle\.npz is not a readable \.npz file"):
        cls.load(tmp_path / "pickle.npz")


@pytest.mark.parametrize("cls", [Plan, Record])
def test_truncated_file(tmp_path: Path, cls: type) -> None:
    truncated = tmp_path / "cut.npz"
    truncated.write_bytes(_plan().save(tmp_path / "whole.npz").read_bytes()[:300])
    with pytest.raises(ConfigError, match=r"cut\.npz is not a readable \.npz file"):
        cls.load(truncated)


def test_bad_file_contents(tmp_path: Path) -> None:
    a = _arrays()
    pos = a["position"].copy()
    pos[4, 1, 2] = np.nan
    np.savez(tmp_path / "nan.npz", time=a["time"], position=pos)
    with pytest.raises(ConfigError, match=r"nan\.npz: time and position must be finite"):
        Plan.load(tmp_path / "nan.npz")
    np.savez(tmp_path / "shape.npz", time=a["time"], position=a["position"][:, :, :3])
    with pytest.raises(ConfigError, match=r"shape\.npz: position must have shape \(N, K, 6\) with N = 50"):
        Plan.load(tmp_path / "shape.npz")
    np.savez(tmp_path / "twice.npz", time=a["time"], position=a["position"], magbots=np.array([[0, 1], [1, 2]]))
    with pytest.raises(ConfigError, match=r"twice\.npz: plan magbots .* use a mover twice"):
        Plan.load(tmp_path / "twice.npz")
    np.savez(tmp_path / "info.npz", time=a["time"], position=a["position"], info=np.array("{not json"))
    with pytest.raises(ConfigError, match=r"info\.npz: the 'info' entry is not JSON"):
        Plan.load(tmp_path / "info.npz")
    phases = json.dumps({"phases": [["a", 0]]})
    np.savez(tmp_path / "ph.npz", time=a["time"], position=a["position"], info=np.array(phases))
    with pytest.raises(ConfigError, match=r"info\.phases must be a list of \[name, start, stop\]"):
        Plan.load(tmp_path / "ph.npz")


@pytest.mark.parametrize("cls", ["plan", "record"])
def test_writes_are_atomic(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, cls: str) -> None:
    """A write that fails midway (the compressor raising after some bytes) leaves the old file as it was."""
    old = _plan()
    obj = old if cls == "plan" else Record(old, np.array(old.position))
    path = obj.save(tmp_path / "file.npz")
    before = path.read_bytes()
    new = _plan(position=_arrays(seed=9)["position"])
    new_obj = new if cls == "plan" else Record(new, np.array(new.position))

    def broken(handle, **arrays):  # type: ignore[no-untyped-def]
        handle.write(b"PK\x03\x04 half a zip file")
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez_compressed", broken)
    with pytest.raises(OSError, match="disk full"):
        new_obj.save(path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["file.npz"]  # the temporary file is gone
    monkeypatch.undo()
    loaded = Plan.load(path)
    np.testing.assert_array_equal(loaded.position, old.position)
    # a failed first write leaves no file at all
    monkeypatch.setattr(np, "savez_compressed", broken)
    with pytest.raises(OSError):
        new_obj.save(tmp_path / "fresh.npz")
    assert not (tmp_path / "fresh.npz").exists()


def test_from_block_and_to_block_keep_the_setpoints() -> None:
    plan = _plan(magbots=np.array([[1, 2]]), coupled=np.ones((50, 1), bool), platform=np.zeros((50, 1, 6)))
    block = plan.to_block()
    back = Plan.from_block(block, magbots=((1, 2),))
    for key in ("time", "position", "velocity", "acceleration", "coupled", "platform"):
        np.testing.assert_array_equal(getattr(plan, key), getattr(back, key), err_msg=key)
    shifted = plan.shifted(10.0)
    assert shifted.time[0] == 10.0 and shifted.period == pytest.approx(plan.period)
    np.testing.assert_array_equal(shifted.position, plan.position)


def test_rows_is_the_window_of_every_array_with_its_phases_counted_from_its_first_row() -> None:
    plan = _plan()  # phases approach 0:20, work 20:50
    window = plan.rows(15, 30)
    a = _arrays()
    assert len(window) == 15 and window.name == plan.name
    for key in ("time", "position", "velocity", "acceleration", "coupled", "platform"):
        np.testing.assert_array_equal(getattr(window, key), a[key][15:30], err_msg=key)
    np.testing.assert_array_equal(window.magbots, plan.magbots)
    assert window.phases == (Segment("approach", 0, 5), Segment("work", 5, 15))
    assert plan.rows(25, 50).phases == (Segment("work", 0, 25),)  # a phase wholly before the window is left out
    for start, stop in ((-1, 10), (10, 10), (40, 51)):
        with pytest.raises(ConfigError, match="must lie within its 50 rows"):
            plan.rows(start, stop)
