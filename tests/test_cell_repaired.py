"""A MagBot dropped at a station by its own movers and picked up by two others runs (issue 13): on the kinematic
backend, in the simulated cell (the MagBot's rails welded to whichever pair is seated in them, by the spring-pin
latches), over ADS with ideal movers; the record's coupling is the plan's, and the simulated MagBot is where the
plan puts it."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest

from magbot6d.backends.replay import KinematicBackend
from magbot6d.cell import Cell, Plan
from magbot6d.commands.cell import run_cell
from magbot6d.kinematics import Kinematics
from magbot6d.motion.run import run_plan
from magbot6d.planning.scenario import plan_scenario, scenario_from_dict

MOVERS = """
[[mover]]
[[mover]]
[[mover]]
tile = [0, 0]
[[mover]]
tile = [5, 3]
"""
SCENARIO = f"""
name = "repaired"
period_ms = PERIOD
[tiles]
columns = 6
rows = 4
{MOVERS}
[[magbot]]
movers = [1, 2]
tile = [2, 0]
[[station]]
name = "dock"
tile = [2, 2]
[[task]]
kind = "drop"
magbot = 1
station = "dock"
[[task]]
at_s = 0.1
kind = "move"
mover = 1
tile = [0, 3]
[[task]]
at_s = 0.1
kind = "move"
mover = 2
tile = [5, 0]
[[task]]
at_s = 0.2
kind = "pick_up"
magbot = 1
PICK
"""


@cache
def _planned(text: str) -> tuple[Plan, Cell]:
    import tomllib

    planner, plan, _ = plan_scenario(scenario_from_dict(tomllib.loads(text)))
    assert all(o.done for o in planner.outcomes), [o.reason for o in planner.outcomes]
    return plan, run_cell(planner, plan)


def _plan(period_ms: int, pick: str = "") -> tuple[Plan, Cell]:
    return _planned(SCENARIO.replace("PERIOD", str(period_ms)).replace("PICK", pick))


def _carried_pose(plan: Plan, cell: Cell, row: int) -> np.ndarray:
    """The plan's platform pose in ``row``: the forward kinematics of the pair that carries it (None coupled: the
    hold pose of the station it is left at)."""
    coupled = np.flatnonzero(plan.coupled[row])
    if not coupled.size:
        return np.array(cell.stations[0].hold_pose)
    a, b = plan.magbots[coupled[0]]
    kin = Kinematics(cell.plant.platform)
    return np.array(
        tuple(kin.forward(tuple(plan.position[row, a, [0, 1, 5]]), tuple(plan.position[row, b, [0, 1, 5]])))
    )


def test_the_plan_hands_the_magbot_to_two_other_movers() -> None:
    plan, cell = _plan(10)
    assert plan.repaired and cell.repaired
    np.testing.assert_array_equal(plan.magbots, [[0, 1], [2, 3]])
    assert cell.row_magbots() == (0, 0) and cell.home_rows() == (0,)
    assert cell.home_cell().magbots == ((0, 1),) and len(cell.stations) == 1
    assert cell.stations[0].hold_pose[:2] == pytest.approx((0.72, 0.60))  # the station on tile (2, 2)


def test_a_repaired_plan_runs_on_the_kinematic_backend() -> None:
    plan, cell = _plan(10)
    backend = KinematicBackend(cell=cell, initial_movers=plan.position[0], cycle_period=plan.period)
    record = run_plan(plan, backend, cell)
    # the record's coupling and pairs are the plan's
    np.testing.assert_array_equal(record.plan.coupled, plan.coupled)
    np.testing.assert_array_equal(record.plan.magbots, plan.magbots)
    np.testing.assert_array_equal(record.plan.ids, plan.ids)
    platforms = record.platform_actual
    assert platforms is not None and platforms.shape == (len(plan), 2, 6)
    np.testing.assert_array_equal(platforms[:, 0], platforms[:, 1])  # both rows are the one MagBot
    # carried by the pair the plan says, left where its pins let go (in the station: its hold pose, 0.4 mm short)
    for row in range(len(plan)):
        np.testing.assert_allclose(platforms[row, 0], _carried_pose(plan, cell, row), atol=1e-3)
    docked = ~plan.coupled.any(axis=1)
    assert docked.sum() > 100 and np.ptp(platforms[docked, 0], axis=0).max() == 0.0  # it does not move there
    np.testing.assert_allclose(platforms[-1, 0], _carried_pose(plan, cell, len(plan) - 1), atol=1e-9)


def test_the_repaired_scene_adds_an_inactive_carriage_and_nothing_else() -> None:
    pytest.importorskip("mujoco")
    import mujoco

    from magbot6d.backends.sim_cell import cell_simulation

    plan, cell = _plan(10)
    fixed = cell_simulation(cell.home_cell(), plan.position[0])
    both = cell_simulation(cell, plan.position[0])
    m, f = both.model, fixed.model
    assert (m.nbody, m.njnt, m.nu) == (f.nbody, f.njnt, f.nu)
    assert (m.ngeom - f.ngeom, m.neq - f.neq) == (4, 2)  # a dovetail rail on each new mover, a pin each
    eq = mujoco.mjtObj.mjOBJ_EQUALITY
    carry = [mujoco.mj_name2id(m, eq, f"magbot0/carry1_{side}") for side in (1, 2)]
    own = both.index.magbots[0].welds
    assert min(carry) >= 0 and not both.data.eq_active[carry].any() and both.data.eq_active[list(own)].all()
    # the scene of the fixed pair (today's) is untouched: the MagBot stands where it stood
    np.testing.assert_array_equal(both.platform_pose(0), fixed.platform_pose(0))


def test_run_plan_file_needs_the_station_of_a_repaired_plan(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from magbot6d.cli import app
    from magbot6d.config import save_plant

    plan, cell = _plan(10)
    plan.save(tmp_path / "plan.npz")
    save_plant(cell.plant, tmp_path / "plant.toml")
    args = ["run", "--plan", str(tmp_path / "plan.npz"), "--plant", str(tmp_path / "plant.toml")]
    result = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "r")])
    assert result.exit_code == 2 and "--station X,Y" in result.output, result.output
    result = CliRunner().invoke(app, ["run", "helix", "--station", "720,600"])
    assert result.exit_code == 2 and "--station is for --plan" in result.output


def _records(position: np.ndarray, plan: Plan, config: object) -> np.ndarray:
    """The plan's rows as the ADS backend packs them for the PLC (mm, deg)."""
    from magbot6d.backends.ads_config import SI_TO_PLC

    records = np.zeros(len(plan), config.layout.setpoint)  # type: ignore[attr-defined]
    records["time"] = plan.time
    records["pos"] = position * SI_TO_PLC
    records["vel"] = plan.velocity * SI_TO_PLC
    records["acc"] = plan.acceleration * SI_TO_PLC
    return records


def test_the_ads_chunk_check_reads_a_repaired_plan() -> None:
    from magbot6d.backends.ads_config import AdsConfig
    from magbot6d.backends.ads_guard import check_setpoints
    from magbot6d.errors import BackendError

    plan, cell = _plan(10)
    config = AdsConfig(movers=4, cycle_time_ms=10.0)
    pairs = cell.magbot_array()
    check_setpoints(_records(plan.position, plan, config), cell.plant, config, magbots=pairs, coupled=plan.coupled,
                    magbot_ids=plan.ids)  # fmt: skip
    close = plan.position.copy()
    seated = int(np.argmax(plan.coupled[:, 1]))
    close[:seated, 3, :2] = close[:seated, 2, :2] + [0.158, 0.0]  # the new pair 3 mm apart before it carries
    with pytest.raises(BackendError, match="clearance"):
        check_setpoints(_records(close, plan, config), cell.plant, config, magbots=pairs, coupled=plan.coupled,
                        magbot_ids=plan.ids)  # fmt: skip


@pytest.mark.slow  # two simulated drop-offs and pick-ups at 1 ms, about 15 s
def test_a_repaired_plan_runs_in_the_simulated_cell() -> None:
    pytest.importorskip("mujoco")
    from magbot6d.backends.sim_cell import open_cell_sim

    plan, cell = _plan(1)
    backend = open_cell_sim(cell, plan.position[0], cycle_period=plan.period)
    assert backend.latched(0) == (True, True) and backend.latched(1) == (False, False)
    record = run_plan(plan, backend, cell)
    np.testing.assert_array_equal(record.plan.coupled, plan.coupled)
    # the old pair's pins were pushed out at the station, the new pair's snapped in when it pulled it out
    assert backend.latched(0) == (False, False) and backend.latched(1) == (True, True)
    assert record.following_error().max() < 5e-4
    platforms = record.platform_actual
    assert platforms is not None
    want = np.array([_carried_pose(plan, cell, row) for row in range(len(plan))])
    error = platforms[:, 1] - want
    # the simulated MagBot where the plan puts it, at every row, within the plant's 5 mm clearance in x-y (the
    # planner keeps four times that between bodies), 1 mm in z, 1 deg (measured: 4.3 mm, 0.67 mm, 0.88 deg; the
    # largest in its first transport, where alpha swings with the acceleration, as on its own pair alone)
    assert np.hypot(error[:, 0], error[:, 1]).max() < cell.plant.mover_clearance
    assert np.abs(error[:, 2]).max() < 1e-3 and np.degrees(np.abs(error[:, 3:]).max()) < 1.0
    # carried by the new pair as by its own: the same scenario picked up by its own movers ends at the same pose
    own_plan, own_cell = _plan(1, "movers = [1, 2]")
    assert not own_plan.repaired
    own = open_cell_sim(own_cell, own_plan.position[0], cycle_period=own_plan.period)
    run_plan(own_plan, own, own_cell)
    np.testing.assert_allclose(want[-1], _carried_pose(own_plan, own_cell, len(own_plan) - 1), atol=1e-9)
    diff = backend.platform_truth(1) - own.platform_truth(0)
    assert np.abs(diff[:3]).max() < 2e-4 and np.degrees(np.abs(diff[3:]).max()) < 0.05


@pytest.mark.slow  # real time over ADS, 7 s
def test_a_repaired_plan_runs_over_ads_on_ideal_movers() -> None:
    from magbot6d.backends.ads import AdsBackend
    from magbot6d.backends.ads_config import AdsConfig
    from magbot6d.backends.plc_emulator import PlcEmulator

    plan, cell = _plan(10)
    config = AdsConfig(movers=4, cycle_time_ms=10.0, timeout_ms=2000, watchdog_ms=1000)
    with (
        PlcEmulator(config, initial_pose=plan.position[0], lifetime_s=30.0) as emulator,
        AdsBackend(emulator.net_id, emulator.address, config=config, cell=cell) as backend,
    ):
        record = run_plan(plan, backend, cell, lookahead=50)
    np.testing.assert_allclose(record.plan.position, plan.position, atol=1e-9)  # the PLC executed every row
    np.testing.assert_array_equal(record.plan.coupled, plan.coupled)
    assert record.following_error().max() < 1e-6


def test_the_emulated_plc_with_the_simulated_cell_refuses_a_scenario_that_drops_a_magbot(tmp_path: Path) -> None:
    from magbot6d.commands.emulator import _scenario_plant
    from magbot6d.errors import ConfigError

    path = tmp_path / "repaired.toml"
    path.write_text(SCENARIO.replace("PERIOD", "10").replace("PICK", ""))
    with pytest.raises(ConfigError, match="--model echo"):
        _scenario_plant(path, "sim", 0.01)
    model, start = _scenario_plant(path, "echo", 0.01)  # ideal movers run it (the slow ADS test above)
    assert model is None and start.shape == (4, 6)
