"""The scene's MuJoCo Warp form (magbot6d.sim.warp_model), checked on MuJoCo's CPU engine (no Warp needed): the
PID actuators rewritten as DC-motor controllers step the scene as the native PIDs do, within round-off, while every
integral is inside its bound; at the bound the two anti-windups differ (why the GPU path stops a world there)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")
import mujoco
import mujoco.rollout

from magbot6d.sim import Simulation
from magbot6d.sim.rollout import CONTROL_SPEC
from magbot6d.sim.warp_model import device_model

STEPS = 400


def _roll(model: mujoco.MjModel, sim: Simulation, control: np.ndarray) -> np.ndarray:
    full = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
    state0 = np.empty(mujoco.mj_stateSize(sim.model, full))
    mujoco.mj_getState(sim.model, sim.data, state0, full)
    warm = sim.data.qacc_warmstart
    states, _ = mujoco.rollout.rollout(
        model, mujoco.MjData(model), state0, control, control_spec=CONTROL_SPEC, initial_warmstart=warm
    )
    return np.asarray(states[0])


def test_the_device_form_steps_like_the_native_pid_until_an_integral_reaches_its_bound() -> None:
    sim = Simulation()
    form = device_model(sim)
    m = form.model
    assert not (m.actuator_dyntype == int(mujoco.mjtDyn.mjDYN_PID)).any()
    assert len(form.pid) == 12 and not m.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    base = np.empty(mujoco.mj_stateSize(sim.model, CONTROL_SPEC))
    mujoco.mj_getState(sim.model, sim.data, base, CONTROL_SPEC)
    control = np.repeat(base[None], STEPS, axis=0)
    t = np.arange(STEPS) * sim.timestep
    mocap = sim.model.nu + sim.model.neq
    for axis, amplitude in ((0, 0.02), (1, 0.01)):  # both movers' setpoints sway by cm: the PIDs work
        for mover in (0, 3):
            control[:, mocap + mover + axis] += amplitude * np.sin(2.0 * np.pi * (1.0 + axis) * t)
    native = _roll(sim.model, sim, control)
    device = _roll(m, sim, control)
    assert np.ptp(native[:, 1 : 1 + sim.model.nq], axis=0).max() > 0.005
    assert np.abs(native - device).max() <= 1e-9  # measured: ~2e-11
    # The anti-windups differ at the bound: with a bound the integrals reach, the trajectories part.
    sim.model.actuator_dynprm[form.pid, 0] = 1e-5
    m.actuator_dynprm[form.pid, 8] = 1e-5
    assert np.abs(_roll(sim.model, sim, control) - _roll(m, sim, control)).max() > 1e-6
