"""The MuJoCo-free load model (magbot6d.mechanism.load.MagBotLoad) against the simulation's MuJoCo inverse dynamics
(magbot6d.sim.dynamics.MagBotDynamics): the same bodies, the same rule, the same numbers.

The two share no dynamics code: MagBotDynamics takes the mass matrix, bias forces and constraint Jacobian of the
compiled MuJoCo scene and splits the constraint forces by least compliance; MagBotLoad sums d'Alembert forces of
the described bodies over the mechanism's screws. Both differentiate the configuration map numerically: the
acceleration terms (A) agree to ~1e-12, the velocity terms (b) to the second differences' error, ~1e-7 N.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("mujoco")

import mujoco

from magbot6d.geometry import LAB_PLANT
from magbot6d.kinematics import Kinematics
from magbot6d.mechanism.chain import Chain
from magbot6d.mechanism.load import MagBotLoad
from magbot6d.motion.motions import multi_axis_motion, single_axis_sweep
from magbot6d.motion.timing import MotionLimits
from magbot6d.motion.trajectory import PlatformTrajectory
from magbot6d.sim import Simulation
from magbot6d.sim.dynamics import MagBotDynamics, load_model
from magbot6d.sim.scene import Payload, build_scene

PAYLOAD = Payload(0.3, (0.02, -0.015), size=(0.04, 0.05, 0.06))

A_TOLERANCE = 1e-9
"""|A| difference bound, N or Nm per m/s^2 or rad/s^2 (entries up to ~0.9): first differences agree to ~1e-12."""
B_TOLERANCE = 1e-6
"""|b| difference bound, N or Nm (entries up to ~16 N): the velocity terms' second differences agree to ~1e-7."""


def _knots(trajectory: PlatformTrajectory, every: int) -> tuple[np.ndarray, np.ndarray]:
    block = trajectory.to_setpoints()
    rows = np.arange(0, len(block), every)
    return block.position[rows][:, :, [0, 1, 5]], block.velocity[rows][:, :, [0, 1, 5]]


def _compare(
    reference: MagBotDynamics, model: MagBotLoad, movers: np.ndarray, rates: np.ndarray
) -> tuple[float, float]:
    a_ref, b_ref = reference.knots(movers, rates)
    a_new, b_new = model.knots(movers, rates)
    return float(np.abs(a_new - a_ref).max()), float(np.abs(b_new - b_ref).max())


def test_the_description_is_the_compiled_scene() -> None:
    """Bodies, frames, masses, centres of mass and inertias of the NumPy tree are MuJoCo's, at any configuration."""
    from magbot6d.mechanism.bodies import joint_positions_batch, magbot_bodies

    model, index = build_scene(LAB_PLANT, 1, (PAYLOAD,))
    chain = Chain(magbot_bodies(LAB_PLANT, index.options.shapes, (PAYLOAD,)))
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "magbot0/" + name) for name in chain.names]
    assert sorted(ids) == sorted(index.magbots[0].bodies)
    rot = np.zeros(9)
    for i, props in zip(ids, chain.mass_properties, strict=True):
        mujoco.mju_quat2Mat(rot, model.body_iquat[i])
        r = rot.reshape(3, 3)
        assert props.mass == pytest.approx(model.body_mass[i], rel=1e-14)
        np.testing.assert_allclose(props.com, model.body_ipos[i], rtol=0, atol=1e-15)
        np.testing.assert_allclose(props.inertia, r @ np.diag(model.body_inertia[i]) @ r.T, rtol=0, atol=1e-15)
    data = mujoco.MjData(model)
    kin = Kinematics(LAB_PLANT.platform)
    rng = np.random.default_rng(3)
    from magbot6d.sim.scene import magbot_joint_positions

    for _ in range(4):
        pose = (0.3, 0.25, rng.uniform(0.21, 0.26), rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), rng.uniform(-3, 3))
        m1, m2 = kin.inverse(pose)
        platform = kin.forward(m1, m2)
        joints = magbot_joint_positions(LAB_PLANT, tuple(platform), (m1.gamma, m2.gamma))
        for name, adr in index.magbots[0].qpos.items():
            value = joints[name]
            data.qpos[adr : adr + (7 if isinstance(value, list) else 1)] = value
        mujoco.mj_kinematics(model, data)
        config = joint_positions_batch(LAB_PLANT, np.array([platform]), np.array([[m1.gamma, m2.gamma]]))
        frames = chain.frames(config.base_position, config.base_yaw, config.joints)
        np.testing.assert_allclose(frames.com[0], data.xipos[ids], rtol=0, atol=1e-14)
        np.testing.assert_allclose(frames.rotation[0], data.xmat[ids].reshape(-1, 3, 3), rtol=0, atol=1e-14)


@pytest.fixture(scope="module")
def papers_motions() -> list[PlatformTrajectory]:
    """x and y sweeps (one base pose), circle + sine z, helix, tilt cos/sin."""
    limits = MotionLimits.paper_single_axis()
    motions = [single_axis_sweep(axis, count=1, repeats=1, limits=limits) for axis in ("x", "y")]
    return motions + [multi_axis_motion(name) for name in ("circle_sine_z", "helix", "tilt_cos_sin")]


@pytest.mark.parametrize("payloads", [(), (PAYLOAD,)], ids=["empty", "payload"])
def test_agrees_with_mujoco_on_the_papers_motions(
    papers_motions: list[PlatformTrajectory], payloads: tuple[Payload, ...]
) -> None:
    """Each of the paper's motions, a state every 0.8 s."""
    reference = MagBotDynamics.from_plant(LAB_PLANT, payloads)
    model = MagBotLoad(LAB_PLANT, payloads)
    for motion in papers_motions:
        movers, rates = _knots(motion, 800)
        worst_a, worst_b = _compare(reference, model, movers, rates)
        assert worst_a < A_TOLERANCE, motion.name
        assert worst_b < B_TOLERANCE, motion.name


def test_agrees_with_mujoco_at_random_poses_and_rates() -> None:
    """Anywhere in the workspace (any yaw, tilts to 11 deg, the height range) at up to ~1 m/s and ~1 rad/s."""
    reference = MagBotDynamics.from_plant(LAB_PLANT)
    model = MagBotLoad(LAB_PLANT)
    kin = Kinematics(LAB_PLANT.platform)
    rng = np.random.default_rng(7)
    g = LAB_PLANT.platform
    poses = np.column_stack(
        [
            rng.uniform(0.2, 0.6, 24),
            rng.uniform(0.2, 0.5, 24),
            rng.uniform(g.z_min + 0.002, g.z_max - 0.002, 24),
            rng.uniform(-0.2, 0.2, (24, 2)),
            rng.uniform(-np.pi, np.pi, 24),
        ]
    )
    movers = kin.inverse_batch(poses)
    rates = rng.normal(0.0, 0.4, movers.shape)
    rates[::4] = 0.0  # standing still: gravity alone
    worst_a, worst_b = _compare(reference, model, movers, rates)
    assert worst_a < A_TOLERANCE
    assert worst_b < B_TOLERANCE
    # The loads are not trivially small: the comparison means something.
    a, b = model.knots(movers, rates)
    assert np.abs(b).max() > 5.0 and np.abs(a).max() > 0.5


def test_the_simulation_uses_it_and_the_plans_agree() -> None:
    """A simulation's load model is the MuJoCo-free one (its scene matches the description); a plan's
    feed-forward and static loads agree with the MuJoCo model's row by row."""
    sim = Simulation()
    fast = load_model(sim)
    assert isinstance(fast, MagBotLoad)
    reference = MagBotDynamics.from_simulation(sim)
    block = single_axis_sweep("y", count=1, repeats=1, limits=MotionLimits.paper_single_axis()).to_setpoints()
    part = block.slice(0, 600)
    np.testing.assert_allclose(fast.feedforward(part), reference.feedforward(part), rtol=0, atol=B_TOLERANCE)
    np.testing.assert_allclose(fast.static_loads(part), reference.static_loads(part), rtol=0, atol=B_TOLERANCE)
    one = part.slice(300, 301)
    np.testing.assert_allclose(fast.feedforward(one), reference.feedforward(one), rtol=0, atol=B_TOLERANCE)


def test_an_edited_magbot_falls_back_to_the_compiled_model() -> None:
    """A scene whose MagBot differs from the description (here: a heavier platform plate) keeps the MuJoCo model."""

    def heavier(spec: mujoco.MjSpec) -> None:
        spec.geom("magbot0/plate").mass = 0.5

    sim = Simulation(scene_edit=heavier)
    assert isinstance(load_model(sim), MagBotDynamics)


_WITHOUT_MUJOCO = """
import sys
sys.modules['mujoco'] = None  # any import of MuJoCo fails
from dataclasses import replace
import numpy as np
from magbot6d.backends.ads_config import AdsConfig
from magbot6d.backends.ads import AdsBackend
from magbot6d.backends.plc_emulator import PlcEmulator, mover_poses
from magbot6d.motion.trajectory import PlatformTrajectory

start = np.array([0.48, 0.36, 0.240, 0.0, 0.0, 0.0])
w = np.pi / 0.4  # a 40 mm y move in 0.4 s, rest to rest (up to 1.2 m/s^2)

def law(t):
    s = 0.5 - 0.5 * np.cos(w * t)
    step = np.array([0.0, 0.04, 0.0, 0.0, 0.0, 0.0])
    rate = (0.5 * w * np.sin(w * t))[:, None] * step
    return start + s[:, None] * step, rate, (0.5 * w * w * np.cos(w * t))[:, None] * step

plan = PlatformTrajectory.from_function(law, 0.4, 1e-3, 'y move')
block = plan.to_setpoints()
config = replace(AdsConfig(), wrench_feedforward=True, drive_kffa=(1.26, 1.26, 1.26, 0.0025, 0.0025, 0.0051))
emulator = PlcEmulator(config, initial_pose=mover_poses(np.asarray(plan.start_pose)), lifetime_s=30.0).start()
try:
    backend = AdsBackend(emulator.net_id, emulator.address, config=config)
    try:
        prepared = backend.prepare(block)
    finally:
        backend.close()
finally:
    emulator.close()
wrench = prepared.wrench_feedforward
assert 'mujoco' not in [m for m in sys.modules if sys.modules[m] is not None]
print(len(block), float(np.abs(wrench[:, :, 3]).max()))
"""


def test_the_machines_feedforward_needs_no_mujoco() -> None:
    """[ads] wrench_feedforward: AdsBackend.prepare fills the wrench in a process that cannot import MuJoCo."""
    pytest.importorskip("pyads")
    result = subprocess.run([sys.executable, "-c", _WITHOUT_MUJOCO], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    rows, roll = result.stdout.split()
    assert int(rows) == 401
    assert float(roll) > 0.03  # the MagBot's roll moment under the sweep's y acceleration, Nm
