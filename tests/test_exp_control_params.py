"""experiment control-params: the metrics contract, the paper's finding, the report files; the same study on a
backend that can neither switch sets nor place a payload (a machine), in simulated time."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("mujoco")

from magbot6d.experiments import control_params


def test_control_params_reproduces_the_paper(tmp_path) -> None:
    """The command's one JSON object; the paper's finding (Sec. VII-C), already clear in 2 s: with 1 kg set 0
    oscillates and set 2 is stable."""
    from typer.testing import CliRunner

    from magbot6d.cli import app

    args = ["experiment", "control-params", "--out", str(tmp_path), "--json", "--duration", "2", "--no-progress"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    lines = [line for line in result.stdout.splitlines() if line.strip()]
    assert len(lines) == 1
    metrics = json.loads(lines[0])
    assert metrics["sets"]["0"]["platform_oscillates"] and not metrics["sets"]["2"]["platform_oscillates"]
    assert set(metrics["sets"]) == {"0", "1", "2"}
    for values in metrics["sets"].values():
        assert {"alpha_rms_deg", "torque_rms_nm", "dominant_hz"} <= set(values)
    s0, s2 = metrics["sets"]["0"], metrics["sets"]["2"]
    assert s0["alpha_rms_deg"] > 0.1 and s2["alpha_rms_deg"] < 0.01
    assert s0["torque_rms_nm"] > 20 * s2["torque_rms_nm"]
    assert 3.0 < s0["dominant_hz"] < 12.0
    assert metrics["reproduces_paper"] is True
    # the torque-only verdict next to the ground truth, on every run of the study
    agreement = metrics["agreement"]
    assert agreement["runs"] == 6 and agreement["agree"] >= 5 and agreement["fraction"] >= 5 / 6
    assert metrics["detector"]["training_runs"] and "learnt" in metrics["detector"]["threshold_source"]
    assert metrics["platform_alpha"] == "simulation truth"
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["reproduces_paper"] is True and set(saved["sets"]) == {"0", "1", "2"}
    report = (tmp_path / "report.md").read_text()
    assert "reproduces the paper" in report and "control_params.png" in report
    assert (tmp_path / "control_params.png").stat().st_size > 10_000
    assert set(metrics["records"]) == {"0", "1", "2", *metrics["extra"]}
    assert (tmp_path / "records" / "0.npz").is_file()


class MachineLike:
    """A simulation seen as a machine: the backend protocol only (no set switching, no payload placement), its
    records still carrying the platform's true pose."""

    def __init__(self, inner: object) -> None:
        self.inner = inner

    def __getattr__(self, name: str) -> object:
        if name in ("set_param_set", "place_payload", "remove_payload"):
            raise AttributeError(name)
        return getattr(self.inner, name)


def test_the_same_study_on_a_backend_without_the_capabilities(tmp_path) -> None:
    """The machine's protocol in simulated time: one hold with the configured set (0 and 1 kg, set up as an
    operator would), the torque-only verdict, and where the record knows the platform the ground truth beside it."""
    from magbot6d.cell.capabilities import ControlParameterSets, PayloadPlacement, missing

    inner = control_params.simulated_plant(seed=3)
    inner.set_param_set(0)  # type: ignore[attr-defined]  # configured in the driver
    inner.place_payload(1.0, (0.0, 0.0))  # type: ignore[attr-defined]  # glued on by a person
    backend = MachineLike(inner)
    assert missing(backend, ControlParameterSets, PayloadPlacement) == ["ControlParameterSets", "PayloadPlacement"]
    result = control_params.run_control_params(
        tmp_path,
        backend,
        duration=2.0,
        param_set=0,
        progress=False,
        backend_name="machine-like",  # type: ignore[arg-type]
    )
    data = result.to_json()
    assert set(data["sets"]) == {"0"} and data["extra"] == {} and data["reproduces_paper"] is None
    s = data["sets"]["0"]
    assert s["param_set"] == 0 and s["payload_kg"] is None  # stated, not switched; not placed by the study
    assert s["torque_detector_oscillating"] is True and s["platform_oscillates"] is True
    assert s["alpha_rms_deg"] > 0.1 and 3.0 < s["dominant_hz"] < 12.0
    assert data["agreement"] == {"runs": 1, "agree": 1, "fraction": 1.0}
    assert "default" in data["detector"]["threshold_source"] and data["detector"]["training_runs"] == []
    assert "the user states set 0" in data["param_set_note"]
    assert data["record"] == data["records"]["0"] and (tmp_path / "records" / "0.npz").is_file()
    inner.close()


def test_hold_run_rejects_bad_duration_and_a_missing_capability(tmp_path) -> None:
    from magbot6d.errors import ConfigError

    backend = control_params.simulated_plant()
    with pytest.raises(ConfigError, match="duration"):
        control_params.hold_run(backend, 1, 0.0, duration=0.0)
    with pytest.raises(ConfigError, match="needs ControlParameterSets"):
        control_params.hold_run(MachineLike(backend), 1, None, duration=1.0)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="param_set names the set configured on a machine"):
        control_params.run_control_params(tmp_path / "cp", backend, param_set=1)
    assert not (tmp_path / "cp").exists()
    backend.close()
