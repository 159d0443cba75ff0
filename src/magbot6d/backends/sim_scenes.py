"""Simulation backends of the studies' scenes: a docking station (with its latches), the application's product.

Each is a :class:`~magbot6d.backends.sim.SimBackend` that also offers what only the simulation can see, as the
typed capabilities of :mod:`magbot6d.cell.capabilities`:

* :class:`DockingSimBackend`: :class:`~magbot6d.cell.capabilities.DockingTruth` (the spring pins' state machine
  runs after every physics step; the station's contact force is sampled every ``stride`` steps) and
  :class:`~magbot6d.cell.capabilities.PlatformTruth`; with a workpiece in the scene
  (:class:`WorkpieceDockingSimBackend`) also :class:`~magbot6d.cell.capabilities.WorkpieceTruth`;
* :class:`ApplicationSimBackend`: :class:`~magbot6d.cell.capabilities.ProductTruth` (place the product on the
  rack, where it is, what touches the rack and the container).

A study gets one from :func:`docking_backend` or :func:`application_backend` and drives it through the one
execution loop (:func:`magbot6d.motion.run.run_plan`) like any other backend: nothing here steps the plant
outside a queued setpoint.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from magbot6d.backends.sim import SimBackend
from magbot6d.cell.capabilities import DockingTrace
from magbot6d.geometry import LAB_PLANT, Plant

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.cell.station import Station
    from magbot6d.sim import Simulation
    from magbot6d.sim.application import ApplicationLayout
    from magbot6d.sim.docking import Latches

FloatArray = NDArray[np.float64]

TRACE_STRIDE = 10
"""Physics steps between two samples of the station's contact force (10 ms at 1 ms)."""


class DockingSimBackend(SimBackend):
    """A :class:`SimBackend` whose scene has docking stations: the latches run after every physics step.

    The drives get their own feed-forward only (``wrench_feedforward=False``): the MagBot's inverse dynamics
    would be handed back to the integrators when a pin lets go, which kicks the rails in the station.
    """

    def __init__(self, simulation: Simulation, latches: Latches, *, stride: int = TRACE_STRIDE) -> None:
        from magbot6d.sim.docking import station_geom_ids

        self._latches = latches
        self._stride = max(1, int(stride))
        self._station_geoms = station_geom_ids(simulation)
        self._trace_steps = 0
        self._trace_cycle: list[int] = []
        self._trace_time: list[float] = []
        self._trace_latched: list[tuple[bool, bool]] = []
        self._trace_force: list[float] = []
        self._events_seen = len(latches.events)
        super().__init__(simulation, cycle_period=simulation.timestep, wrench_feedforward=False, on_step=self._after)

    def _after(self) -> None:
        from magbot6d.sim.docking import station_contact_force

        self._latches.update()
        if self._trace_steps % self._stride == 0:
            sim = self.simulation
            self._trace_cycle.append(self._trace_steps)
            self._trace_time.append(float(sim.time))
            self._trace_latched.append(self._latches.latched)
            self._trace_force.append(station_contact_force(sim, self._station_geoms))
        self._trace_steps += 1

    # ------------------------------------------------------------------ DockingTruth
    def latched(self) -> tuple[bool, bool]:
        return self._latches.latched

    def docking_trace(self) -> DockingTrace:
        events = self._latches.events[self._events_seen :]
        self._events_seen = len(self._latches.events)
        released = {e.side for e in events if e.event == "released"}
        trace = DockingTrace(
            np.array(self._trace_cycle, dtype=np.intp),
            np.array(self._trace_time, dtype=float),
            np.array(self._trace_latched, dtype=bool).reshape(-1, 2),
            np.array(self._trace_force, dtype=float),
            (1 in released, 2 in released),
        )
        self._trace_cycle, self._trace_time, self._trace_latched, self._trace_force = [], [], [], []
        self._trace_steps = 0
        return trace


class WorkpieceDockingSimBackend(DockingSimBackend):
    """:class:`DockingSimBackend` with a workpiece on mover 2's top (:mod:`magbot6d.sim.workpiece`)."""

    def __init__(self, simulation: Simulation, latches: Latches, *, stride: int = TRACE_STRIDE) -> None:
        self._slips: list[FloatArray] = []
        super().__init__(simulation, latches, stride=stride)

    def _after(self) -> None:
        if self._trace_steps % self._stride == 0:
            self._slips.append(self.workpiece_slip())
        super()._after()

    def place_workpiece(self) -> None:
        from magbot6d.sim.workpiece import place_workpiece

        place_workpiece(self.simulation)
        self._slips = []

    def workpiece_slip(self) -> FloatArray:
        from magbot6d.sim.workpiece import workpiece_on_mover

        return workpiece_on_mover(self.simulation)

    def workpiece_trace(self) -> FloatArray:
        slips = np.array(self._slips, dtype=float).reshape(-1, 3)
        self._slips = []
        return slips


def docking_backend(
    station: Station,
    start: ArrayLike,
    plant: Plant = LAB_PLANT,
    *,
    seed: int = 0,
    workpiece: bool = False,
) -> DockingSimBackend:
    """A fresh simulation with ``station`` (where it truly stands), the MagBot latched at platform pose ``start``."""
    from magbot6d.sim import Simulation
    from magbot6d.sim.docking import Latches, docking_scene_edit
    from magbot6d.sim.workpiece import add_workpiece

    edit = docking_scene_edit(plant, (station,), extra=add_workpiece if workpiece else None)
    sim = Simulation(plant, seed=seed, scene_edit=edit)
    sim.reset(tuple(float(v) for v in np.asarray(start, dtype=float)))
    latches = Latches(sim, [station])
    latches.reset_states()
    cls = WorkpieceDockingSimBackend if workpiece else DockingSimBackend
    return cls(sim, latches)


class ApplicationSimBackend(SimBackend):
    """A :class:`SimBackend` of the application scene (rack, product, container, fork tool): ProductTruth."""

    def __init__(self, simulation: Simulation, home: ArrayLike, layout: ApplicationLayout) -> None:
        from magbot6d.sim.application import ProductHandle

        self._home = tuple(float(v) for v in np.asarray(home, dtype=float))
        self._layout = layout
        self._product = ProductHandle.of(simulation.model)
        model = simulation.model
        self._fixtures = frozenset(
            g for g in range(model.ngeom) if (model.geom(g).name or "").startswith(("rack/", "container/"))
        )
        super().__init__(simulation)

    def place_product(self, offset: tuple[float, float, float]) -> None:
        sim = self.simulation
        self.stop()
        sim.reset(self._home)
        home = self._layout.product_home + np.array([offset[0], offset[1], 0.0])
        self._product.place(sim.data, home, offset[2])
        self._restart()

    def product_state(self) -> tuple[FloatArray, float]:
        d = self.simulation.data
        return self._product.position(d), self._product.speed(d)

    def fixture_contacts(self) -> frozenset[str]:
        sim = self.simulation
        d = sim.data
        names = set()
        for c in d.contact[: d.ncon]:
            a, b = int(c.geom1), int(c.geom2)
            if a in self._fixtures or b in self._fixtures:
                other = b if a in self._fixtures else a
                names.add(sim.model.geom(other).name or f"geom {other}")
        return frozenset(names)

    def _restart(self) -> None:
        """After a reset of the simulation: the executed setpoint is the simulation's again, no feed-forward."""
        self.resync()
        self._time = 0.0


def application_backend(
    home: ArrayLike, plant: Plant = LAB_PLANT, layout: ApplicationLayout | None = None, *, seed: int = 0
) -> ApplicationSimBackend:
    """The application scene (:mod:`magbot6d.sim.application`) as a backend, the platform at ``home``."""
    from magbot6d.sim import Simulation
    from magbot6d.sim.application import LAYOUT, application_scene_edit

    where = LAYOUT if layout is None else layout
    sim = Simulation(plant, seed=seed, scene_edit=application_scene_edit(where), payloads=())
    sim.reset(tuple(float(v) for v in np.asarray(home, dtype=float)))
    return ApplicationSimBackend(sim, home, where)
