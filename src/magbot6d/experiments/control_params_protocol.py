"""The control-params study's protocol: the set pose, the paper's runs and the extra heights, the simulated plant
with its kicked placements, the assumed scope noise, and one hold (:func:`hold_run`) with its traces
(:mod:`magbot6d.experiments.control_params`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from magbot6d.cell.backend import Backend
from magbot6d.cell.capabilities import ControlParameterSets, PayloadPlacement, require
from magbot6d.cell.record import Record
from magbot6d.errors import ConfigError
from magbot6d.experiments.machine import NO_WRENCH_MESSAGE
from magbot6d.geometry import LAB_PLANT, Plant

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.motion.run import ProgressCallback

FloatArray = NDArray[np.float64]

STUDY = "experiment control-params"
STUDY_POSE = (0.48, 0.36, 0.205, 0.0, 0.0, 0.0)
"""Set pose of the runs (the paper's payload pose: (480, 360, 205) mm, level), m and rad."""
PLATFORM_OSCILLATION_DEG = 0.05
"""Platform alpha RMS above which the platform counts as oscillating, deg (well within what VICON resolves)."""
STUDY_RUNS = {"0": (0, 1.0), "2": (2, 1.0), "1": (1, 0.0)}
"""Run name -> (parameter set, payload at the centre in kg)."""
EXTRA_HEIGHTS = (0.205, 0.24, 0.28)
"""Platform heights of the extra runs, m: set 0 without payload (paper: set 0 oscillates with and without
payload), reported under ``extra`` as ``0_no_payload_z<mm>``."""
TORQUE_NOISE_NM = 0.005
"""Assumed standard deviation of one scope sample of a mover torque in the simulation, Nm (as in the payload study;
a machine's torques are measured and keep their own noise)."""
PERTURBATION = 0.01
"""Standard deviation of the simulation's random mover velocity kick after each placement, m/s."""
TRAINING_RUNS = ((0, 0.5), (1, 0.5), (2, 0.5))
"""Detector training runs: (parameter set, payload kg) with the payload 40 mm off-centre."""
TRAINING_POSITION = (0.04, 0.0)
"""Where the training runs' payload sits on the platform, m."""


@dataclass(frozen=True)
class HoldRun:
    """One hold: traces of every cycle, sampled every ``period`` s."""

    param_set: int | None
    """The parameter set of the hold (None: the one configured on the machine, not stated)."""
    payload_kg: float | None
    """The payload placed for it, kg (None: not placed by the study, whatever the platform carries)."""
    time: FloatArray
    platform_alpha: FloatArray | None
    """Platform alpha, rad, where the record carries the platform's true pose (the simulation); else None."""
    torque: FloatArray
    """Mover 1 alpha-axis torque (controller output), Nm."""
    period: float
    record: Record | None = field(default=None, compare=False)
    """The hold's record (the executed plan with actual poses and wrenches)."""


def simulated_plant(plant: Plant = LAB_PLANT, *, seed: int = 0, pose: tuple[float, ...] = STUDY_POSE) -> Backend:
    """The study's simulated plant: a simulation backend at ``pose`` whose placements kick the movers
    (:data:`PERTURBATION`, seeded with ``seed``); close it after use.

    Without the MagBot's wrench feed-forward: at rest it is the static load, which the integrators hold anyway.
    """
    from magbot6d.backends.factory import open_backend

    return open_backend(
        "sim", plant=plant, start_pose=pose, seed=seed, perturbation=PERTURBATION, wrench_feedforward=False
    )


def hold_run(
    backend: Backend,
    param_set: int | None,
    payload_kg: float | None,
    *,
    plant: Plant = LAB_PLANT,
    duration: float = 4.0,
    seed: int = 0,
    payload_position: tuple[float, float] = (0.0, 0.0),
    pose: tuple[float, ...] = STUDY_POSE,
    torque_noise: float = 0.0,
    name: str = "hold",
    progress: ProgressCallback | None = None,
) -> HoldRun:
    """Hold ``pose`` for ``duration`` s on ``backend``; mover 1's alpha torque and, where known, the platform alpha.

    ``param_set``: switch to it first (the backend must offer ControlParameterSets), or None: leave the set as
    configured. ``payload_kg``: place that payload at ``payload_position`` first (0: take it off; PayloadPlacement),
    or None: leave the platform as it is. The approach to ``pose`` runs before both. ``torque_noise`` Nm of white
    scope noise (seeded by ``seed``, the set and the payload) is added to the torque: the simulation's assumed scope
    noise; 0 for measured torques.
    """
    if not (math.isfinite(duration) and duration > 0.0):
        raise ConfigError(f"duration must be > 0 s, got {duration!r}")
    from magbot6d.experiments.machine import approach, hold_at

    if param_set is not None:
        require(backend, f"{STUDY} (a hold with parameter set {param_set})", ControlParameterSets)
    if payload_kg is not None:
        require(backend, f"{STUDY} (a hold with {payload_kg:g} kg placed)", PayloadPlacement)
    if backend.current_state().mover_wrench is None:
        raise ConfigError(NO_WRENCH_MESSAGE)
    approach(backend, pose, plant=plant, name=name)
    if param_set is not None and isinstance(backend, ControlParameterSets):
        backend.set_param_set(param_set)
    if payload_kg is not None and isinstance(backend, PayloadPlacement):
        if payload_kg > 0.0:
            backend.place_payload(payload_kg, payload_position)
        else:
            backend.remove_payload()
    record = hold_at(backend, pose, duration, plant=plant, name=name, progress=progress)
    if record.wrench is None or not np.isfinite(record.wrench[:, 0, 3]).all():
        raise ConfigError(NO_WRENCH_MESSAGE + f" (some cycles of the {name} hold came without wrenches)")
    torque = np.array(record.wrench[:, 0, 3], dtype=float)
    if torque_noise > 0.0:
        kg = 0.0 if payload_kg is None else payload_kg
        rng = np.random.default_rng([seed, 0 if param_set is None else param_set, round(kg * 1000)])
        torque = torque + rng.normal(0.0, torque_noise, torque.shape)
    alpha = None if record.platform_actual is None else np.array(record.platform_actual[:, 0, 3], dtype=float)
    return HoldRun(param_set, payload_kg, np.array(record.time), alpha, torque, backend.cycle_period, record)


def paper_runs() -> dict[str, tuple[int | None, float | None, tuple[float, ...]]]:
    """Name -> (set, payload kg, pose) of the paper's runs and the extra heights."""
    runs: dict[str, tuple[int | None, float | None, tuple[float, ...]]]
    runs = {name: (s, kg, STUDY_POSE) for name, (s, kg) in STUDY_RUNS.items()}
    for z in EXTRA_HEIGHTS:
        runs[f"0_no_payload_z{z * 1e3:.0f}"] = (0, 0.0, (STUDY_POSE[0], STUDY_POSE[1], z, 0.0, 0.0, 0.0))
    return runs
