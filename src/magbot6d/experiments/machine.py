"""What every study needs to run on a machine as on a simulation: sequences, holds, the platform pose source.

On the ADS backend Python sees the movers (actual and set poses) and, where the PLC exposes the driver's scope
data, the controllers' forces and torques; it does not see the platform. So:

* :func:`run_in_sequence` runs trajectories one after another, each reached from where the last ended by a guarded
  point-to-point transfer (``experiment accuracy`` on a machine, :mod:`~magbot6d.experiments.accuracy_arms`);
  where the backend does not measure the platform, its pose is the forward kinematics of the *measured movers*
  (``platform_source: "mover_fk"``): a mover-based estimate that leaves out the mechanism's own errors (play,
  belts, printed parts), which the paper's figures include. For those, merge motion-capture columns into the
  saved ``record.csv`` files and run ``magbot6d analyze accuracy``.
* :func:`hold_at` holds a pose through the one execution loop: ``experiment control-params`` and
  ``experiment payload`` (:mod:`~magbot6d.experiments.control_params`, :mod:`~magbot6d.experiments.payload`)
  measure with it on every backend.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TextIO

import numpy as np
from numpy.typing import ArrayLike

from magbot6d.backends.base import Backend
from magbot6d.cell.record import Record
from magbot6d.errors import ConfigError
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.motion.run import MACHINE_LOOKAHEAD, ProgressCallback, RunRecord, platform_pose_now, run
from magbot6d.motion.trajectory import PlatformTrajectory

PLATFORM_SOURCE = "mover_fk"
"""Where the machine studies' platform pose comes from: forward kinematics of the measured mover poses."""

PLATFORM_SOURCE_NOTE = (
    "platform pose by forward kinematics of the measured mover poses (the XPlanar's own position feedback): a "
    "mover-based estimate that does not include the mechanism's own errors (tilt play, belts, printed parts), so "
    "it is not comparable with the paper's motion-capture figures; for those, merge motion-capture columns "
    "(<axis>_meas_<unit>) into each saved record.csv and run `magbot6d analyze accuracy record.csv`"
)


def no_wrench_message(need: str) -> str:
    """Why a study that needs controller wrenches cannot run; ``need`` says what it needs them for."""
    return (
        f"the PLC exposes no controller wrenches (its status does not set the wrench feature bit): {need} from "
        "the XPlanar driver's scope data; copy the controllers' forces and torques into `MAIN.aWrench` and set "
        "`bWrenchValid := TRUE` in the PLC project (docs/hardware.md, setup step 4)"
    )


NO_WRENCH_MESSAGE = no_wrench_message("the control-params study needs mover 1's alpha torque")

LOOKAHEAD = MACHINE_LOOKAHEAD
"""Setpoints the machine studies keep queued ahead of the PLC (:data:`magbot6d.motion.run.MACHINE_LOOKAHEAD`)."""

START_TOLERANCE = 1e-6
"""Platform pose difference (m, rad) below which a trajectory starts where the machine is (no transfer)."""


def check_hold(duration: float, settle: float, names: tuple[str, str] = ("duration", "settle")) -> None:
    """ConfigError unless ``duration`` > 0 s and 0 <= ``settle`` < ``duration`` (a hold and its excluded start)."""
    if not (math.isfinite(duration) and duration > 0.0):
        raise ConfigError(f"{names[0]} must be > 0 s, got {duration!r}")
    if not (math.isfinite(settle) and 0.0 <= settle < duration):
        raise ConfigError(f"{names[1]} must be in [0, {names[0]}) s = [0, {duration:g}), got {settle!r}")


def hold_window(times: np.ndarray, settle: float, duration: float, minimum: int = 16) -> np.ndarray:
    """Boolean mask of a hold's samples after its first ``settle`` s; ConfigError if fewer than ``minimum``."""
    window = np.asarray(times) >= times[0] + settle
    if int(window.sum()) < minimum:
        raise ConfigError(
            f"settle time {settle:g} s leaves {int(window.sum())} samples of a {duration:g} s hold (fewer than "
            f"{minimum}); hold longer or settle shorter"
        )
    return window


def ask_operator(question: str, reader: TextIO, writer: TextIO, nobody: str) -> str:
    """Write ``question`` to ``writer`` and return the operator's line (stripped) from ``reader``.

    Raises ConfigError(``nobody``) at the end of the input: no one is there to answer.
    """
    writer.write(question)
    writer.flush()
    line = reader.readline()
    if not line:
        writer.write("\n")
        raise ConfigError(nobody)
    return line.strip()


def _periodic(trajectory: PlatformTrajectory, period: float) -> PlatformTrajectory:
    if len(trajectory) > 1 and abs(trajectory.period - period) > 1e-9 * period:
        return trajectory.resample(period)
    return trajectory


def run_in_sequence(
    backend: Backend,
    trajectories: dict[str, PlatformTrajectory],
    *,
    plant: Plant = LAB_PLANT,
    progress: Callable[[str, int, int], None] | None = None,
    lookahead: int = LOOKAHEAD,
) -> dict[str, RunRecord]:
    """Run ``trajectories`` one after another on ``backend``; returns each one's record (transfers not kept).

    Before each trajectory whose start is not where the machine is commanded now, a point-to-point transfer
    (:func:`~magbot6d.motion.motions.transfer`) runs from the current pose to it. Every run, transfers included,
    goes through :func:`~magbot6d.motion.run.run` with the guard on: the whole trajectory and its start against
    the machine's actual state are checked before anything moves; ``lookahead`` setpoints are kept queued.
    """
    from magbot6d.motion.motions import transfer

    period = backend.cycle_period
    records: dict[str, RunRecord] = {}
    for name, trajectory in trajectories.items():
        trajectory = _periodic(trajectory, period)
        here = platform_pose_now(backend, plant)
        if not np.allclose(here, trajectory.start_pose, rtol=0.0, atol=START_TOLERANCE):
            move = transfer(here, trajectory.start_pose, plant, period=period, name=f"transfer to {name}")
            run(move, backend, plant=plant, lookahead=lookahead)
        callback: ProgressCallback | None = None
        if progress is not None:

            def callback(
                done: int, total: int, _name: str = name, _report: Callable[[str, int, int], None] = progress
            ) -> None:
                _report(_name, done, total)

        records[name] = run(trajectory, backend, plant=plant, progress=callback, lookahead=lookahead)
    return records


def go_to(
    backend: Backend, pose: ArrayLike, plant: Plant = LAB_PLANT, name: str = "start", *, lookahead: int = LOOKAHEAD
) -> None:
    """Bring the platform to ``pose`` by a guarded point-to-point transfer (:func:`run_in_sequence`; no transfer
    if it is there already), ending with one cycle held at ``pose``."""
    period = backend.cycle_period
    run_in_sequence(
        backend, {name: PlatformTrajectory.dwell(pose, period, period, name)}, plant=plant, lookahead=lookahead
    )


# ---------------------------------------------------------------------------------------------- holds
def approach(
    backend: Backend, pose: ArrayLike, *, plant: Plant = LAB_PLANT, name: str = "hold", lookahead: int = LOOKAHEAD
) -> None:
    """Bring the platform to ``pose`` by a guarded point-to-point transfer through the one execution loop (not
    recorded); nothing if it is commanded there already."""
    from magbot6d.motion.motions import transfer
    from magbot6d.motion.run import run_record

    target = np.asarray(pose, dtype=float)
    here = platform_pose_now(backend, plant)
    if not np.allclose(here, target, rtol=0.0, atol=START_TOLERANCE):
        move = transfer(here, target, plant, period=backend.cycle_period, name=f"approach to {name}")
        run_record(move, backend, plant=plant, lookahead=lookahead)


def hold_at(
    backend: Backend,
    pose: ArrayLike,
    duration: float,
    *,
    plant: Plant = LAB_PLANT,
    name: str = "hold",
    progress: ProgressCallback | None = None,
    lookahead: int = LOOKAHEAD,
) -> Record:
    """Hold the platform at ``pose`` for ``duration`` s on ``backend``; the record of the hold (not the approach).

    The studies that measure at rest (control-params, payload) hold this way on every backend: an
    :func:`approach` first where the platform is commanded elsewhere, then the hold, a plan of
    ``duration / cycle + 1`` rows, both through :func:`~magbot6d.motion.run.run_plan` (guarded before they move).
    """
    from magbot6d.motion.run import run_record

    approach(backend, pose, plant=plant, name=name, lookahead=lookahead)
    dwell = PlatformTrajectory.dwell(pose, duration, backend.cycle_period, name)
    return run_record(dwell, backend, plant=plant, progress=progress, lookahead=lookahead)
