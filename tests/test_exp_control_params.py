"""experiment control-params: the metrics contract, the paper's finding, the report files."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("mujoco")

from magbot6d.experiments import control_params


def test_control_params_reproduces_the_paper(tmp_path) -> None:
    metrics = control_params.run_control_params(tmp_path, duration=2.0, progress=False)
    assert set(metrics["sets"]) == {"0", "1", "2"}
    for values in metrics["sets"].values():
        assert {"alpha_rms_deg", "torque_rms_nm", "dominant_hz"} <= set(values)
    s0, s2 = metrics["sets"]["0"], metrics["sets"]["2"]
    assert s0["alpha_rms_deg"] > 0.1 and s2["alpha_rms_deg"] < 0.01
    assert s0["torque_rms_nm"] > 20 * s2["torque_rms_nm"]
    assert 3.0 < s0["dominant_hz"] < 12.0
    assert metrics["reproduces_paper"] is True
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["reproduces_paper"] is True and set(saved["sets"]) == {"0", "1", "2"}
    report = (tmp_path / "report.md").read_text()
    assert "reproduces the paper" in report and "control_params.png" in report
    assert (tmp_path / "control_params.png").stat().st_size > 10_000


def test_hold_run_rejects_bad_duration() -> None:
    from magbot6d.errors import ConfigError

    with pytest.raises(ConfigError, match="duration"):
        control_params.hold_run(1, 0.0, duration=0.0)
