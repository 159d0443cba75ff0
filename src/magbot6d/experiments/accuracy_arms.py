"""Where the accuracy protocol runs: an *arm* is one plant under test, with the backend each row runs on.

The study (:mod:`magbot6d.experiments.accuracy`) is one implementation for every backend: the same protocol,
the same execution path per row (:func:`run_rows`: reach the row's start by a guarded point-to-point transfer
where the plant is not there, then the row through :func:`~magbot6d.motion.run.run`), the same analysis and
report. What differs is only what an arm *is*:

* a simulation arm (:func:`simulated_arms`: the ideal plant and the hardware-like profile side by side, as the
  paper's table compares a model with the hardware) opens a fresh simulation at each row's start, so no transfer
  runs and every row starts from rest, seeded alike;
* a machine arm (:func:`machine_arm`) is the one machine: the rows run one after another, each reached from where
  the last ended. Its platform pose is the forward kinematics of the measured movers unless the backend measures
  the platform itself.

A simulation arm's rows are independent (each on its own fresh simulation, seeded alike), so :func:`run_arms` can
hand them to local worker processes or a Ray cluster (:mod:`magbot6d.experiments.parallel`) as
:class:`SimulatedRow` tasks; the records are the same whatever the number or kind of workers.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from magbot6d.backends.base import Backend
from magbot6d.experiments.hardware_like import IDENTIFIED, HardwareLikeProfile
from magbot6d.experiments.parallel import Execution, Progress, run_tasks
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.motion.run import RunRecord
from magbot6d.motion.trajectory import PlatformTrajectory

ArmKind = Literal["model", "prediction", "measurement"]
"""``model``: the ideal simulation (the floor, not compared with the paper); ``prediction``: a simulation meant
to predict the hardware (compared, multi-axis rows reported as predictions); ``measurement``: a machine."""

RowProgress = Callable[[str, int, int], None]
"""``progress(row, done, total)`` while a row runs."""


@dataclass(frozen=True)
class Arm:
    """One plant the protocol runs on.

    Attributes:
        label: its key in the results (``ideal``, ``hardware_like``, ``machine``).
        title: its column heading in tables.
        kind: what its figures are (:data:`ArmKind`).
        open: the backend a row starting at ``pose`` runs on.
        owns: whether :func:`run_rows` closes each opened backend after its row (a fresh simulation per row);
            a machine arm's one backend stays with its caller.
        real_time: whether its clock is the wall clock (a machine: the quick protocol is shortened for it).
        setup: how its rows ran, for the report.
        simulated: for a simulation arm, what a worker needs to open its backend itself (the profile, seed and
            cycle period); None for a machine, whose rows run here, one after another.
    """

    label: str
    title: str
    kind: ArmKind
    open: Callable[[tuple[float, ...]], Backend]
    owns: bool
    real_time: bool
    setup: str
    simulated: SimulatedArm | None = None


@dataclass(frozen=True)
class SimulatedArm:
    """What opens a simulation arm's backend, as plain data (it pickles, unlike :attr:`Arm.open`)."""

    profile: HardwareLikeProfile
    seed: int
    period: float


@dataclass(frozen=True)
class SimulatedRow:
    """One row of a simulation arm as an independent task for :func:`run_simulated_row`."""

    arm: SimulatedArm
    plant: Plant
    name: str
    trajectory: PlatformTrajectory


def simulated_arm(
    label: str,
    profile: HardwareLikeProfile,
    *,
    plant: Plant = LAB_PLANT,
    seed: int = 0,
    period: float = 0.001,
) -> Arm:
    """``profile`` simulated: a fresh simulation at each row's start (control parameter set 1, as in the paper;
    position, velocity and acceleration setpoints only, no wrench feed-forward, as from the paper's PLC)."""
    from magbot6d.experiments.hardware_like import hardware_like_backend

    def open_at(pose: tuple[float, ...]) -> Backend:
        return hardware_like_backend(profile, plant, start_pose=pose, period=period, seed=seed)

    ideal = profile.is_ideal
    return Arm(
        label=label,
        title="Ideal sim" if ideal else "Hardware-like sim",
        kind="model" if ideal else "prediction",
        open=open_at,
        owns=True,
        real_time=False,
        setup="a fresh simulation at the row's start, seeded alike for every row",
        simulated=SimulatedArm(profile, seed, period),
    )


def simulated_arms(
    plant: Plant = LAB_PLANT, *, profile: HardwareLikeProfile = IDENTIFIED, seed: int = 0
) -> tuple[Arm, Arm]:
    """The simulation's two arms: the ideal plant and the hardware-like ``profile``."""
    return (
        simulated_arm("ideal", HardwareLikeProfile(), plant=plant, seed=seed),
        simulated_arm("hardware_like", profile, plant=plant, seed=seed),
    )


def machine_arm(backend: Backend, backend_name: str = "ads") -> Arm:
    """The machine behind ``backend``: every row on it, one after another."""

    def open_at(pose: tuple[float, ...]) -> Backend:
        return backend

    return Arm(
        label="machine",
        title="Machine",
        kind="measurement",
        open=open_at,
        owns=False,
        real_time=backend_name != "sim",
        setup=(
            f"backend `{backend_name}`: the rows ran one after another, each reached from where the previous one "
            "ended by a guarded point-to-point transfer (not recorded); the control parameter set is the one "
            "configured in the XPlanar driver (the paper used set 1)"
        ),
    )


def run_rows(
    arm: Arm,
    trajectories: dict[str, PlatformTrajectory],
    *,
    plant: Plant = LAB_PLANT,
    progress: RowProgress | None = None,
) -> dict[str, RunRecord]:
    """Every row of ``trajectories`` on ``arm``, in order; each row's record (transfers not kept)."""
    from magbot6d.experiments.machine import run_in_sequence

    records: dict[str, RunRecord] = {}
    for name, trajectory in trajectories.items():
        backend = arm.open(tuple(float(v) for v in trajectory.start_pose))
        try:
            records[name] = run_in_sequence(backend, {name: trajectory}, plant=plant, progress=progress)[name]
        finally:
            if arm.owns:
                backend.close()
    return records


def run_simulated_row(task: SimulatedRow) -> RunRecord:
    """A simulation arm's row on a fresh simulation of its own (a worker's task; module level so it pickles)."""
    spec = task.arm
    arm = simulated_arm("row", spec.profile, plant=task.plant, seed=spec.seed, period=spec.period)
    return run_rows(arm, {task.name: task.trajectory}, plant=task.plant)[task.name]


def run_arms(
    arms: tuple[Arm, ...],
    trajectories: dict[str, PlatformTrajectory],
    *,
    plant: Plant = LAB_PLANT,
    progress: RowProgress | None = None,
    execution: Execution | None = None,
    done: Progress | None = None,
) -> dict[str, dict[str, RunRecord]]:
    """Every row on every arm: ``{arm label: {row: record}}``.

    ``execution`` None: in this process, row after row (``progress`` per setpoint). Otherwise the simulation
    arms' rows, all arms together, are tasks on its workers (``done(tasks done, tasks)`` after each); a machine
    arm's rows still run here, in order, on its one machine.
    """
    records: dict[str, dict[str, RunRecord]] = {}
    parallel = [arm for arm in arms if arm.simulated is not None] if execution is not None else []
    if parallel:
        tasks = [
            SimulatedRow(arm.simulated, plant, name, trajectory)
            for arm in parallel
            if arm.simulated is not None
            for name, trajectory in trajectories.items()
        ]
        results = run_tasks(run_simulated_row, tasks, execution, progress=done, label="accuracy rows").results
        for k, arm in enumerate(parallel):
            rows = results[k * len(trajectories) : (k + 1) * len(trajectories)]
            records[arm.label] = dict(zip(trajectories, rows, strict=True))
    for arm in arms:
        if arm.label not in records:
            records[arm.label] = run_rows(arm, trajectories, plant=plant, progress=progress)
    return {arm.label: records[arm.label] for arm in arms}
