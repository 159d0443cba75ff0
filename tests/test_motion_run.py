"""The run loop over the KinematicBackend: exact records, lookahead, clean stops; RunRecord files."""

from __future__ import annotations

import numpy as np
import pytest

from magbot6d.backends.base import SetpointBlock
from magbot6d.backends.replay import KinematicBackend
from magbot6d.errors import BackendError, ConfigError, GuardViolation
from magbot6d.geometry import LAB_PLANT
from magbot6d.motion.run import CSV_COLUMNS, RunRecord, run
from magbot6d.motion.timing import point_to_point, through_poses

POSES = [(0.42, 0.36, 0.24, 0.0, 0.0, 0.0), (0.52, 0.36, 0.25, 0.0, 0.0, 0.05), (0.50, 0.40, 0.23, 0.0, 0.0, 0.0)]


class _CountingBackend(KinematicBackend):
    def __init__(self, *args, fail_at: int | None = None, interrupt: bool = False, **kw) -> None:  # type: ignore[no-untyped-def]
        super().__init__(*args, **kw)
        self.max_pending = 0
        self.fail_at = fail_at
        self.interrupt = interrupt

    def write_setpoints(self, block: SetpointBlock) -> None:
        super().write_setpoints(block)
        self.max_pending = max(self.max_pending, self.pending())

    def read_states(self):  # type: ignore[no-untyped-def]
        if self.fail_at is not None and self.executed >= self.fail_at:
            if self.interrupt:
                raise KeyboardInterrupt
            raise BackendError("plant fault")
        return super().read_states()


def test_records_exactly_the_planned_setpoints() -> None:
    traj = through_poses(POSES, dwell=0.02)
    backend = _CountingBackend(initial_pose=POSES[0])
    calls: list[tuple[int, int]] = []
    record = run(traj, backend, lookahead=37, progress=lambda d, t: calls.append((d, t)))
    block = traj.to_setpoints(LAB_PLANT)
    assert len(record) == len(traj)
    assert backend.max_pending <= 37
    assert np.array_equal(record.time, traj.time)
    assert np.array_equal(record.mover_set, block.position)
    assert np.array_equal(record.mover_velocity_set, block.velocity)
    assert np.array_equal(record.platform_set, traj.pose)
    assert np.array_equal(record.mover_actual, block.position)
    assert np.allclose(record.platform_actual, traj.pose, atol=1e-12)
    assert record.measures_platform
    assert np.isnan(record.mover_wrench).all()
    assert calls[-1] == (len(traj), len(traj))
    assert record.segments == traj.segments


def test_guard_runs_before_anything_moves() -> None:
    traj = point_to_point(POSES[0], POSES[1])
    backend = _CountingBackend(initial_pose=POSES[2])  # not where the trajectory starts
    with pytest.raises(GuardViolation, match="start"):
        run(traj, backend)
    assert backend.executed == 0 and backend.max_pending == 0


@pytest.mark.parametrize("interrupt", [False, True])
def test_stops_backend_on_error(interrupt: bool) -> None:
    traj = point_to_point(POSES[0], POSES[1])
    backend = _CountingBackend(initial_pose=POSES[0], fail_at=50, interrupt=interrupt)
    with pytest.raises(KeyboardInterrupt if interrupt else BackendError):
        run(traj, backend, lookahead=20)
    assert backend.stopped and backend.pending() == 0


def test_period_mismatch_raises() -> None:
    traj = point_to_point(POSES[0], POSES[1])
    with pytest.raises(ConfigError, match="resample"):
        run(traj, KinematicBackend(initial_pose=POSES[0], cycle_period=0.002))


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_record_round_trip(tmp_path, suffix: str) -> None:  # type: ignore[no-untyped-def]
    traj = through_poses(POSES[:2], dwell=0.01)
    record = run(traj, KinematicBackend(initial_pose=POSES[0], noise=1e-5), lookahead=10)
    path = record.save(tmp_path / f"run{suffix}")
    back = RunRecord.load(path)
    assert back.name == record.name and back.segments == record.segments and back.metadata == record.metadata
    for attr in (
        "time",
        "platform_set",
        "mover_set",
        "mover_velocity_set",
        "mover_acceleration_set",
        "mover_actual",
        "platform_measured",
        "platform_from_movers",
    ):
        assert np.allclose(getattr(back, attr), getattr(record, attr), rtol=1e-12, atol=1e-15), attr
    assert np.isnan(back.mover_wrench).all()
    if suffix == ".csv":
        header = next(line for line in path.read_text().splitlines() if not line.startswith("#"))
        assert header.split(",") == CSV_COLUMNS
        assert "x_set_mm" in CSV_COLUMNS and "gamma_set_deg" in CSV_COLUMNS and "m1_fx_N" in CSV_COLUMNS
        first = [line for line in path.read_text().splitlines() if not line.startswith("#")][1].split(",")
        assert float(first[CSV_COLUMNS.index("x_set_mm")]) == pytest.approx(420.0)
