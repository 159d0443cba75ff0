"""Many independent simulations stepped at once: each one's per-step inputs in one ``mujoco.rollout`` call, the
calls spread over threads (MuJoCo releases the GIL while it steps, so the simulations run in parallel in C).

Used by the vectorised Gymnasium environment (:mod:`magbot6d.envs.vector`); a sweep of whole trials uses worker
processes instead (:mod:`magbot6d.experiments.parallel`), since a trial is mostly Python between its physics.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from magbot6d.errors import ConfigError
from magbot6d.sim.base import FloatArray, SimulationBase
from magbot6d.sim.rollout import BlockRollout

__all__ = ["SimulationBatch"]


class SimulationBatch:
    """Step the simulations of a batch through per-step inputs, several at once.

    Args:
        simulations: the simulations (each keeps its own model and data; sizes may differ).
        threads: threads stepping them (default: one per simulation, at most the cores).
    """

    def __init__(self, simulations: Sequence[SimulationBase], threads: int | None = None) -> None:
        if not simulations:
            raise ConfigError("a SimulationBatch needs at least one simulation")
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
        count = min(len(simulations), cores) if threads is None else int(threads)
        if count < 1:
            raise ConfigError(f"threads must be at least 1, got {threads!r}")
        self._runners = [BlockRollout(sim) for sim in simulations]
        self._simulations = list(simulations)
        self._pool = ThreadPoolExecutor(max_workers=count) if count > 1 else None

    def __len__(self) -> int:
        return len(self._runners)

    def refresh(self, index: int, simulation: SimulationBase) -> None:
        """Use a new simulation in slot ``index`` (a scene rebuilt with another model)."""
        self._runners[index] = BlockRollout(simulation)
        self._simulations[index] = simulation

    def step(self, controls: Sequence[FloatArray | None]) -> list[bool]:
        """Run simulation k through ``controls[k]`` ((nstep, ncontrol), :data:`magbot6d.sim.rollout.CONTROL_SPEC`;
        None: leave it). Per simulation: True if it ran, False if it failed (it is then unchanged)."""
        if len(controls) != len(self._runners):
            raise ConfigError(f"one control array per simulation ({len(self._runners)}), got {len(controls)}")
        jobs = [(k, c) for k, c in enumerate(controls) if c is not None and np.asarray(c).shape[0] > 0]
        ok = [True] * len(self._runners)
        if self._pool is None:
            for k, control in jobs:
                ok[k] = self._runners[k].run_controls(control)
            return ok
        results = self._pool.map(lambda job: self._runners[job[0]].run_controls(job[1]), jobs)
        for (k, _), result in zip(jobs, results, strict=True):
            ok[k] = result
        return ok

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
