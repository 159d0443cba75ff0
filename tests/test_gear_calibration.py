"""Gear-ratio fit: recovers known slopes, states its uncertainty honestly, rejects malformed files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from magbot6d.errors import ConfigError
from magbot6d.experiments.gear_calibration import (
    fit_calibration_file,
    fit_gear_ratio,
    read_calibration_csv,
    write_calibration_csv,
)


def test_exact_line_gives_exact_ratio_and_unit_r2() -> None:
    mover = np.arange(0.0, 131.0, 10.0)
    fit = fit_gear_ratio(mover, -0.119 * mover + 0.3, "alpha")
    assert fit.ratio == pytest.approx(0.119, abs=1e-12)
    assert fit.intercept_deg == pytest.approx(0.3, abs=1e-10)
    assert fit.r_squared == pytest.approx(1.0, abs=1e-12)
    assert not fit.sign_flipped


def test_confidence_interval_covers_truth_at_the_stated_rate() -> None:
    rng = np.random.default_rng(0)
    mover = np.arange(0.0, 131.0, 10.0)
    hits = 0
    trials = 400
    for _ in range(trials):
        tilt = -0.131 * mover + rng.normal(0.0, 0.2, mover.size)
        low, high = fit_gear_ratio(mover, tilt, "beta").ratio_ci95
        hits += low <= 0.131 <= high
    # A 95 % interval must cover the truth about 95 % of the time (binomial 3-sigma band for 400 trials).
    assert 0.95 - 0.033 <= hits / trials <= 0.95 + 0.033


def test_positive_slope_is_reported_not_hidden() -> None:
    mover = np.arange(0.0, 131.0, 10.0)
    fit = fit_gear_ratio(mover, 0.119 * mover, "alpha")
    assert fit.sign_flipped
    assert fit.ratio == pytest.approx(-0.119)


def test_csv_round_trip(tmp_path: Path) -> None:
    mover = np.arange(0.0, 131.0, 10.0)
    rows = [("alpha", m, -0.119 * m) for m in mover] + [("beta", m, -0.131 * m) for m in mover]
    path = write_calibration_csv(tmp_path / "imu.csv", rows)
    fits = fit_calibration_file(path)
    assert fits["alpha"].ratio == pytest.approx(0.119, abs=1e-6)
    assert fits["beta"].ratio == pytest.approx(0.131, abs=1e-6)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("axis,mover\nalpha,0\n", "missing column"),
        ("axis,mover_deg,tilt_deg\n", "no readings"),
        ("axis,mover_deg,tilt_deg\ngamma,0,0\n", "not one of"),
        ("axis,mover_deg,tilt_deg\nalpha,ten,0\n", "must be numbers"),
        ("axis,mover_deg,tilt_deg\nalpha,nan,0\n", "finite"),
    ],
)
def test_malformed_files_name_the_problem(tmp_path: Path, content: str, message: str) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(content)
    with pytest.raises(ConfigError, match=message):
        read_calibration_csv(path)


def test_too_few_or_degenerate_readings_raise() -> None:
    with pytest.raises(ConfigError, match="at least 3"):
        fit_gear_ratio([0.0, 10.0], [0.0, -1.0])
    with pytest.raises(ConfigError, match="same mover rotation"):
        fit_gear_ratio([10.0, 10.0, 10.0], [0.0, -1.0, 0.5])
