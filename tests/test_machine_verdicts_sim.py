"""The machine-side docking verdicts (load transfer from the controllers' z forces, following errors, plant stops)
checked against physics: the one docking study on one simulated plant (:class:`MachineCell` over the docking
simulation backend, trials back to back as on a machine), its machine verdicts compared with the simulation's
ground truth (the latches, the station's forces, the platform's true pose), which the study reports beside them."""

from __future__ import annotations

import pytest

pytest.importorskip("mujoco")

from magbot6d.backends.sim_scenes import docking_backend
from magbot6d.cell.capabilities import DockingTruth, PlatformTruth, missing
from magbot6d.experiments.docking import MachineCell, run_docking, start_pose
from magbot6d.experiments.docking_verdicts import weight_share
from magbot6d.geometry import LAB_PLANT
from magbot6d.motion.docking import DEFAULT_STATION, Station


def _study_on_one_simulated_plant(true: Station, trials: int = 1) -> tuple[dict, tuple[bool, bool]]:
    backend = docking_backend(true, start_pose(DEFAULT_STATION))
    assert missing(backend, DockingTruth, PlatformTruth) == []
    try:
        metrics = run_docking(trials, cell=MachineCell(backend), station=DEFAULT_STATION).to_json()
        latched = backend.latched()
    finally:
        backend.close()
    return metrics, latched


def test_load_transfer_verdicts_agree_with_the_simulated_latches() -> None:
    metrics, latched = _study_on_one_simulated_plant(DEFAULT_STATION)
    drop, pick = metrics["drop_off"]["runs"][0], metrics["pick_up"]["runs"][0]
    assert drop["success"] is True and pick["success"] is True  # the truth
    assert metrics["verdict_source"] == "simulation_truth"
    assert metrics["machine_verdict_source"] == "load_transfer"
    for run in (drop, pick):  # the machine's verdict, from the record alone, says the same
        assert run["machine"]["success"] is True and run["machine"]["verdict_source"] == "load_transfer"
        assert run["agree"] is True
    assert metrics["agreement"] == {"drop_off": {"compared": 1, "agree": 1}, "pick_up": {"compared": 1, "agree": 1}}
    assert latched == (True, True)  # the truth: released at the station, latched again by the pick-up
    share = weight_share(LAB_PLANT)
    for run in (drop, pick):
        change = run["metrics"]["z_force_change_N"]
        # The simulated controllers shed and take up the MagBot's weight share (its docking parts weigh in too).
        assert all(0.95 * share < abs(c) < 1.1 * share for c in change), change


def test_a_misplaced_station_is_never_reported_as_a_success() -> None:
    """The station 2 mm off where the plan believes it: the simulated drop-off jams, and so says the machine."""
    metrics, latched = _study_on_one_simulated_plant(DEFAULT_STATION.offset(dx=-0.002, dy=0.0, dyaw=0.0), trials=2)
    drop = metrics["drop_off"]["runs"][0]
    assert drop["success"] is False and drop["failure"] == "jam"  # the truth
    assert drop["machine"]["success"] is False and drop["machine"]["failure"] == "jam"  # what a machine sees
    assert drop["agree"] is True
    assert metrics["pick_up"]["runs"] == []  # the run stops after a failure, as on a machine
    assert metrics["stopped"] is not None and "stopped after trial 1" in metrics["stopped"]
    assert latched == (False, False)
