"""Where the docking study's trials run: a fresh simulation per trial, or one machine whose station stands where
it is mounted (:mod:`magbot6d.experiments.docking`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from magbot6d.cell.backend import Backend
from magbot6d.cell.station import Station
from magbot6d.experiments.docking_trials import LOOKAHEAD
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.motion.guarded_docking import INSERTION, MACHINE_INSERTION
from magbot6d.motion.insertion import InsertionParameters


class DockingCell(Protocol):
    """Where docking trials run: a fresh plant per trial (a simulation) or one machine."""

    fresh: bool
    """True: every trial gets a new plant with the station where the trial says (and may be misplaced)."""
    insertion_parameters: InsertionParameters
    """The guarded insertion's parameters for this cell's host and plant (its decision latency)."""

    def open(self, true: Station, start: np.ndarray, seed: int, *, workpiece: bool = False) -> Backend:
        """The backend of a trial: station truly at ``true``, the platform at ``start`` (or brought there)."""
        ...

    def done(self, backend: Backend) -> None:
        """The trial is over (a fresh plant is closed; a machine stays open)."""
        ...


@dataclass
class SimulatedCell:
    """A fresh simulation per trial (:func:`magbot6d.backends.sim_scenes.docking_backend`): the station's true
    pose is the trial's, the MagBot starts latched at the trial's start pose."""

    plant: Plant = LAB_PLANT
    fresh: bool = True
    insertion_parameters: InsertionParameters = INSERTION
    """A simulation executes what is queued when it is read: 10 ms decisions, 10 ms queued."""

    def open(self, true: Station, start: np.ndarray, seed: int, *, workpiece: bool = False) -> Backend:
        from magbot6d.backends.sim_scenes import docking_backend

        return docking_backend(true, start, self.plant, seed=seed, workpiece=workpiece)

    def done(self, backend: Backend) -> None:
        backend.close()


@dataclass
class MachineCell:
    """One machine (or any one backend): the station stands where it is; trials run back to back."""

    backend: Backend
    plant: Plant = LAB_PLANT
    fresh: bool = False
    insertion_parameters: InsertionParameters = MACHINE_INSERTION
    """A machine over a network: the PLC executes one setpoint per cycle while the host decides, so more is kept
    queued and the contact speeds are slower (:meth:`~magbot6d.motion.insertion.InsertionParameters.for_host`)."""

    def open(self, true: Station, start: np.ndarray, seed: int, *, workpiece: bool = False) -> Backend:
        del true, seed, workpiece
        from magbot6d.experiments.machine import go_to
        from magbot6d.motion.run import platform_pose_now

        here = platform_pose_now(self.backend, self.plant)
        if not np.allclose(here, start, rtol=0.0, atol=1e-6):
            go_to(self.backend, start, self.plant, "to the drop-off start", lookahead=LOOKAHEAD)
        return self.backend

    def done(self, backend: Backend) -> None:
        del backend


def cell_is_fresh(cell: DockingCell | None) -> bool:
    """Whether trials on ``cell`` (None: the default simulation) get a fresh plant each."""
    return cell is None or cell.fresh
