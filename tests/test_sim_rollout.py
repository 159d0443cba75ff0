"""Whole setpoint blocks in one mujoco.rollout call give the same records as the per-step Python loop.

Tolerance: 1e-12 (m, rad, N, Nm) on every recorded sample and on the final MuJoCo state. Measured: mover poses,
wrenches and the state agree bit for bit; the platform pose differs by ~1e-19 (its rotation is read from the body
quaternion instead of the matrix).
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")
sim_module = pytest.importorskip("magbot6d.sim")

from magbot6d.backends.sim import SimBackend  # noqa: E402
from magbot6d.backends.sim_rollout import rows_for_rollout  # noqa: E402
from magbot6d.cell.backend import SetpointBlock  # noqa: E402
from magbot6d.errors import BackendError  # noqa: E402
from magbot6d.motion.motions import circle_sine_z  # noqa: E402
from magbot6d.motion.run import run  # noqa: E402
from magbot6d.motion.trajectory import PlatformTrajectory  # noqa: E402

TOL = 1e-12
FIELDS = ("mover_actual", "mover_set", "mover_wrench", "platform_actual", "platform_set")


def _pair(traj, timestep=0.001, param_set=1, **kw):  # type: ignore[no-untyped-def]
    """The same run through the Python loop and through rollouts; both records and both simulations."""
    out = []
    for rollout in (False, True):
        sim = sim_module.Simulation(timestep=timestep, param_set=param_set)
        sim.reset(traj.start_pose)
        backend = SimBackend(sim, rollout=rollout, **kw)
        out.append((run(traj, backend), backend.simulation))
    return out


def _same(pair) -> None:  # type: ignore[no-untyped-def]
    (slow, sim_a), (fast, sim_b) = pair
    assert len(slow.time) == len(fast.time)
    for name in FIELDS:
        a, b = getattr(slow, name), getattr(fast, name)
        assert np.abs(a - b).max() <= TOL, name
    state_a, state_b = sim_a.get_state(), sim_b.get_state()
    assert np.abs(state_a.physics - state_b.physics).max() <= TOL
    assert np.array_equal(state_a.setpoints, state_b.setpoints)
    assert np.array_equal(state_a.set_velocity, state_b.set_velocity)
    assert np.array_equal(sim_a.mover_wrenches(), sim_b.mover_wrenches())  # what the last step left in MjData


def test_rollout_matches_the_python_loop_sample_by_sample() -> None:
    """Feed-forward of velocity, acceleration and the MagBot's inverse dynamics (a wrench per row)."""
    traj = circle_sine_z(turns=0.03)
    _same(_pair(traj))


def test_rollout_matches_with_several_steps_per_cycle_and_without_feed_forward() -> None:
    traj = circle_sine_z(turns=0.02)
    _same(_pair(traj, timestep=0.0005))  # two physics steps per cycle, setpoint extrapolated inside it
    _same(_pair(traj, feed_forward=False, param_set=2))


def test_rows_off_the_checks_are_left_to_the_python_loop() -> None:
    sim = sim_module.Simulation()
    traj = circle_sine_z(turns=0.02)
    block = traj.to_setpoints()
    n = len(block)
    assert rows_for_rollout(sim, block, True) == n  # all of it: its last cycle steps the simulation's own data
    position = block.position.copy()
    position[40, 0, 0] = -0.01  # off the tiles
    bad = SetpointBlock(block.time, position, block.velocity, block.acceleration)
    assert rows_for_rollout(sim, bad, True) == 40
    far = position.copy()
    far[30, 1, 0] += 0.2  # movers beyond the mechanism's distance
    assert rows_for_rollout(sim, SetpointBlock(block.time, far, block.velocity, block.acceleration), True) == 30


def _failing_both_ways(traj: PlatformTrajectory, block: SetpointBlock) -> tuple[list[str], list[np.ndarray]]:
    """``block`` from ``traj``'s start through the Python loop, then through the rollout: each run's error message
    (it must fail) and the physics state it leaves."""
    messages, states = [], []
    for rollout in (False, True):
        sim = sim_module.Simulation()
        sim.reset(traj.start_pose)
        backend = SimBackend(sim, rollout=rollout, wrench_feedforward=False)
        backend.write_setpoints(block)
        with pytest.raises(BackendError) as err:
            backend.read_states()
        messages.append(str(err.value))
        states.append(sim.get_state().physics)
    return messages, states


def test_a_diverging_block_fails_at_the_same_instant_either_way() -> None:
    """A setpoint jump: the rollout's divergence is replayed in Python, which names the first failing instant."""
    traj = circle_sine_z(turns=0.02)
    block = traj.to_setpoints()
    position = block.position.copy()
    position[20:, :, 1] += 0.06  # 60 mm jump of both movers along y: beyond the 50 mm following-error limit
    messages, _ = _failing_both_ways(traj, SetpointBlock(block.time, position, block.velocity, block.acceleration))
    assert messages[0] == messages[1] and "t = 0.02" in messages[0]


def test_a_block_diverging_in_its_last_cycle_is_replayed_from_its_start() -> None:
    """The last cycle steps the simulation's own data after the rollout: where it diverges, the simulation goes back
    to the block's start and the Python loop replays the block, so the error and the state it leaves are the same."""
    traj = circle_sine_z(turns=0.02)
    block = traj.to_setpoints().slice(0, 30)
    position = block.position.copy()
    position[-1, :, 1] += 0.06  # only the last row jumps beyond the following-error limit
    messages, states = _failing_both_ways(traj, SetpointBlock(block.time, position, block.velocity, block.acceleration))
    assert messages[0] == messages[1] and "t = 0.0300" in messages[0]
    assert np.abs(states[0] - states[1]).max() <= TOL


def test_the_whole_motion_feed_forward_matches_the_per_block_one() -> None:
    """``prepare`` evaluates the wrench feed-forward of the whole motion at once: the same knots every 20 ms as the
    100-row blocks the execution loop queues, interpolated through to the next block's first knot instead of each
    block's own last row, so the two differ by far less than the feed-forward itself (measured: 0.3 mN of 5.5 N on a
    whole circle; here a quarter of one). With an ``on_step`` hook nothing is computed ahead."""
    traj = circle_sine_z(turns=0.05)
    block = traj.to_setpoints()
    sim = sim_module.Simulation()
    sim.reset(traj.start_pose)
    whole = SimBackend(sim).prepare(block).wrench_feedforward
    assert whole is not None and whole.shape == (len(block), 2, 6)
    per_block = np.concatenate(
        [
            SimBackend(sim)._prepare(block.slice(k, min(k + 100, len(block)))).wrench_feedforward
            for k in range(0, len(block), 100)
        ]
    )
    assert np.abs(whole).max() > 1.0  # the MagBot's weight share at least: a real feed-forward is compared
    assert np.abs(whole - per_block).max() < 1e-3 * np.abs(whole).max()
    assert SimBackend(sim, on_step=lambda: None).prepare(block) is block


def test_controls_of_two_magbots_are_what_set_mover_targets_writes() -> None:
    """``BlockRollout.controls`` of MagBot 1 on top of MagBot 0's: every row is the control vector the scalar path
    leaves after ``set_mover_targets`` of both MagBots with that row's setpoints (bit for bit)."""
    import mujoco

    from magbot6d.geometry import Plant, TileLayout
    from magbot6d.sim.rollout import CONTROL_SPEC, BlockInputs, BlockRollout

    sim = sim_module.Simulation(plant=Plant(tiles=TileLayout(columns=8, rows=4), name="two"), magbots=2)
    rng = np.random.default_rng(3)
    rows = 4
    inputs = []
    for m in range(2):
        base = np.asarray(sim.get_state().setpoints)[m]  # (2, 3) where the MagBot stands
        position = base[None] + rng.normal(0.0, 1e-3, (rows, 2, 3))
        velocity = rng.normal(0.0, 0.1, (rows, 2, 3))
        acceleration = rng.normal(0.0, 1.0, (rows, 2, 6))
        wrench = rng.normal(0.0, 2.0, (rows, 2, 6))
        inputs.append(BlockInputs(position, velocity, acceleration, wrench))
    control = BlockRollout(sim, 0).controls(inputs[0])
    control = BlockRollout(sim, 1).controls(inputs[1], control)
    expected = np.empty(mujoco.mj_stateSize(sim.model, CONTROL_SPEC))
    for k in range(rows):
        for m, part in enumerate(inputs):
            assert part.velocity is not None and part.acceleration is not None and part.wrench is not None
            sim.set_mover_targets(
                m,
                part.position[k, 0],
                part.position[k, 1],
                part.velocity[k],
                part.acceleration[k],
                wrench=part.wrench[k],
            )
        mujoco.mj_getState(sim.model, sim.data, expected, CONTROL_SPEC)
        assert np.array_equal(control[k], expected), k
