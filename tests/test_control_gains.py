"""Controller gains: the published sets, the intent behind the derived gains, the reference PIDT1."""

from __future__ import annotations

import math

import pytest

from magbot6d import LAB_PLANT, ConfigError
from magbot6d.control import (
    PARAMETER_SETS,
    STANDARD_GRAVITY,
    AxisGains,
    PidT1,
    default_intent,
    design_axis,
    force_limits,
    mover_gains,
    mover_tilt_inertia,
    parameter_set,
)


def test_mover_tilt_inertia_is_spec_value() -> None:
    assert mover_tilt_inertia(LAB_PLANT.mover) == pytest.approx(0.0025, rel=0.03)


def test_default_set_on_bare_mover_is_19_hz_damping_09() -> None:
    intent = default_intent(LAB_PLANT.mover)
    assert intent.frequency_hz == pytest.approx(19.0, abs=0.5)
    assert intent.zeta == pytest.approx(0.9, abs=0.03)
    assert intent.tn_over_tv == pytest.approx(2.0)


def test_design_axis_reproduces_intent() -> None:
    intent = default_intent(LAB_PLANT.mover)
    gains = design_axis(1.805, intent, force_limit=50.0)
    omega = math.sqrt(gains.kp / 1.805)
    zeta = gains.kd / (2.0 * math.sqrt(gains.kp * 1.805))
    assert omega == pytest.approx(intent.omega)
    assert zeta == pytest.approx(intent.zeta)
    assert gains.tn == pytest.approx(intent.tn_over_tv * gains.tv)
    assert gains.kffa == 1.805


def test_parameter_sets_are_spec_table() -> None:
    assert [(s.kp, s.tn, s.tv, s.t1) for s in PARAMETER_SETS.values()] == [
        (35.0, 0.03, 0.015, 0.001),
        (25.0, 0.12, 0.04, 0.015),
        (22.0, 0.12, 0.06, 0.01),
    ]


@pytest.mark.parametrize("bad", [3, -1, "1", True, 1.0])
def test_unknown_parameter_set_raises(bad: object) -> None:
    with pytest.raises(ConfigError, match="parameter set"):
        parameter_set(bad)  # type: ignore[arg-type]


def test_lift_limit_follows_payload_capacity() -> None:
    limits = force_limits(LAB_PLANT)
    expected = (LAB_PLANT.mover.mass + 1.8) * STANDARD_GRAVITY
    assert limits["z"] == pytest.approx(expected)


def test_mover_gains_take_param_set_on_tilt_axes_only() -> None:
    gains = mover_gains(LAB_PLANT, 2, carried_mass=1.8, carried_yaw_inertia=0.006)
    assert gains.alpha.kp == 22.0 and gains.beta.tv == 0.06
    assert gains.x.t1 == 0.0 and gains.x.kffa == 1.8
    with pytest.raises(ConfigError):
        gains.axis("theta")


@pytest.mark.parametrize("field", ["kp", "tn"])
def test_axis_gains_reject_non_positive(field: str) -> None:
    values = {"kp": 1.0, "tn": 1.0, "tv": 0.0, "t1": 0.0}
    values[field] = float("nan")
    with pytest.raises(ConfigError):
        AxisGains(**values)


def test_reference_pid_matches_hand_computation_and_limits() -> None:
    gains = AxisGains(kp=10.0, tn=0.1, tv=0.01, t1=0.002, force_limit=6.0)
    pid = PidT1(gains, 0.001)
    assert pid.update(0.1) == pytest.approx(10.0 * (0.1 + 0.1 * 0.001 / 0.1))
    # A step of the error gives a filtered derivative kick Tv/(T1 + dt) * de.
    u = pid.update(0.2)
    d = 0.01 * (0.1 / 0.001) * 0.001 / (0.002 + 0.001)
    assert u == pytest.approx(10.0 * (0.2 + 0.3 * 0.001 / 0.1 + d))
    for _ in range(2000):
        u = pid.update(0.2)
    assert u == 6.0
