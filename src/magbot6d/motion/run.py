"""Closed-loop execution: guard a trajectory, stream it into a Backend, record set and actual values per cycle.

:func:`run_plan` (and :func:`run` for a platform trajectory) is how every motion and study reaches a plant, in
simulation and on a real machine alike: the plan is one chunk of :class:`magbot6d.motion.execution.PlanExecution`, the
resumable execution loop, which keeps ``lookahead`` setpoints queued in the backend (the PLC consumes one per cycle),
collects the state of every executed cycle and returns the record. On any error or Ctrl-C it stops the backend
(drops the queue, holds the movers) before re-raising.

A :class:`RunRecord` saves to and loads from CSV (for people and spreadsheets; mm, deg, N, Nm, one row per
cycle, unit in every column name, see :data:`CSV_COLUMNS`) and NPZ (SI arrays, exact round trip).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TextIO

import numpy as np
from numpy.typing import ArrayLike, NDArray

from magbot6d.cell.backend import Backend
from magbot6d.cell.model import Cell
from magbot6d.cell.plan import Plan
from magbot6d.cell.record import Record
from magbot6d.errors import ConfigError, OutOfWorkspace
from magbot6d.files import atomic_write, atomic_write_text_stream, json_text
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.kinematics import AXES, MEASUREMENT_TOLERANCE, Kinematics
from magbot6d.motion.chunks import PlanPolicy, stream_with_policy
from magbot6d.motion.execution import PlanExecution, ProgressCallback
from magbot6d.motion.guard import check_plan, check_trajectory
from magbot6d.motion.timing import MotionLimits
from magbot6d.motion.trajectory import PlatformTrajectory, Segment, mover_setpoints

FloatArray = NDArray[np.float64]

_MM, _DEG = 1e3, 180.0 / math.pi


def _axis_unit(axis: int) -> tuple[float, str]:
    return (_MM, "mm") if axis < 3 else (_DEG, "deg")


def _csv_columns() -> list[tuple[str, str, tuple[int, ...], float]]:
    """(column, record field, index into the field's row, scale from SI)."""
    cols: list[tuple[str, str, tuple[int, ...], float]] = [("time_s", "time", (), 1.0)]
    for tag, attr in (("set", "platform_set"), ("meas", "platform_measured"), ("fk", "platform_from_movers")):
        for i, axis in enumerate(AXES):
            scale, unit = _axis_unit(i)
            cols.append((f"{axis}_{tag}_{unit}", attr, (i,), scale))
    for m in range(2):
        for tag, attr, suffix in (
            ("set", "mover_set", ""),
            ("vset", "mover_velocity_set", "_s"),
            ("aset", "mover_acceleration_set", "_s2"),
            ("act", "mover_actual", ""),
        ):
            for i, axis in enumerate(AXES):
                scale, unit = _axis_unit(i)
                cols.append((f"m{m + 1}_{axis}_{tag}_{unit}{suffix}", attr, (m, i), scale))
        for i, name in enumerate(("fx_N", "fy_N", "fz_N", "tx_Nm", "ty_Nm", "tz_Nm")):
            cols.append((f"m{m + 1}_{name}", "mover_wrench", (m, i), 1.0))
    return cols


CSV_COLUMNS = [c[0] for c in _csv_columns()] + ["segment"]
"""Columns of a run CSV, in order. ``*_set_*``: platform set pose; ``*_meas_*``: measured platform pose (empty
where the backend does not measure it); ``*_fk_*``: platform pose from the actual movers by forward kinematics;
``m1_*``/``m2_*``: mover setpoints (``set``), their velocity and acceleration feed-forward (``vset``, ``aset``),
actual mover poses (``act``) and the controllers' forces and torques (``fx_N`` .. ``tz_Nm``, empty if not
exposed); ``segment``: the trajectory segment the row belongs to. Lines starting with ``#`` hold metadata."""


@dataclass(frozen=True, eq=False)
class RunRecord:
    """Set and actual values of every executed cycle of a run (SI units; NaN where a value is unavailable).

    Attributes:
        time: (N,) cycle times, s.
        platform_set: (N, 6) platform set pose.
        mover_set: (N, 2, 6) mover setpoints as executed (x, y, z, alpha, beta, gamma).
        mover_velocity_set: (N, 2, 6) velocity feed-forward sent with them.
        mover_acceleration_set: (N, 2, 6) acceleration feed-forward sent with them.
        mover_actual: (N, 2, 6) actual mover poses.
        mover_wrench: (N, 2, 6) controller forces and torques (N, Nm); NaN if the backend exposes none.
        platform_measured: (N, 6) measured platform pose (simulation truth or motion capture); NaN if none.
        platform_from_movers: (N, 6) platform pose from the actual movers by forward kinematics; NaN where the
            movers are outside the mechanism's range.
        name: the trajectory's name.
        segments: the trajectory's named sample ranges.
        metadata: free-form strings (backend, plant, ...).
    """

    time: FloatArray
    platform_set: FloatArray
    mover_set: FloatArray
    mover_velocity_set: FloatArray
    mover_actual: FloatArray
    mover_wrench: FloatArray
    platform_measured: FloatArray
    platform_from_movers: FloatArray
    mover_acceleration_set: FloatArray
    name: str = "run"
    segments: tuple[Segment, ...] = ()
    metadata: dict[str, str] = field(default_factory=dict)
    source: Record | None = field(default=None, repr=False)
    """The cell :class:`~magbot6d.cell.record.Record` this view was made from (None: loaded from a file)."""

    def __len__(self) -> int:
        return int(self.time.shape[0])

    @property
    def measures_platform(self) -> bool:
        """Whether the platform pose was measured (else :attr:`platform_actual` is the FK estimate)."""
        return bool(np.isfinite(self.platform_measured).all()) and len(self) > 0

    @property
    def platform_actual(self) -> FloatArray:
        """(N, 6) the measured platform pose where available, else the FK of the actual movers."""
        return self.platform_measured if self.measures_platform else self.platform_from_movers

    def segment(self, name: str) -> slice:
        """Sample range of the first segment called ``name``."""
        for seg in self.segments:
            if seg.name == name:
                return slice(seg.start, seg.stop)
        raise KeyError(f"run {self.name!r} has no segment {name!r}")

    @classmethod
    def from_record(cls, record: Record, trajectory: PlatformTrajectory, plant: Plant = LAB_PLANT) -> RunRecord:
        """The CSV-friendly view of a single-MagBot :class:`~magbot6d.cell.record.Record` of ``trajectory``."""
        n = len(record)
        nan = np.full((n, 6), math.nan)
        measured = nan if record.platform_actual is None else np.array(record.platform_actual[:, 0])
        wrench = np.full((n, 2, 6), math.nan) if record.wrench is None else np.array(record.wrench)
        return cls(
            time=np.array(record.time),
            platform_set=np.array(trajectory.pose[:n]),
            mover_set=np.array(record.plan.position),
            mover_velocity_set=np.array(record.plan.velocity),
            mover_actual=np.array(record.actual_position),
            mover_wrench=wrench,
            platform_measured=measured,
            platform_from_movers=platform_from_movers(record.actual_position, plant),
            mover_acceleration_set=np.array(record.plan.acceleration),
            name=trajectory.name,
            segments=trajectory.segments,
            metadata=dict(record.metadata),
            source=record,
        )

    # ------------------------------------------------------------------ files
    def save_files(self, folder: str | Path, *, csv: bool = True) -> dict[str, str]:
        """The run's files in ``folder`` (docs/files.md): ``plan.npz`` and ``record.npz`` (the cell files, where
        this view has its :attr:`source`) and, if ``csv``, ``record.csv`` (the one a person opens or merges motion
        capture into); ``{"plan", "record_npz", "record"}`` -> path."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        paths = {}
        if self.source is not None:
            paths["plan"] = str(self.source.plan.save(folder / "plan.npz"))
            paths["record_npz"] = str(self.source.save(folder / "record.npz"))
        if csv:
            paths["record"] = str(self.save(folder / "record.csv"))
        return paths

    def save(self, path: str | Path) -> Path:
        """Write to ``path``: ``.csv`` (mm, deg, N, Nm; see :data:`CSV_COLUMNS`) or ``.npz`` (SI)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.suffix == ".npz":
            atomic_write(path, self._save_npz)
        elif path.suffix == ".csv":
            atomic_write_text_stream(path, self._write_csv)
        else:
            raise ConfigError(f"save a RunRecord as .csv or .npz, not {path.suffix or 'no suffix'!r}")
        return path

    def _save_npz(self, handle: IO[bytes]) -> None:
        np.savez_compressed(
            handle,
            time=self.time,
            platform_set=self.platform_set,
            mover_set=self.mover_set,
            mover_velocity_set=self.mover_velocity_set,
            mover_acceleration_set=self.mover_acceleration_set,
            mover_actual=self.mover_actual,
            mover_wrench=self.mover_wrench,
            platform_measured=self.platform_measured,
            platform_from_movers=self.platform_from_movers,
            info=np.array(json_text(self._info())),
        )

    @classmethod
    def load(cls, path: str | Path) -> RunRecord:
        """Read a file written by :meth:`save` (``.csv`` or ``.npz``)."""
        path = Path(path)
        if path.suffix == ".npz":
            with np.load(path, allow_pickle=False) as data:
                info = json.loads(str(data["info"]))
                arrays = {k: np.array(data[k]) for k in data.files if k != "info"}
            return cls(**arrays, **cls._from_info(info))  # type: ignore[arg-type]
        if path.suffix == ".csv":
            return cls._load_csv(path)
        raise ConfigError(f"load a RunRecord from .csv or .npz, not {path.suffix or 'no suffix'!r}")

    def _info(self) -> dict[str, object]:
        return {"name": self.name, "segments": [list(s) for s in self.segments], "metadata": self.metadata}

    @staticmethod
    def _from_info(info: dict[str, object]) -> dict[str, object]:
        raw_segments = info.get("segments", [])
        raw_metadata = info.get("metadata", {})
        segments = tuple(
            Segment(str(s[0]), int(s[1]), int(s[2])) for s in (raw_segments if isinstance(raw_segments, list) else [])
        )
        metadata = {str(k): str(v) for k, v in (raw_metadata if isinstance(raw_metadata, dict) else {}).items()}
        return {"name": str(info.get("name", "run")), "segments": segments, "metadata": metadata}

    def _segment_names(self) -> list[str]:
        names = [""] * len(self)
        for seg in reversed(self.segments):  # the first segment covering a row wins
            for i in range(seg.start, min(seg.stop, len(self))):
                names[i] = seg.name
        return names

    def _write_csv(self, handle: TextIO) -> None:
        cols = _csv_columns()
        names = self._segment_names()
        handle.write(f"# magbot6d run record: {json_text(self._info())}\n")
        writer = csv.writer(handle)
        writer.writerow(CSV_COLUMNS)
        for row in range(len(self)):
            values: list[str] = []
            for _, attr, index, scale in cols:
                value = float(getattr(self, attr)[(row, *index)])
                values.append("" if not math.isfinite(value) else repr(value * scale))
            values.append(names[row])
            writer.writerow(values)

    @classmethod
    def _load_csv(cls, path: Path) -> RunRecord:
        from magbot6d.csv_table import read_csv_table

        info: dict[str, object] = {}
        table = read_csv_table(path, "run record")
        for line in table.comments:
            if line.startswith("# magbot6d run record:"):
                try:
                    info = json.loads(line.split(":", 1)[1])
                except json.JSONDecodeError:
                    raise ConfigError(f"{path}: the '# magbot6d run record:' line is not JSON; restore it") from None
        header, rows = table.header, table.rows
        missing = [c for c in CSV_COLUMNS if c not in header]
        if missing:
            raise ConfigError(f"{path}: not a magbot6d run CSV; missing columns {', '.join(missing[:5])}")
        n = len(rows)
        arrays = {
            "time": np.zeros(n),
            "platform_set": np.zeros((n, 6)),
            "platform_measured": np.zeros((n, 6)),
            "platform_from_movers": np.zeros((n, 6)),
            "mover_set": np.zeros((n, 2, 6)),
            "mover_velocity_set": np.zeros((n, 2, 6)),
            "mover_acceleration_set": np.zeros((n, 2, 6)),
            "mover_actual": np.zeros((n, 2, 6)),
            "mover_wrench": np.zeros((n, 2, 6)),
        }
        for column, attr, index, scale in _csv_columns():
            values = np.array(table.numbers(column, allow_empty=True))
            arrays[attr][(slice(None), *index)] = values / scale  # type: ignore[index]
        if not info:
            info = {"name": path.stem}
        return cls(**arrays, **cls._from_info(info))  # type: ignore[arg-type]


def platform_from_movers(movers: ArrayLike, plant: Plant = LAB_PLANT) -> FloatArray:
    """(N, 6) platform poses by forward kinematics from (N, 2, 6) mover poses; NaN rows where FK fails.

    The poses are measurements, so the limit checks allow :data:`~magbot6d.kinematics.MEASUREMENT_TOLERANCE`
    of noise beyond the mechanism's bounds; rows further out are NaN (the movers left the mechanism's range).
    """
    m = np.asarray(movers, dtype=float)
    three = m[:, :, [0, 1, 5]]
    kin = Kinematics(plant.platform, tolerance=MEASUREMENT_TOLERANCE)
    try:
        return kin.forward_batch(three)
    except OutOfWorkspace:
        out = np.full((m.shape[0], 6), math.nan)
        for i in range(m.shape[0]):
            try:
                out[i] = kin.forward(three[i, 0], three[i, 1])
            except OutOfWorkspace:
                continue
        return out


MACHINE_LOOKAHEAD = 500
"""Setpoints kept queued ahead of a machine's PLC by the commands and studies: 0.5 s at 1 ms (a host that stalls
for 0.1 s underruns a PLC fed 100 ahead; docs/hardware.md)."""

APPROACH_TOLERANCE = 1e-6
"""Platform pose difference (m, rad) below which a motion starts where the plant is (no approach)."""


def platform_pose_now(backend: Backend, plant: Plant = LAB_PLANT) -> FloatArray:
    """The platform pose the plant is commanded to now: FK of the executed mover setpoint (else the actual).

    Raises ConfigError if the movers are not in a MagBot configuration (FK fails).
    """
    state = backend.current_state()
    movers = state.mover_setpoint if state.mover_setpoint is not None else state.mover_pose
    m = np.asarray(movers, dtype=float).reshape(1, -1, 6)
    pose = platform_from_movers(m[:, :2], plant)[0] if m.shape[1] >= 2 else np.full(6, math.nan)
    if not np.isfinite(pose).all():
        where = ", ".join(
            f"mover {i + 1} at ({m[0, i, 0] * 1e3:.1f}, {m[0, i, 1] * 1e3:.1f}) mm" for i in range(m.shape[1])
        )
        raise ConfigError(
            f"the movers are not in a MagBot pose ({where}): forward kinematics fails; place the platform on its "
            "movers and bring it to a valid pose before running a motion"
        )
    return np.asarray(pose, dtype=float)


def with_approach(trajectory: PlatformTrajectory, backend: Backend, plant: Plant = LAB_PLANT) -> PlatformTrajectory:
    """``trajectory`` preceded by a point-to-point approach (segment ``approach``) from the pose the backend is
    commanded to now, so a motion runs from wherever the machine stands; unchanged if it starts there already.

    The approach is part of the one plan that the guard checks before anything moves
    (:func:`magbot6d.motion.motions.transfer`: straight, or around the yaw limits when the straight move leaves
    the workspace).
    """
    from magbot6d.motion.motions import transfer
    from magbot6d.motion.trajectory import concatenate

    here = platform_pose_now(backend, plant)
    if np.allclose(here, trajectory.start_pose, rtol=0.0, atol=APPROACH_TOLERANCE):
        return trajectory
    approach = transfer(here, trajectory.start_pose, plant, period=backend.cycle_period, name="approach")
    approach = PlatformTrajectory(
        approach.time,
        approach.pose,
        approach.velocity,
        approach.acceleration,
        "approach",
        (Segment("approach", 0, len(approach)),),
    )
    own = trajectory.segments or (Segment(trajectory.name, 0, len(trajectory)),)
    body = PlatformTrajectory(
        trajectory.time, trajectory.pose, trajectory.velocity, trajectory.acceleration, trajectory.name, own
    )
    return concatenate([approach, body], name=trajectory.name)


def run_plan(
    plan: Plan,
    backend: Backend,
    cell: Cell | Plant | None = None,
    *,
    limits: MotionLimits | None = None,
    lookahead: int = 100,
    progress: ProgressCallback | None = None,
    guard: bool = True,
    stall_timeout: float = 5.0,
    metadata: dict[str, str] | None = None,
    policy: PlanPolicy | None = None,
    chunk: int = 10,
    history: int = 200,
    decision_lookahead: int | None = None,
) -> Record:
    """The one execution loop: check ``plan`` (every row, and its start against the backend's state), stream it
    into ``backend`` and record every executed cycle.

    Every motion, manoeuvre and study reaches a plant through here (:func:`run` for a platform trajectory,
    :func:`magbot6d.motion.docking.run_plan` for a docking manoeuvre): nothing moves before the whole plan
    passed :func:`magbot6d.motion.guard.check_plan`.

    Args:
        plan: the plan; its period must equal the backend's cycle and its width the backend's mover count.
        backend: where it runs (a simulation, a kinematic test plant or a real machine).
        cell: the cell (or plant) the plan is checked against; default the lab with the plan's MagBots.
        limits: mover limits for the guard; default the plant's.
        lookahead: setpoints kept queued in the backend ahead of execution.
        progress: ``progress(done, total)`` after each batch of executed cycles.
        guard: False only for a caller that checked the plan itself (with more than the plan knows).
        stall_timeout: seconds without a new executed cycle after which the run is stopped as failed.
        metadata: extra strings for the record.
        policy: online decisions (:mod:`magbot6d.motion.chunks`): called every ``chunk`` executed cycles with the
            record so far, it may replace the rows not yet sent; each replacement passes the one guard first. The
            record's plan is then the plan as it ran.
        chunk: cycles between two calls of ``policy``.
        history: executed cycles the policy is shown each time.
        decision_lookahead: setpoints kept queued from the policy's ``decisions_from`` row on (default
            ``lookahead``): the rows before it, which no decision changes, stream with ``lookahead`` queued.

    Raises:
        GuardViolation: before anything moves, for the first offending row (of the plan, or of a replacement:
            the backend is then stopped).
        BackendError: the backend refused setpoints or stopped executing them; the backend is stopped.
    """
    plant = cell.plant if isinstance(cell, Cell) else (cell or LAB_PLANT)
    checked = cell if isinstance(cell, Cell) else Cell.for_plan(plan, plant)
    if policy is None:
        execution = PlanExecution(
            backend, checked, limits=limits, guard=guard, lookahead=lookahead, stall_timeout=stall_timeout
        )
        execution.send(plan, progress=progress)
        return execution.record(metadata)
    period = backend.cycle_period
    if len(plan) > 1 and abs(plan.period - period) > 1e-9 * period:
        raise ConfigError(
            f"plan {plan.name!r} is sampled every {plan.period * 1e3:.4g} ms but the backend runs a "
            f"{period * 1e3:.4g} ms cycle; resample it at {period * 1e3:.4g} ms"
        )
    state = backend.current_state()
    width = int(np.asarray(state.mover_pose).shape[0])
    if width != plan.mover_count:
        raise ConfigError(
            f"plan {plan.name!r} drives {plan.mover_count} movers but this backend drives {width}; "
            "make the plan for the backend's movers"
        )
    if guard:
        check_plan(plan, checked, limits=limits, start=state, period=period)
    plan, states = stream_with_policy(
        plan,
        backend,
        checked,
        policy,
        chunk=chunk,
        history=history,
        limits=limits,
        lookahead=lookahead if decision_lookahead is None else decision_lookahead,
        lookahead_before=lookahead,
        progress=progress,
        stall_timeout=stall_timeout,
    )
    info = {
        "backend": type(backend).__name__,
        "plant": plant.name,
        "cycle_period_s": repr(period),
        "lookahead": str(lookahead),
        **(metadata or {}),
    }
    return Record.from_states(plan, states, info)


def run(
    trajectory: PlatformTrajectory,
    backend: Backend,
    *,
    plant: Plant = LAB_PLANT,
    lookahead: int = 100,
    progress: ProgressCallback | None = None,
    guard: bool = True,
    limits: MotionLimits | None = None,
    other_magbots: Sequence[PlatformTrajectory | ArrayLike] = (),
    stall_timeout: float = 5.0,
) -> RunRecord:
    """Run ``trajectory`` on ``backend`` through :func:`run_plan` and record every cycle.

    Args:
        trajectory: the platform trajectory; its period must equal the backend's cycle period.
        backend: where it runs (a simulation, a kinematic test plant or a real machine).
        plant: the plant the trajectory is guarded against (and whose geometry gives the IK).
        lookahead: setpoints kept queued in the backend ahead of execution.
        progress: ``progress(done, total)`` after each batch of executed cycles.
        guard: check the whole trajectory (and its start against the backend's current state) before moving.
        limits: mover limits for the guard; default the plant's.
        other_magbots: the other MagBots' trajectories or mover poses, for the clearance check.
        stall_timeout: seconds without a new executed cycle after which the run is stopped as failed.

    Raises:
        GuardViolation: before anything moves, for the first offending sample.
        BackendError: if the backend refuses setpoints or stops executing them; the backend is stopped.
    """
    record = run_record(
        trajectory,
        backend,
        plant=plant,
        lookahead=lookahead,
        progress=progress,
        guard=guard,
        limits=limits,
        other_magbots=other_magbots,
        stall_timeout=stall_timeout,
    )
    return RunRecord.from_record(record, trajectory, plant)


def run_record(
    trajectory: PlatformTrajectory,
    backend: Backend,
    *,
    plant: Plant = LAB_PLANT,
    lookahead: int = 100,
    progress: ProgressCallback | None = None,
    guard: bool = True,
    limits: MotionLimits | None = None,
    other_magbots: Sequence[PlatformTrajectory | ArrayLike] = (),
    stall_timeout: float = 5.0,
) -> Record:
    """:func:`run`, returning the cell's :class:`~magbot6d.cell.record.Record` (the NPZ record) instead."""
    period = backend.cycle_period
    if len(trajectory) > 1 and abs(trajectory.period - period) > 1e-9 * period:
        raise ConfigError(
            f"trajectory {trajectory.name!r} is sampled every {trajectory.period * 1e3:.4g} ms but the backend "
            f"runs a {period * 1e3:.4g} ms cycle; resample it with trajectory.resample({period})"
        )
    if guard:  # the trajectory's guard knows the other MagBots on the plant, which the plan does not carry
        movers = check_trajectory(trajectory, plant, other_magbots, limits=limits, start=backend.current_state())
        # the guard's inverse kinematics of the trajectory is the plan's (trajectory.to_setpoints would repeat it)
        block = mover_setpoints(movers, np.array(trajectory.time), plant, platform=np.array(trajectory.pose))
        plan = Plan.from_block(block, phases=trajectory.segments, name=trajectory.name)
    else:
        plan = trajectory_to_plan(trajectory, plant)
    return run_plan(
        plan, backend, plant, lookahead=lookahead, progress=progress, guard=False, stall_timeout=stall_timeout
    )


def trajectory_to_plan(trajectory: PlatformTrajectory, plant: Plant = LAB_PLANT) -> Plan:
    """A platform trajectory as a plan of its two movers and one riding MagBot (segments become phases)."""
    return Plan.from_block(trajectory.to_setpoints(plant), phases=trajectory.segments, name=trajectory.name)


def iter_segments(record: RunRecord, prefix: str = "") -> Iterator[tuple[Segment, slice]]:
    """Segments of ``record`` whose names start with ``prefix``, with their sample slices."""
    for seg in record.segments:
        if seg.name.startswith(prefix):
            yield seg, slice(seg.start, seg.stop)
