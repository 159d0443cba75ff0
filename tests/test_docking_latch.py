"""Docking station and latch: geometry clearances, counter-pin release, resting on the forks, the dovetail guide."""

from __future__ import annotations

import math

import numpy as np
import pytest

from magbot6d import ConfigError
from magbot6d.motion.docking import dock_pose, hold_movers, pre_dock_pose
from magbot6d.sim.docking import DEFAULT_STATION, DockGeometry, Latches, PinState, Station


@pytest.fixture(scope="module")
def docked():
    """A simulation with the docking station, and its latches (the physics under the docking backend)."""
    from magbot6d.sim import Simulation
    from magbot6d.sim.docking import docking_scene_edit

    sim = Simulation(scene_edit=docking_scene_edit(stations=(DEFAULT_STATION,)))
    return sim, Latches(sim, [DEFAULT_STATION])


def _settle(sim, latches, seconds: float) -> None:
    for _ in range(round(seconds / sim.timestep)):
        sim.step()
        latches.update()


def test_geometry_has_clearance_when_carried(docked) -> None:
    sim, latches = docked
    sim.reset(pre_dock_pose(DEFAULT_STATION))
    latches.reset_states()
    assert latches.latched == (True, True)
    assert sim.data.ncon == 0  # dovetail, saddles and station touch nothing while carried
    for i in range(2):
        np.testing.assert_allclose(latches.seat_offset(i), 0.0, atol=1e-6)


def test_counter_pin_releases_and_the_magbot_rests_on_the_forks_by_contact(docked) -> None:
    sim, latches = docked
    station = DEFAULT_STATION
    sim.reset(dock_pose(station))  # inside the forks, pins in
    latches.reset_states()
    assert sim.data.ncon == 0
    sim.step()
    latches.update()
    assert latches.states == [PinState.GUIDED, PinState.GUIDED]
    assert [e.event for e in latches.events] == ["released", "released"]
    welds = sim.index.magbots[0].welds
    assert not sim.data.eq_active[welds[0]] and not sim.data.eq_active[welds[1]]
    # Pressed pins stay out although the rails sit at their end stops.
    _settle(sim, latches, 0.4)
    assert latches.latched == (False, False)
    pose = np.array(tuple(sim.platform_pose(0)))
    hold = np.array(station.hold_pose)
    assert 0.0 < hold[2] - pose[2] < 0.001  # sank onto the prongs by the saddle clearance, no more
    assert np.linalg.norm(pose[:2] - hold[:2]) < 0.0015
    # Carried by contact: station geoms touch the saddles.
    names = {sim.model.geom(int(g)).name for c in sim.data.contact[: sim.data.ncon] for g in (c.geom1, c.geom2)}
    assert any(n.startswith("station/prong") for n in names)
    assert any("saddle" in n for n in names)


def test_dovetail_guides_across_and_frees_along_the_rail(docked) -> None:
    sim, latches = docked
    station = DEFAULT_STATION
    sim.reset(dock_pose(station))
    latches.reset_states()
    _settle(sim, latches, 0.2)
    movers = hold_movers(sim.plant, station)
    # Slide mover 1 outward by 20 mm along its rail, push mover 2 2 mm across it (towards the stop).
    target = movers.copy()
    target[0, 0] -= 0.02
    target[1, 1] += 0.002
    steps = 300
    for k in range(1, steps + 1):
        s = 0.5 - 0.5 * math.cos(math.pi * k / steps)
        sim.set_mover_targets(
            0, movers[0] + s * (target[0] - movers[0]), movers[1] + s * (target[1] - movers[1]), coupled=False
        )
        sim.step()
        latches.update()
    _settle(sim, latches, 0.2)
    off1, off2 = latches.seat_offset(0), latches.seat_offset(1)
    assert off1[0] == pytest.approx(-0.02, abs=0.0005)  # free along the rail
    assert abs(off2[1]) < 0.0006  # 2 mm commanded across: held to the play (0.3 mm) plus contact compliance
    assert latches.states[0] is PinState.GUIDED


def test_pin_snaps_in_only_at_the_end_stop_away_from_the_station(docked) -> None:
    sim, latches = docked
    sim.reset(pre_dock_pose(DEFAULT_STATION))
    latches.reset_states()
    welds = sim.index.magbots[0].welds
    sim.data.eq_active[welds[0]] = 0  # pull pin 1 by hand; its rail is still seated
    latches.reset_states()
    assert latches.states[0] is PinState.GUIDED
    sim.step()
    latches.update()
    assert latches.states[0] is PinState.LATCHED and sim.data.eq_active[welds[0]]
    assert latches.events[-1].event == "latched"


def test_bad_inputs_raise() -> None:
    with pytest.raises(ConfigError):
        Station(math.nan, 0.3)
    with pytest.raises(ConfigError):
        DockGeometry(rail_length=-0.1)
    with pytest.raises(ConfigError):
        Latches(object(), [DEFAULT_STATION])
