"""The machine-side docking verdicts (``experiments.machine_docking``: load transfer from the controllers' z forces,
following errors, machine stops) checked against physics: the same study on the simulation through a
:class:`~magbot6d.backends.sim.SimBackend` whose latches run every step, compared with the simulation's truth."""

from __future__ import annotations

import pytest

pytest.importorskip("mujoco")

from magbot6d.backends.sim import SimBackend
from magbot6d.experiments.docking import make_simulation, start_pose
from magbot6d.experiments.machine_docking import run_machine_docking, weight_share
from magbot6d.geometry import LAB_PLANT
from magbot6d.motion.docking import DEFAULT_STATION, Station


def _machine_study_on_the_simulation(true: Station) -> tuple[dict, tuple[bool, bool]]:
    sim, latches = make_simulation(true)
    sim.reset(start_pose(DEFAULT_STATION))
    latches.reset_states()
    backend = SimBackend(sim, cycle_period=sim.timestep, on_step=latches.update)
    try:
        metrics = run_machine_docking(backend, 1, station=DEFAULT_STATION)
    finally:
        backend.close()
    return metrics, latches.latched


def test_load_transfer_verdicts_agree_with_the_simulated_latches() -> None:
    metrics, latched = _machine_study_on_the_simulation(DEFAULT_STATION)
    drop, pick = metrics["drop_off"]["runs"][0], metrics["pick_up"]["runs"][0]
    assert drop["success"] is True and pick["success"] is True
    assert metrics["verdict_source"] == "load_transfer"
    assert latched == (True, True)  # the truth: released at the station, latched again by the pick-up
    share = weight_share(LAB_PLANT)
    for run in (drop, pick):
        change = run["metrics"]["z_force_change_N"]
        # The simulated controllers shed and take up the MagBot's weight share (its docking parts weigh in too).
        assert all(0.95 * share < abs(c) < 1.1 * share for c in change), change


def test_a_misplaced_station_is_never_reported_as_a_success() -> None:
    """The station 2 mm off where the plan believes it: the simulated drop-off jams, and so says the machine."""
    metrics, latched = _machine_study_on_the_simulation(DEFAULT_STATION.offset(dx=-0.002, dy=0.0, dyaw=0.0))
    drop = metrics["drop_off"]["runs"][0]
    assert drop["success"] is False and drop["failure"] == "jam"
    assert metrics["pick_up"]["runs"] == []  # the run stops after a failure
    assert latched == (False, False)
