"""The GPU path (``ReachVectorEnv(device="warp")``, MuJoCo Warp): its clear errors, and on Warp's CPU device the
same physics as the CPU path within a stated tolerance, the one guard on every world's rows.

The messages run in the default set (no Warp kernel, no Warp import). The kernel-running tests are ``slow``: MuJoCo
Warp compiles its kernels on first use (minutes on this CPU, cached in ~/.cache/warp after) and Warp's CPU device
takes about 60 ms per physics step of two worlds here.
"""

from __future__ import annotations

import sys
import types
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("gymnasium")

from magbot6d.envs.vector import ReachVectorEnv
from magbot6d.errors import ConfigError
from magbot6d.sim.warp_batch import warp_device

POSITION_TOLERANCE = 0.05e-3
"""m: platform and mover positions, warp against CPU (measured after 0.4 s of random actions: ~1e-4 mm)."""
ANGLE_TOLERANCE = 0.05e-3
"""rad: platform and mover angles (measured: ~3e-3 mrad)."""


def test_an_unknown_device_is_refused_naming_the_choices() -> None:
    with pytest.raises(ConfigError, match=r"device must be 'cpu'.*'warp'.*'warp-cpu'.*debugging only"):
        ReachVectorEnv(2, device="gpu")


def test_without_the_gpu_extra_the_error_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "warp", None)  # import fails as where the package is missing
    monkeypatch.setitem(sys.modules, "mujoco_warp", None)
    with pytest.raises(ConfigError, match=r"needs the `gpu` extra.*pip install 'magbot6d\[gpu\]'"):
        ReachVectorEnv(2, device="warp")


def test_without_a_cuda_device_the_error_names_the_devices_and_the_cpu_opt_in(monkeypatch: pytest.MonkeyPatch) -> None:
    """Warp present but no CUDA device (a stand-in Warp module, so this runs the same on a GPU machine)."""
    cpu = types.SimpleNamespace(alias="cpu", name="x86_64")
    fake = types.SimpleNamespace(
        __version__="1.20.1",
        LOG_WARNING=30,
        config=types.SimpleNamespace(log_level=20),
        init=lambda: None,
        is_cuda_available=lambda: False,
        get_devices=lambda: [cpu],
    )
    monkeypatch.setitem(sys.modules, "warp", fake)
    monkeypatch.setitem(sys.modules, "mujoco_warp", types.ModuleType("mujoco_warp"))
    with pytest.raises(ConfigError) as caught:
        warp_device("warp")
    message = str(caught.value)
    assert "needs a CUDA GPU" in message and "cpu (x86_64)" in message
    assert "device='warp-cpu'" in message and "debugging only" in message
    assert warp_device("warp-cpu") == "cpu"


def test_threads_belong_to_the_cpu_path() -> None:
    with pytest.raises(ConfigError, match="threads applies to device='cpu' only"):
        ReachVectorEnv(2, threads=2, device="warp-cpu")


# ---------------------------------------------------------------------- on Warp's CPU device (kernels)
def _warp_or_skip() -> None:
    pytest.importorskip("mujoco_warp")
    pytest.importorskip("warp")


@pytest.mark.slow
def test_here_without_cuda_device_warp_is_refused_for_real() -> None:
    _warp_or_skip()
    import warp

    warp.init()
    if warp.is_cuda_available():
        pytest.skip("this machine has a CUDA device")
    with pytest.raises(ConfigError, match="needs a CUDA GPU"):
        warp_device("warp")


@pytest.mark.slow
def test_warp_cpu_steps_the_same_physics_as_the_cpu_path() -> None:
    """Two worlds, the same seeds and random actions as two CPU sub-environments, an autoreset included
    (time limit 8 steps): every observation agrees within mm/100 and mrad/20, the rewards and episode ends too.
    Not bit for bit: MuJoCo Warp computes in float32 with its own solver (tolerance 1e-6, the CPU's 1e-8), and
    its model form of the PID actuators rounds differently (magbot6d.sim.warp_model)."""
    _warp_or_skip()
    kwargs = {"time_limit": 0.08, "workspace_mode": "clip"}
    gpu = ReachVectorEnv(2, device="warp-cpu", **kwargs)
    cpu = ReachVectorEnv(2, threads=1, **kwargs)
    assert type(gpu).__name__ == "WarpReachVectorEnv" and isinstance(gpu, ReachVectorEnv)
    a, _ = gpu.reset(seed=3)
    b, _ = cpu.reset(seed=3)
    assert np.array_equal(a, b)  # the same settled start (the CPU simulations are the state's authority)
    layout = gpu.envs[0].observation_layout
    positions = np.r_[0:3, 18:21, 24:27]
    angles = np.r_[3:6, 21:24, 27:30]
    rng = np.random.default_rng(0)
    worst = [0.0, 0.0]
    for _ in range(10):
        actions = rng.uniform(-1.0, 1.0, (2, 6)).astype(np.float32)
        oa, ra, ta, ua, ia = gpu.step(actions)
        ob, rb, tb, ub, ib = cpu.step(actions)
        assert list(ia["termination"]) == list(ib["termination"]) == ["", ""]
        assert np.array_equal(ta, tb) and np.array_equal(ua, ub)
        worst[0] = max(worst[0], float(np.abs(oa[:, positions] - ob[:, positions]).max()))
        worst[1] = max(worst[1], float(np.abs(oa[:, angles] - ob[:, angles]).max()))
        assert np.abs(oa[:, layout["platform_command"]] - ob[:, layout["platform_command"]]).max() <= 1e-9
        assert np.abs(ra - rb).max() <= 1e-3
    assert worst[0] <= POSITION_TOLERANCE and worst[1] <= ANGLE_TOLERANCE, worst
    assert worst[0] > 0.0  # float32 on the device: it is not the CPU path run twice
    gpu.close()
    cpu.close()


@pytest.mark.slow
def test_a_refused_chunk_ends_only_that_worlds_episode_and_nothing_of_it_moves() -> None:
    _warp_or_skip()
    vec = ReachVectorEnv(2, device="warp-cpu", reset_noise=0.0)
    vec.reset(seed=0)
    vec.step(np.zeros((2, 6), dtype=np.float32))
    adapter = vec.envs[1].adapter
    honest = adapter.filter.rows

    def jumping(poses: object) -> object:  # the setpoint steps 5 mm within one cycle: a valid pose, too fast
        rows = honest(poses)  # type: ignore[arg-type]
        position = rows.position.copy()
        position[5:, :, 0] += 0.005
        return replace(rows, position=position)

    adapter.filter.rows = jumping  # type: ignore[method-assign]
    before = [np.array(env.adapter.sim.data.qpos) for env in vec.envs]
    times = [env.adapter.time for env in vec.envs]
    _, _, terminated, _, info = vec.step(np.zeros((2, 6), dtype=np.float32))
    assert list(terminated) == [False, True]
    assert info["termination"][1] == "guard" and "position step" in info["termination_detail"][1]
    assert vec.envs[1].adapter.time == times[1] and np.array_equal(vec.envs[1].adapter.sim.data.qpos, before[1])
    assert vec.envs[0].adapter.time > times[0] and not np.array_equal(vec.envs[0].adapter.sim.data.qpos, before[0])
    vec.close()


@pytest.mark.slow
def test_a_world_failing_on_the_device_ends_its_episode_with_the_reason_and_stays_where_it_was() -> None:
    """The device checks after every step: a PID integral at its bound (bounds lowered below the settled
    integrals here) and a controller error beyond its divergence limit (limits scaled down) end the episodes with
    ``simulation_error`` naming the cause; the simulations keep the state before the failed step."""
    _warp_or_skip()
    vec = ReachVectorEnv(2, device="warp-cpu", reset_noise=0.0)
    vec.reset(seed=0)
    batch = vec._batch  # type: ignore[attr-defined]
    bound = batch._bound.numpy().copy()  # (on Warp's CPU device .numpy() is a view)
    batch._bound.assign(np.full_like(bound, 1e-12))
    times = [env.adapter.time for env in vec.envs]
    _, _, terminated, _, info = vec.step(np.zeros((2, 6), dtype=np.float32))
    assert list(terminated) == [True, True] and list(info["termination"]) == ["simulation_error"] * 2
    assert "PID integral reached its bound" in info["termination_detail"][0]
    assert [env.adapter.time for env in vec.envs] == times
    batch._bound.assign(bound)
    batch._scale.assign(batch._scale.numpy().copy() * 1e6)  # limits of a micrometre: the settled error exceeds them
    vec.step(np.zeros((2, 6), dtype=np.float32))  # the autoreset
    _, _, terminated, _, info = vec.step(np.zeros((2, 6), dtype=np.float32))
    assert list(terminated) == [True, True]
    assert "left its setpoint" in info["termination_detail"][1]
    vec.close()
