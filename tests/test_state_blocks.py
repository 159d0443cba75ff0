"""The block path (a backend's executed cycles as StateBlock arrays) records exactly what the per-row path does.

Exact: np.array_equal on every array of the Record (the block path only moves the same float64 values into arrays
without building one BackendState per cycle).
"""

from __future__ import annotations

import numpy as np
import pytest

from magbot6d.backends.sim_queue import SimulationQueue
from magbot6d.cell.backend import BackendState, BackendWrapper, StateBlock, block_reader
from magbot6d.cell.record import Record
from magbot6d.errors import BackendError

pytest.importorskip("mujoco")
sim_module = pytest.importorskip("magbot6d.sim")

from magbot6d.backends.sim import SimBackend  # noqa: E402
from magbot6d.motion.motions import circle_sine_z  # noqa: E402
from magbot6d.motion.run import run_record  # noqa: E402


class _PerRow(SimBackend):
    """A SimBackend whose read_states is overridden, so the loop keeps its per-row path."""

    def read_states(self) -> list[BackendState]:
        return super().read_states()


def _arrays(record: Record) -> dict[str, np.ndarray]:
    out = {k: np.asarray(v) for k, v in record.plan.arrays().items() if k != "info"}
    out["actual_position"] = record.actual_position
    assert record.wrench is not None and record.platform_actual is not None
    out["wrench"], out["platform_actual"] = record.wrench, record.platform_actual
    return out


@pytest.mark.parametrize("lookahead", [37, 100000])
def test_block_path_records_bit_identically(lookahead: int) -> None:
    traj = circle_sine_z(turns=0.03)
    records = []
    for cls in (_PerRow, SimBackend):
        sim = sim_module.Simulation()
        sim.reset(traj.start_pose)
        backend = cls(sim)
        assert (block_reader(backend) is None) == (cls is _PerRow)
        records.append(run_record(traj, backend, lookahead=lookahead))
    slow, fast = (_arrays(r) for r in records)
    assert slow.keys() == fast.keys()
    for key in slow:
        assert slow[key].dtype == fast[key].dtype and np.array_equal(slow[key], fast[key]), key
    assert records[0].plan.phases == records[1].plan.phases


def test_state_block_is_a_sequence_of_states() -> None:
    rng = np.random.default_rng(0)
    states = [
        BackendState(
            0.001 * i, rng.normal(size=(2, 6)), rng.normal(size=(2, 6)), rng.normal(size=(2, 6)), rng.normal(size=6)
        )
        for i in range(5)
    ]
    block = StateBlock.from_states(states)
    assert len(block) == 5 and block.platform_pose is not None and block.platform_pose.shape == (5, 6)
    for a, b in zip(block, states, strict=True):
        assert a.time == b.time and np.array_equal(a.mover_pose, b.mover_pose)
        assert a.mover_wrench is not None and b.mover_wrench is not None
        assert np.array_equal(a.mover_wrench, b.mover_wrench)
    assert block[-1].time == states[-1].time and len(block[1:3]) == 2
    with pytest.raises(IndexError):
        block[5]
    joined = StateBlock.concatenate([block[:2], block[2:]])
    assert np.array_equal(joined.mover_setpoint, block.mover_setpoint)
    missing = StateBlock.from_states([BackendState(0.0, np.zeros((2, 6)), np.zeros((2, 6)))])
    assert missing.mover_wrench is None and missing.platform_pose is None
    with pytest.raises(BackendError):
        StateBlock.from_states([])


def test_only_a_backend_whose_read_states_the_blocks_stand_for_is_read_in_blocks() -> None:
    assert "read_state_blocks" in vars(SimulationQueue)
    sim = sim_module.Simulation()
    sim.reset(circle_sine_z(turns=0.03).start_pose)
    assert block_reader(SimBackend(sim)) is not None
    assert block_reader(BackendWrapper(SimBackend(sim))) is None  # forwards attributes, may change the states
