"""Hardware-like profile: validation, the play hinges in the scene, lag and noise in the backend."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("mujoco")

from magbot6d.errors import ConfigError
from magbot6d.experiments.hardware_like import (
    FIT_PARAMETERS,
    IDENTIFIED,
    HardwareLikeProfile,
    hardware_like_simulation,
    run_hardware_like,
)
from magbot6d.experiments.tracking import record_errors
from magbot6d.motion.motions import single_axis_sweep
from magbot6d.motion.trajectory import PlatformTrajectory


def test_profile_validation_and_parameters() -> None:
    with pytest.raises(ConfigError, match="mover_lag"):
        HardwareLikeProfile(mover_lag=-1.0)
    with pytest.raises(ConfigError, match="alpha_belts"):
        HardwareLikeProfile(alpha_belts=0)
    with pytest.raises(ConfigError, match="implausible"):
        HardwareLikeProfile(mover_lag=0.2)
    p = HardwareLikeProfile().with_parameters([1e-3, 2e-4, 3e-4, 0.01])
    assert p.parameters() == (1e-3, 2e-4, 3e-4, 0.01)
    assert len(FIT_PARAMETERS) == 4
    assert p.alpha_play == pytest.approx(2 * p.beta_play)  # two belts against one
    assert HardwareLikeProfile().is_ideal and not IDENTIFIED.is_ideal
    assert IDENTIFIED.to_dict()["readable"]["alpha_play_deg"] == pytest.approx(2 * math.degrees(IDENTIFIED.belt_play))


def test_play_hinges_are_dead_bands_in_the_scene() -> None:
    import mujoco

    profile = HardwareLikeProfile(belt_play=math.radians(1.0))
    sim = hardware_like_simulation(profile)
    m = sim.model
    for name, width in (("alpha_play", 2.0), ("beta_play", 1.0)):
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"magbot0/{name}")
        assert j >= 0
        assert m.jnt_limited[j]
        assert np.degrees(m.jnt_range[j]) == pytest.approx([-0.5 * width, 0.5 * width])
    ideal = hardware_like_simulation(HardwareLikeProfile())
    assert mujoco.mj_name2id(ideal.model, mujoco.mjtObj.mjOBJ_JOINT, "magbot0/alpha_play") < 0


def test_lag_shows_as_speed_times_delay_and_setpoints_stay_the_plcs() -> None:
    traj = single_axis_sweep("x", count=1, repeats=1)
    ideal = run_hardware_like(traj, HardwareLikeProfile())
    lagged = run_hardware_like(traj, HardwareLikeProfile(mover_lag=2e-3))
    e_ideal = record_errors(ideal, "sweep *")["x_mm"]["mae"]
    e_lag = record_errors(lagged, "sweep *")["x_mm"]["mae"]
    assert e_ideal < 0.05
    # Platform speed along x equals the mover speed (<= 0.5 m/s): 2 ms of lag is at most 1 mm.
    assert 0.3 < e_lag < 1.0
    assert np.abs(lagged.platform_from_movers[:, 0] - ideal.platform_from_movers[:, 0]).max() <= 0.5 * 2e-3 + 1e-4
    # The recorded mover setpoints are the PLC's, not the delayed ones.
    assert np.allclose(lagged.mover_set, ideal.mover_set)


def test_noise_is_seeded_and_moves_the_platform() -> None:
    traj = PlatformTrajectory.dwell((0.48, 0.36, 0.24, 0.0, 0.0, 0.0), 0.6, 0.001, "hold")
    profile = HardwareLikeProfile(mover_noise=1e-4, mover_z_noise=2e-4)
    a = run_hardware_like(traj, profile, seed=3)
    b = run_hardware_like(traj, profile, seed=3)
    c = run_hardware_like(traj, profile, seed=4)
    assert np.array_equal(a.platform_measured, b.platform_measured)
    assert not np.array_equal(a.platform_measured, c.platform_measured)
    errors = record_errors(a)
    assert 0.02 < errors["z_mm"]["mae"] < 0.4
    assert 0.01 < errors["x_mm"]["mae"] < 0.3


def test_alpha_play_delays_the_response_more_than_beta() -> None:
    profile = HardwareLikeProfile(belt_play=math.radians(0.8))
    margin = math.radians(11.0)  # +-3 deg sweeps: the play does not need the full range
    results = {}
    for axis in ("alpha", "beta"):
        traj = single_axis_sweep(axis, count=1, repeats=1, margin=margin)
        results[axis] = record_errors(run_hardware_like(traj, profile), "sweep *")[f"{axis}_deg"]["mae"]
    assert results["alpha"] > 1.5 * results["beta"]
    assert 0.1 < results["beta"] < 0.8
