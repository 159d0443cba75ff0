"""KinematicBackend: the ideal plant used to test everything above the Backend protocol."""

from __future__ import annotations

import numpy as np
import pytest

from magbot6d.backends.base import Backend
from magbot6d.backends.replay import KinematicBackend
from magbot6d.errors import BackendError
from magbot6d.motion.timing import point_to_point

START = (0.42, 0.36, 0.24, 0.0, 0.0, 0.0)
END = (0.52, 0.36, 0.24, 0.0, 0.0, 0.0)


def test_is_a_backend() -> None:
    assert isinstance(KinematicBackend(), Backend)


def test_executes_queue_in_order() -> None:
    block = point_to_point(START, END).to_setpoints()
    backend = KinematicBackend(initial_pose=START)
    backend.write_setpoints(block.slice(0, 10))
    backend.write_setpoints(block.slice(10, 25))
    assert backend.pending() == 25
    states = backend.read_states()
    assert len(states) == 25 and backend.pending() == 0
    assert np.allclose([s.time for s in states], block.time[:25])
    assert np.allclose([s.mover_setpoint for s in states], block.position[:25])
    assert np.allclose([s.mover_pose for s in states], block.position[:25])
    assert np.allclose(states[-1].platform_pose, block.platform[24], atol=1e-12)


def test_lag_and_noise_are_deterministic() -> None:
    block = point_to_point(START, END).to_setpoints()
    runs = []
    for _ in range(2):
        backend = KinematicBackend(initial_pose=START, lag=3, noise=1e-5, seed=7)
        backend.write_setpoints(block)
        runs.append(np.array([s.mover_pose for s in backend.read_states()]))
    assert np.array_equal(runs[0], runs[1])
    assert np.allclose(runs[0][10, :, 0], block.position[7, :, 0], atol=1e-4)
    assert not np.allclose(runs[0][10, :, 0], block.position[7, :, 0], atol=1e-9)


def test_stop_and_close() -> None:
    backend = KinematicBackend(initial_pose=START)
    backend.write_setpoints(point_to_point(START, END).to_setpoints())
    backend.stop()
    assert backend.pending() == 0 and backend.read_states() == []
    backend.close()
    backend.close()
    with pytest.raises(BackendError):
        backend.write_setpoints(point_to_point(START, END).to_setpoints())
