"""experiment accuracy: row metrics, orderings, a quick run's contract; the identification (slow)."""

from __future__ import annotations

import json
import math

import pytest

from magbot6d.experiments.accuracy import ORDERING_MARGIN, orderings, paper_row

pytest.importorskip("mujoco")


def test_paper_rows_and_orderings() -> None:
    assert paper_row("x") == {"mae": 0.44625, "std": 0.33566, "unit": "mm"}
    assert paper_row("tilt_cos_sin")["unit"] == "deg"
    rows = {k: paper_row(k) for k in ("x", "y", "alpha", "beta", "circle_sine_z", "helix")}
    result = orderings(rows)
    assert all(o["holds"] for o in result.values())
    assert result["y_worse_than_x"]["ratio"] == pytest.approx(0.73238 / 0.44625)
    tie = orderings({"x": {"mae": 1.0}, "y": {"mae": 1.0 * ORDERING_MARGIN * 0.99}})
    assert tie == {"y_worse_than_x": {"ratio": pytest.approx(0.99 * ORDERING_MARGIN), "holds": False}}


def test_quick_accuracy_run(tmp_path) -> None:
    from magbot6d.experiments.accuracy import run_accuracy

    metrics = run_accuracy(tmp_path, quick=True, progress=False)
    rows = metrics["rows"]
    assert set(rows) == {"x", "y", "alpha", "circle_sine_z", "helix", "tilt_cos_sin"}
    for row in rows.values():
        assert set(row) >= {"ideal", "hardware_like", "paper", "hardware_like_over_paper"}
        assert math.isfinite(row["hardware_like"]["mae"])
    # The ideal simulation is far better than hardware; the hardware-like profile is of the paper's size.
    assert rows["x"]["ideal"]["mae"] < 0.1 < rows["x"]["hardware_like"]["mae"]
    assert 0.3 < rows["alpha"]["hardware_like_over_paper"] < 3.0
    assert set(metrics["multi_axis_prediction"]) == {"circle_sine_z", "helix", "tilt_cos_sin"}
    assert metrics["orderings"]["hardware_like"]["y_worse_than_x"]["holds"]
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["rows"]["x"]["paper"]["mae"] == pytest.approx(0.44625)
    report = (tmp_path / "report.md").read_text()
    assert "Hardware-like" in report and "0.446" in report and "hardware_like_x.png" in report


@pytest.mark.slow
def test_identification_recovers_the_stored_profile() -> None:
    from magbot6d.experiments.accuracy import identify_profile
    from magbot6d.experiments.hardware_like import IDENTIFIED

    result = identify_profile(seed=0)
    for fitted, stored in zip(result.profile.parameters(), IDENTIFIED.parameters(), strict=True):
        assert fitted == pytest.approx(stored, rel=0.05)
    for axis in ("x", "y", "z", "gamma"):
        assert result.single_axis[axis]["ratio"] == pytest.approx(1.0, abs=0.1)
