"""The MagBot-aware wrench feed-forward (magbot6d.motion.feedforward) and its path into the simulation."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

from magbot6d.backends.base import SetpointBlock
from magbot6d.backends.sim import SimBackend
from magbot6d.errors import BackendError, OutOfWorkspace
from magbot6d.experiments.tracking import record_errors
from magbot6d.mechanism.load import MagBotLoad
from magbot6d.motion.feedforward import LoadModel
from magbot6d.motion.motions import single_axis_sweep
from magbot6d.motion.run import RunRecord, run
from magbot6d.motion.timing import MotionLimits
from magbot6d.motion.trajectory import PlatformTrajectory
from magbot6d.sim import Simulation
from magbot6d.sim.dynamics import load_model


@pytest.fixture(scope="module")
def y_sweep() -> PlatformTrajectory:
    """The paper's y sweep at one base pose (0.5 m/s, jerk-limited, mover acceleration up to 10 m/s^2)."""
    return single_axis_sweep("y", count=1, repeats=1, limits=MotionLimits.paper_single_axis())


def _run(trajectory: PlatformTrajectory, wrench_feedforward: bool) -> tuple[RunRecord, Simulation]:
    sim = Simulation(timestep=trajectory.period)
    sim.reset(trajectory.start_pose)
    backend = SimBackend(sim, cycle_period=trajectory.period, wrench_feedforward=wrench_feedforward)
    try:
        return run(trajectory, backend), sim
    finally:
        backend.close()


def test_static_load_equals_measured_mover_load() -> None:
    """At rest the modelled load (plus the drives' own z weight feed-forward) is what the controllers carry."""
    sim = Simulation()
    sim.step(300)
    measured = sim.mover_wrenches(0)
    dyn = load_model(sim)
    setpoints = sim.get_state().setpoints[0][None]
    load = dyn.mover_loads(setpoints, np.zeros((1, 2, 3)), np.zeros((1, 2, 3)))[0]
    z_total = load[:, 2] + sim.index.mover_weight_ff
    np.testing.assert_allclose(z_total, measured[:, 2], rtol=0.02)
    # The MagBot's weight share: half of it on each mover.
    np.testing.assert_allclose(load[:, 2], 0.5 * sim.index.magbots[0].mass * 9.80665, rtol=0.01)
    # The links push the movers apart; the x forces and the tilt torques match as well.
    np.testing.assert_allclose(load[:, 0], measured[:, 0], rtol=0.02, atol=1e-3)
    np.testing.assert_allclose(load[:, 3:5], measured[:, 3:5], atol=3e-3)


def test_lateral_acceleration_load_is_the_roll_moment() -> None:
    """A y acceleration of both movers: each carries half the MagBot's mass and a roll moment about x."""
    sim = Simulation()
    dyn = load_model(sim)
    a, b = dyn.knot(sim.get_state().setpoints[0], np.zeros((2, 3)))
    per_unit = a[:, :, 1] + a[:, :, 4]  # both movers accelerate 1 m/s^2 along y
    half = 0.5 * sim.index.magbots[0].mass
    np.testing.assert_allclose(per_unit[:, 1], half, rtol=0.02)
    # Roll moment ~ m h / 2 per mover with the centre of mass far above the movers (and of the right sign).
    assert np.all(per_unit[:, 3] < -0.03)
    assert b.shape == (2, 6)


def test_feedforward_cuts_the_y_sweep_error(y_sweep: PlatformTrajectory) -> None:
    off, _ = _run(y_sweep, wrench_feedforward=False)
    on, _ = _run(y_sweep, wrench_feedforward=True)
    e_off, e_on = record_errors(off, "sweep *"), record_errors(on, "sweep *")
    assert e_off["y_mm"]["mae"] > 0.2  # the old behaviour: the MagBot's roll moment loads the tilt loops
    assert e_on["y_mm"]["mae"] <= 0.05
    assert e_off["y_mm"]["mae"] >= 5.0 * e_on["y_mm"]["mae"]
    roll_off = np.abs(off.mover_actual[:, :, 3]).mean()
    roll_on = np.abs(on.mover_actual[:, :, 3]).mean()
    assert roll_off >= 5.0 * roll_on
    for key in ("x_mm", "z_mm", "alpha_deg", "beta_deg", "gamma_deg"):
        unit = 0.05
        assert e_on[key]["mae"] <= unit, key


def test_hand_over_is_bumpless() -> None:
    """Standing still with the feed-forward switched on moves nothing (the integrators hand the load over)."""
    sim = Simulation()
    pose = tuple(sim.default_poses()[0])
    hold = PlatformTrajectory.dwell(pose, 0.3)
    before = sim.mover_poses(0)
    backend = SimBackend(sim, wrench_feedforward=True)
    record = run(hold, backend)
    assert np.abs(record.mover_actual - before[None]).max() < 2e-5
    backend.close()
    # Back on the integrators after stop(): the alpha/beta feed-forward inputs are 0 again.
    ctrl = sim.data.ctrl
    for mover in sim.index.magbots[0].movers:
        assert ctrl[mover.ctrl[3] + 2] == 0.0 and ctrl[mover.ctrl[4] + 2] == 0.0


def test_off_switch_is_the_old_path(y_sweep: PlatformTrajectory) -> None:
    """wrench_feedforward=False runs exactly what set_mover_targets without a wrench runs."""
    short = y_sweep.slice(0, 400)
    record, _ = _run(short, wrench_feedforward=False)
    sim = Simulation(timestep=short.period)
    sim.reset(short.start_pose)
    block = short.to_setpoints(sim.plant)
    poses = []
    for i in range(len(block)):
        poses.append(sim.mover_poses(0))
        pos = block.position[i][:, [0, 1, 5]]
        sim.set_mover_targets(0, pos[0], pos[1], block.velocity[i][:, [0, 1, 5]], block.acceleration[i][:, [0, 1, 5]])
        sim.step(1)
    np.testing.assert_array_equal(record.mover_actual, np.array(poses))


def test_to_setpoints_fills_the_wrench(y_sweep: PlatformTrajectory) -> None:
    sim = Simulation()
    dyn = load_model(sim)
    part = y_sweep.slice(0, 300)
    block = part.to_setpoints(sim.plant, feedforward=dyn)
    assert block.wrench_feedforward is not None and block.wrench_feedforward.shape == (len(part), 2, 6)
    assert part.to_setpoints(sim.plant).wrench_feedforward is None
    # Slicing keeps the rows; a slice computed on its own agrees (knots differ, the model does not).
    sub = block.slice(100, 200)
    assert sub.wrench_feedforward is not None
    np.testing.assert_allclose(sub.wrench_feedforward, block.wrench_feedforward[100:200])
    alone = dyn.feedforward(part.to_setpoints(sim.plant).slice(100, 200))
    np.testing.assert_allclose(alone, sub.wrench_feedforward, atol=2e-3)
    # Plant-built model (no simulation needed) gives the same numbers.
    other = MagBotLoad(sim.plant)
    np.testing.assert_allclose(other.feedforward(sub), sub.wrench_feedforward, atol=1e-6)


def test_setpoint_block_wrench_validation() -> None:
    n = 3
    t: np.ndarray = np.arange(n) * 0.001
    z = np.zeros((n, 2, 6))
    assert SetpointBlock(t, z, z, z).wrench_feedforward is None
    block = SetpointBlock(t, z, z, z, None, np.ones((n, 2, 6)))
    sliced = block.slice(1, 3).wrench_feedforward
    assert sliced is not None and sliced.shape == (2, 2, 6)
    with pytest.raises(BackendError, match="wrench_feedforward must have shape"):
        SetpointBlock(t, z, z, z, None, np.ones((n, 2, 3)))
    bad = np.ones((n, 2, 6))
    bad[1, 0, 3] = np.nan
    with pytest.raises(BackendError, match="NaN"):
        SetpointBlock(t, z, z, z, None, bad)


def test_set_mover_targets_wrench_goes_to_the_feedforward_inputs() -> None:
    sim = Simulation()
    sp = sim.get_state().setpoints[0]
    wrench = np.arange(12, dtype=float).reshape(2, 6) * 0.1
    sim.set_mover_targets(0, sp[0], sp[1], wrench=wrench)
    ctrl = sim.data.ctrl
    for i, mover in enumerate(sim.index.magbots[0].movers):
        ff = np.array([ctrl[mover.ctrl[k] + 2] for k in range(6)])
        expected = wrench[i].copy()
        expected[2] += sim.index.mover_weight_ff
        np.testing.assert_allclose(ff, expected)
    with pytest.raises(OutOfWorkspace):
        sim.set_mover_targets(0, sp[0], sp[1], wrench=np.zeros((2, 3)))


def test_one_row_blocks_hold_the_knot(y_sweep: PlatformTrajectory) -> None:
    """A backend fed one setpoint a cycle gets (nearly) the wrench of the whole block, at one knot per 20 ms."""
    sim = Simulation()
    dyn = load_model(sim)
    block = y_sweep.slice(0, 600).to_setpoints(sim.plant)
    whole = dyn.feedforward(block)
    rows = np.concatenate([dyn.feedforward(block.slice(i, i + 1)) for i in range(len(block))])
    peak = np.abs(whole).max(axis=0)
    assert np.all(np.abs(rows - whole).max(axis=0) <= 0.02 * peak + 1e-3)


class _EncodingBackend:
    """What the ADS backend does with [ads] wrench_feedforward: encode each platform block into accelerations."""

    def __init__(self, inner: SimBackend, dynamics: LoadModel, kffa: np.ndarray) -> None:
        self.inner, self.dynamics, self.kffa = inner, dynamics, kffa

    def __getattr__(self, name: str) -> object:
        return getattr(self.inner, name)

    @property
    def cycle_period(self) -> float:
        return self.inner.cycle_period

    @property
    def measures_platform(self) -> bool:
        return self.inner.measures_platform

    def write_setpoints(self, block: SetpointBlock) -> None:
        from magbot6d.motion.feedforward import encode_in_acceleration

        self.inner.write_setpoints(encode_in_acceleration(block, self.dynamics, self.kffa))


def _drive_kffa(sim: Simulation) -> np.ndarray:
    return np.array(
        [[g.x.kffa, g.y.kffa, g.z.kffa, g.alpha.kffa, g.beta.kffa, g.gamma.kffa] for g in sim.index.gains[0]]
    )


def test_acceleration_encoded_feedforward_equals_the_wrench_channel(y_sweep: PlatformTrajectory) -> None:
    """A drive that takes only position/velocity/acceleration (XPlanar) gets the same feed-forward through Kffa a:
    the y sweep on the plain drives with encoded accelerations tracks like the wrench channel."""
    sim = Simulation(timestep=y_sweep.period)
    sim.reset(y_sweep.start_pose)
    plain = SimBackend(sim, cycle_period=y_sweep.period, wrench_feedforward=False)
    backend = _EncodingBackend(plain, load_model(sim), _drive_kffa(sim))
    try:
        encoded = run(y_sweep, backend)  # type: ignore[arg-type]
    finally:
        plain.close()
    wrench, _ = _run(y_sweep, wrench_feedforward=True)
    off, _ = _run(y_sweep, wrench_feedforward=False)
    e_enc, e_wr, e_off = (record_errors(r, "sweep *") for r in (encoded, wrench, off))
    assert e_enc["y_mm"]["mae"] <= 0.05
    assert e_off["y_mm"]["mae"] >= 5.0 * e_enc["y_mm"]["mae"]
    assert abs(e_enc["y_mm"]["mae"] - e_wr["y_mm"]["mae"]) <= 0.2 * e_wr["y_mm"]["mae"] + 1e-3
    assert e_enc["alpha_deg"]["mae"] <= 0.05


def test_acceleration_encoding_leaves_positions_and_rest_alone(y_sweep: PlatformTrajectory) -> None:
    from magbot6d.motion.feedforward import encode_in_acceleration

    sim = Simulation()
    dyn = load_model(sim)
    kffa = _drive_kffa(sim)
    block = y_sweep.to_setpoints(sim.plant)
    encoded = encode_in_acceleration(block, dyn, kffa)
    np.testing.assert_array_equal(encoded.position, block.position)
    np.testing.assert_array_equal(encoded.velocity, block.velocity)
    assert np.abs(encoded.acceleration[:, :, 3]).max() > 1.0  # the roll moment goes into the tilt axes
    rest = PlatformTrajectory.dwell(y_sweep.start_pose, 0.05).to_setpoints(sim.plant)
    np.testing.assert_allclose(encode_in_acceleration(rest, dyn, kffa).acceleration, 0.0, atol=1e-9)
    # A drive whose Kffa covers only the mover itself gets the MagBot's share on top (x, y, gamma).
    bare = np.tile([sim.plant.mover.mass, sim.plant.mover.mass, 1.26, kffa[0, 3], kffa[0, 4], kffa[0, 5]], (2, 1))
    more = encode_in_acceleration(block, dyn, bare)
    assert np.abs(more.acceleration[:, :, 1]).max() > np.abs(encoded.acceleration[:, :, 1]).max()
    with pytest.raises(Exception, match="six positive numbers"):
        encode_in_acceleration(block, dyn, [1.0, 1.0, 1.0, 0.0, 0.0025, 0.005])


def test_the_feedforward_works_on_the_mechanisms_bound() -> None:
    """At z = 205 mm (the paper's lowest height, mover distance at its maximum) the model's central differences
    step just beyond the bound: the hold runs instead of refusing a pose the guard accepted."""
    from magbot6d.motion.run import run
    from magbot6d.motion.trajectory import PlatformTrajectory

    pose = (0.48, 0.36, 0.205, 0.0, 0.0, 0.0)
    sim = Simulation()
    sim.reset(pose)
    record = run(PlatformTrajectory.dwell(pose, 0.05, 0.001, "hold"), SimBackend(sim))
    assert len(record) == 51
    assert np.abs(record.platform_actual[-1] - np.array(pose)).max() < 1e-4  # held within 0.1 mm / mrad
