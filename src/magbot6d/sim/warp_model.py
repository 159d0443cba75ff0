"""The simulation's scene in the form MuJoCo Warp 4.0.0 takes: the device model of the GPU path.

MuJoCo Warp (``mujoco_warp`` 4.0.0) steps the same MjSpec scene as the CPU simulation, with two rewrites, because
it refuses two features the scene uses (``mujoco_warp.put_model`` raises ``NotImplementedError`` for them):

- **MuJoCo's native PID actuator** (``mjDYN_PID`` / ``mjGAIN_PID``, the movers' six axis controllers,
  :mod:`magbot6d.sim.mover`). Each is rewritten as MuJoCo's DC-motor actuator in its controller form
  (``set_to_dcmotor`` with motor constant = resistance = 1, no inductance, slew, voltage limit, thermal or friction
  model): its force is ``kp (pos - length) + kd (vel - velocity) + ki x_I + ff`` with ``x_I`` the integral of the
  position error, the back-EMF terms cancelling exactly, clamped to the same force range; the same three control
  inputs (position, velocity, feed-forward) at the same ``ctrl`` addresses and the integral in the same ``act``
  slot. On MuJoCo's CPU engine the two forms step the scene to the same states within round-off (about 2e-11;
  ``tests/test_warp_model.py``) **while every integral stays inside its bound** ``imax``. At the bound they differ:
  the PID stops integrating outwards (the integral may overshoot by a step), the DC-motor form clamps the integral
  to it. The GPU path therefore checks every PID integral after every physics step and ends a world's episode
  (``simulation_error``) where one reaches its bound, instead of stepping on with a different anti-windup.
  (The scene's bounds are the axes' force limits taken as m s, far beyond what the divergence guard lets a mover
  accumulate, so this is a safeguard, not a case that occurs in the scene's operation.)
- ``mjDSBL_AUTORESET`` (the CPU simulation switches MuJoCo's automatic reset off, to report a divergence instead):
  MuJoCo Warp has no automatic reset at all, so the flag is dropped from the device model; a diverged world is
  caught by the GPU path's own checks (non-finite state, the following-error limits of the divergence guard).

Everything else (bodies, joints, the equality constraints holding the mechanism together, the mocap setpoint bodies,
the filter nodes' damper actuators and springs, contacts, the Newton solver, the implicit-fast integrator, the
timestep) goes to the device as compiled. Parameters a simulation edits after compiling (the alpha/beta control
parameter sets) are copied from its live model. What still differs on the device is numerical: MuJoCo Warp computes
in float32 and its solver tolerance is at least 1e-6 (the CPU model's is 1e-8), so trajectories agree at the
physics level, not bit for bit (docs/scaling.md, "GPU path").
"""

from __future__ import annotations

import mujoco
import numpy as np

from magbot6d.errors import ConfigError
from magbot6d.sim.base import SimulationBase

__all__ = ["DeviceModel", "device_model"]

_PID = int(mujoco.mjtDyn.mjDYN_PID)
_INPUTS = int(mujoco.mjtCtrlInput.mjINPUT_POS | mujoco.mjtCtrlInput.mjINPUT_VEL | mujoco.mjtCtrlInput.mjINPUT_FF)
_DCMOTOR_IMAX = 8
"""``dynprm`` index of a DC-motor actuator's integral bound (a PID actuator keeps it at 0)."""
_DCMOTOR_GAINS = slice(4, 7)
"""``gainprm`` indices of a DC-motor actuator's controller gains kp, ki, kd."""


class DeviceModel:
    """The device form of one simulation's model (see the module docstring), for ``mujoco_warp.put_model``.

    Attributes:
        model: the compiled, rewritten MjModel (same sizes and addresses as the simulation's own).
        pid: ids of the actuators rewritten from native PID.
        integral_adr: their ``act`` addresses (the integrals).
        integral_bound: their bounds ``imax`` (the integral units, m s or rad s).
    """

    def __init__(self, simulation: SimulationBase) -> None:
        source = simulation.model
        spec = simulation.index.spec.copy()
        for act in spec.actuators:
            if int(act.dyntype) == _PID:
                _rewrite_pid(act)
        model = spec.compile()
        _check_layout(source, model)
        model.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
        self.model = model
        self.pid = np.flatnonzero(source.actuator_dyntype == _PID)
        self.integral_adr = np.asarray(source.actuator_actadr[self.pid], dtype=np.int64)
        self.integral_bound = np.asarray(source.actuator_dynprm[self.pid, 0], dtype=np.float64)
        self.sync(simulation)

    def sync(self, simulation: SimulationBase) -> None:
        """Copy what a simulation edits in its model after compiling (the alpha/beta parameter sets: PID gains,
        the filter nodes' damping and spring stiffness) into the device form."""
        src, dst, pid = simulation.model, self.model, self.pid
        other = np.flatnonzero(src.actuator_dyntype != _PID)
        dst.actuator_gainprm[pid, _DCMOTOR_GAINS] = np.stack(
            [-src.actuator_biasprm[pid, 1], src.actuator_gainprm[pid, 0], -src.actuator_biasprm[pid, 2]], axis=1
        )
        dst.actuator_dynprm[pid, _DCMOTOR_IMAX] = src.actuator_dynprm[pid, 0]
        dst.actuator_gainprm[other] = src.actuator_gainprm[other]
        dst.actuator_biasprm[other] = src.actuator_biasprm[other]
        dst.jnt_stiffness[:] = src.jnt_stiffness


def device_model(simulation: SimulationBase) -> DeviceModel:
    """The device form of ``simulation``'s model (raises :class:`ConfigError` for a PID actuator it cannot map)."""
    return DeviceModel(simulation)


def _rewrite_pid(act: mujoco.MjsActuator) -> None:
    """Rewrite one native PID actuator as the DC-motor controller form with the same force law."""
    name = act.name
    kp, kd, ki = -float(act.biasprm[1]), -float(act.biasprm[2]), float(act.gainprm[0])
    imax, slew = float(act.dynprm[0]), float(act.dynprm[1])
    if float(act.biasprm[0]) != 0.0 or slew > 0.0 or ki <= 0.0 or int(act.ctrlspec) != _INPUTS or act.actearly:
        raise ConfigError(
            f"PID actuator {name!r} has a form the GPU path does not map to MuJoCo Warp (it needs ki > 0, no slew "
            "limit, no constant bias, position/velocity/feed-forward inputs, actearly off); use device='cpu'"
        )
    act.set_to_dcmotor(motorconst=[1.0, 1.0], resistance=1.0, controller=[kp, ki, kd, 0.0, imax, 0.0], ctrlspec=_INPUTS)


def _check_layout(source: mujoco.MjModel, model: mujoco.MjModel) -> None:
    """The device form must index like the simulation's model: the same state, controls and addresses."""
    sizes = ("nq", "nv", "nu", "na", "neq", "nmocap", "nbody", "njnt", "ngeom")
    same = all(getattr(source, s) == getattr(model, s) for s in sizes)
    same = same and all(
        np.array_equal(getattr(source, f), getattr(model, f))
        for f in ("actuator_ctrladr", "actuator_ctrlnum", "actuator_actadr", "actuator_actnum", "actuator_trnid")
    )
    if not same:  # internal invariant: the rewrite keeps every address
        raise AssertionError("the MuJoCo Warp form of the scene does not index like the simulation's model")
