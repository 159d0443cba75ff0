"""Many simulations of one scene stepped at once on MuJoCo Warp: the GPU path's physics.

Each :class:`~magbot6d.sim.Simulation` is one *world* of a batched MuJoCo Warp model (``mujoco_warp.put_model`` of
the scene's device form, :mod:`magbot6d.sim.warp_model`; ``mujoco_warp.put_data`` with ``nworld`` worlds). A call
of :meth:`WarpBatch.step` takes every world's per-step inputs (rows of :data:`magbot6d.sim.rollout.CONTROL_SPEC`,
what the CPU path hands ``mujoco.rollout``: ``ctrl | eq_active | mocap_pos | mocap_quat``), puts the worlds' states
and the inputs on the device, steps all worlds with ``mujoco_warp.step`` and checks every world after every step on
the device (the CPU simulation's divergence guard: every controller error within its limit, NaN failing; a finite
state; every PID integral inside its bound, where the device form's anti-windup would differ). The simulations stay
the authority: a world that ran is copied back into its simulation's ``MjData`` (time, ``qpos``, ``qvel``, ``act``,
warm start, and the last inputs), a world that failed or did not run is left as it was.

Devices: ``"warp"`` is MuJoCo Warp on a CUDA GPU; ``"warp-cpu"`` the same code on Warp's CPU device, for
development and debugging only (correct, but far slower than the CPU path). Without the ``gpu`` extra, or asking
for ``"warp"`` where Warp finds no CUDA device, :func:`warp_device` raises :class:`ConfigError` saying what to do.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np

from magbot6d.errors import ConfigError
from magbot6d.sim.base import FloatArray, SimulationBase
from magbot6d.sim.rollout import CONTROL_SPEC
from magbot6d.sim.stepping import DIVERGENCE_ANGLE, DIVERGENCE_LIMIT
from magbot6d.sim.warp_model import DeviceModel

__all__ = ["GPU_EXTRA", "WARP_DEVICES", "WarpBatch", "warp_device"]

WARP_DEVICES = ("warp", "warp-cpu")
"""MuJoCo Warp devices: ``"warp"`` (a CUDA GPU) and ``"warp-cpu"`` (Warp's CPU device: debugging only)."""
GPU_EXTRA = "the GPU path needs the `gpu` extra (MuJoCo Warp and NVIDIA Warp): pip install 'magbot6d[gpu]'"
CONTACTS_PER_WORLD = 24
"""Contacts MuJoCo Warp makes room for per world (the scene has none while a MagBot flies; tiles touched: a few)."""
ROWS_PER_WORLD = 128
"""Constraint rows per world (the mechanism's equality rows plus four per pyramidal contact, with room to spare)."""
_DIVERGED, _WOUND_UP, _NOT_FINITE = 1, 2, 3


def _import_warp() -> tuple[Any, Any]:
    """(warp, mujoco_warp), or :class:`ConfigError` naming the extra."""
    try:
        import warp

        warp.config.log_level = warp.LOG_WARNING  # no start-up banner on stdout (a command's --json owns it)
        import mujoco_warp
    except ImportError as exc:
        raise ConfigError(f"{GPU_EXTRA} ({exc})") from None
    return warp, mujoco_warp


def warp_device(device: str) -> str:
    """The Warp device name for ``device`` (``"warp"``: the preferred CUDA device, ``"warp-cpu"``: ``"cpu"``).

    Raises :class:`ConfigError` for another name, without the ``gpu`` extra, and for ``"warp"`` where Warp finds no
    CUDA device (naming the devices it found and the explicit ``"warp-cpu"`` opt-in).
    """
    if device not in WARP_DEVICES:
        raise ConfigError(
            f"device must be 'cpu' (MuJoCo on the CPU), 'warp' (MuJoCo Warp on a CUDA GPU) or 'warp-cpu' (MuJoCo "
            f"Warp on the CPU, for debugging only), got {device!r}"
        )
    wp, _ = _import_warp()
    wp.init()
    if device == "warp-cpu":
        return "cpu"
    if not wp.is_cuda_available():
        found = ", ".join(f"{d.alias} ({d.name})" for d in wp.get_devices()) or "none"
        raise ConfigError(
            f"device='warp' needs a CUDA GPU, but Warp {wp.__version__} found no CUDA device (devices: {found}); "
            "run on a machine with an NVIDIA GPU and its driver, or pass device='warp-cpu' to run the same path on "
            "the CPU, for debugging only (much slower than device='cpu')"
        )
    return str(wp.get_cuda_device().alias)


class WarpBatch:
    """Step ``simulations`` (all of one scene, with the same parameters) as the worlds of one MuJoCo Warp batch.

    Args:
        simulations: the simulations (world k is ``simulations[k]``).
        device: ``"warp"`` or ``"warp-cpu"`` (:func:`warp_device`).
    """

    def __init__(self, simulations: Sequence[SimulationBase], device: str) -> None:
        if not simulations:
            raise ConfigError("a WarpBatch needs at least one simulation")
        self.device = warp_device(device)
        wp, mjw = _import_warp()
        self._wp, self._mjw = wp, mjw
        first = simulations[0]
        self._form = DeviceModel(first)
        for k, sim in enumerate(simulations[1:], 1):
            if not _same_scene(first.model, sim.model):
                raise ConfigError(f"simulation {k} is not the scene of simulation 0; a WarpBatch steps one scene")
        self._sims = list(simulations)
        model = self._form.model
        n = len(simulations)
        self._nu, self._neq, self._nmocap = model.nu, model.neq, model.nmocap
        self._ncontrol = mujoco.mj_stateSize(model, CONTROL_SPEC)
        self.timestep = float(model.opt.timestep)
        with wp.ScopedDevice(self.device):
            self._m = mjw.put_model(model)
            self._m.opt.warn_overflow = 0  # reported per world by step(), not printed
            self._d = mjw.put_data(
                model, mujoco.MjData(model), nworld=n, nconmax=CONTACTS_PER_WORLD, njmax=ROWS_PER_WORLD
            )
            self._scale = wp.array(np.asarray(first._guard_scale, dtype=np.float32), dtype=wp.float32)
            self._adr = wp.array(self._form.integral_adr.astype(np.int32), dtype=wp.int32)
            self._bound = wp.array(self._form.integral_bound.astype(np.float32), dtype=wp.float32)
            self._failed = wp.zeros(n, dtype=wp.int32)
        from magbot6d.sim.warp_kernels import check_worlds

        self._check = check_worlds

    def __len__(self) -> int:
        return len(self._sims)

    @property
    def device_name(self) -> str:
        """The Warp device's name (e.g. the GPU's model, or the CPU)."""
        return str(self._wp.get_device(self.device).name)

    def step(self, controls: FloatArray, active: Sequence[bool]) -> list[str | None]:
        """Step every world through ``controls[k]`` ((N, nstep, ncontrol) rows of ``CONTROL_SPEC``, one per physics
        step) and copy the worlds with ``active[k]`` back into their simulations.

        Per world: None where it ran, else why it failed (its simulation is then unchanged). Inactive worlds step
        too (the batch steps as one) and are discarded.
        """
        wp, mjw, d = self._wp, self._mjw, self._d
        n = len(self._sims)
        controls = np.asarray(controls, dtype=np.float64)
        if controls.ndim != 3 or controls.shape[0] != n or controls.shape[2] != self._ncontrol:
            raise ConfigError(f"controls must be ({n}, nstep, {self._ncontrol}), got {controls.shape}")
        nstep = controls.shape[1]
        nu, neq, nm = self._nu, self._neq, self._nmocap
        per_step = np.ascontiguousarray(controls.transpose(1, 0, 2))  # (nstep, N, ncontrol)
        with wp.ScopedDevice(self.device):
            datas = [sim.data for sim in self._sims]
            d.qpos.assign(np.stack([x.qpos for x in datas]).astype(np.float32))
            d.qvel.assign(np.stack([x.qvel for x in datas]).astype(np.float32))
            if self._form.model.na:
                d.act.assign(np.stack([x.act for x in datas]).astype(np.float32))
            d.qacc_warmstart.assign(np.stack([x.qacc_warmstart for x in datas]).astype(np.float32))
            d.time.assign(np.array([x.time for x in datas], dtype=np.float32))
            ctrl = wp.array(per_step[:, :, :nu].astype(np.float32), dtype=wp.float32)
            eq = wp.array(per_step[:, :, nu : nu + neq] > 0.5, dtype=wp.bool)
            pos = per_step[:, :, nu + neq : nu + neq + 3 * nm].reshape(nstep, n, nm, 3)
            quat = per_step[:, :, nu + neq + 3 * nm :].reshape(nstep, n, nm, 4)
            mocap_pos = wp.array(pos.astype(np.float32), dtype=wp.vec3)
            mocap_quat = wp.array(quat.astype(np.float32), dtype=wp.quat)
            d.overflow.zero_()
            self._failed.zero_()
            for k in range(nstep):
                wp.copy(d.ctrl, ctrl[k])
                if neq:
                    wp.copy(d.eq_active, eq[k])
                if nm:
                    wp.copy(d.mocap_pos, mocap_pos[k])
                    wp.copy(d.mocap_quat, mocap_quat[k])
                mjw.step(self._m, d)
                wp.launch(
                    self._check,
                    dim=n,
                    inputs=[d.actuator_length, d.act, d.qpos, d.qvel, self._scale, self._adr, self._bound, k + 1],
                    outputs=[self._failed],
                )
            failed = self._failed.numpy()
            overflow = d.overflow.numpy()
            qpos, qvel = d.qpos.numpy(), d.qvel.numpy()
            act = d.act.numpy() if self._form.model.na else None
            warm = d.qacc_warmstart.numpy()
        out: list[str | None] = []
        for k, (sim, data) in enumerate(zip(self._sims, datas, strict=True)):
            reason = self._failure(int(failed[k]), int(overflow[k]), float(data.time))
            out.append(reason)
            if reason is not None or not active[k]:
                continue
            data.qpos[:] = qpos[k]
            data.qvel[:] = qvel[k]
            if act is not None:
                data.act[:] = act[k]
            data.qacc_warmstart[:] = warm[k]
            t = float(data.time)
            for _ in range(nstep):  # as mj_step advances it (float64 on the host; the device keeps float32)
                t += self.timestep
            data.time = t
            mujoco.mj_setState(sim.model, data, controls[k, -1], CONTROL_SPEC)
        return out

    def _failure(self, code: int, overflow: int, start: float) -> str | None:
        if overflow:
            return (
                f"MuJoCo Warp ran out of room for contacts or constraint rows ({CONTACTS_PER_WORLD} contacts, "
                f"{ROWS_PER_WORLD} rows per world; overflow bits {overflow}): the step was not computed in full"
            )
        if code == 0:
            return None
        step, kind = divmod(code, 4)
        when = f"at t = {start + step * self.timestep:.3f} s (MuJoCo Warp, device {self.device})"
        if kind == _DIVERGED:
            return (
                f"a mover left its setpoint by more than {DIVERGENCE_LIMIT * 1e3:.0f} mm or "
                f"{math.degrees(DIVERGENCE_ANGLE):.0f} deg {when}"
            )
        if kind == _WOUND_UP:
            return (
                f"a PID integral reached its bound {when}: there the device form's anti-windup differs from "
                "MuJoCo's PID (magbot6d.sim.warp_model); run this case with device='cpu'"
            )
        return f"the simulation state became non-finite {when}"


def _same_scene(a: mujoco.MjModel, b: mujoco.MjModel) -> bool:
    """Same sizes and the same actuator and joint parameters (what one batched device model assumes)."""
    sizes = ("nq", "nv", "nu", "na", "neq", "nmocap", "nbody", "ngeom")
    return all(getattr(a, s) == getattr(b, s) for s in sizes) and all(
        np.array_equal(getattr(a, f), getattr(b, f))
        for f in ("actuator_gainprm", "actuator_biasprm", "actuator_dynprm", "jnt_stiffness", "body_mass")
    )
