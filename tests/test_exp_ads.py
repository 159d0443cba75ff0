"""The experiment commands on ``--backend ads``: accuracy and control-params end to end against the PLC emulator
(pyads' AdsTestServer on 127.0.0.1), the refusal of a study without a machine path, and ``experiment all``
(payload and gear-calibration on the machine: tests/test_exp_ads_payload_gear.py).

Every emulator is closed by the ``make_emulator`` fixture (tests/conftest.py); each also stops by itself after
``lifetime_s``.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pytest
from typer.testing import CliRunner

from magbot6d.cli import app

pytest.importorskip("pyads")

from magbot6d.backends.plc_emulator import PlcEmulator

runner = CliRunner()

MakeEmulator = Callable[..., PlcEmulator]


def machine(emulator: PlcEmulator) -> list[str]:
    return ["--backend", "ads", "--plc", emulator.net_id, "--ip", emulator.address]


def test_accuracy_quick_runs_on_the_emulator(make_emulator: MakeEmulator, tmp_path: Path) -> None:
    emulator = make_emulator(clock="reads")
    args = ["experiment", "accuracy", *machine(emulator), "--quick", "--json", "--no-progress", "--out", str(tmp_path)]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout.strip().splitlines()[-1])
    assert {"rows", "orderings", "plant", "seed", "quick", "runtime_s"} <= set(data)
    assert data["platform_source"] == "mover_fk" and data["backend"] == "ads"
    assert set(data["rows"]) == {"x", "circle_sine_z", "helix", "tilt_cos_sin"}
    for name, row in data["rows"].items():
        assert set(row) >= {"machine", "paper"} and "ideal" not in row and "hardware_like" not in row
        # the emulator echoes set as actual: FK of the movers gives back the set platform pose
        assert row["machine"]["mae"] < 1e-6, name
        assert Path(data["records"][name]).is_file()
        assert (tmp_path / name / "record.csv").is_file()
    report = (tmp_path / "report.md").read_text(encoding="utf-8")
    assert "mover_fk" in report and "analyze accuracy" in report
    assert json.loads((tmp_path / "metrics.json").read_text())["platform_source"] == "mover_fk"


def test_control_params_on_the_emulator_gives_a_verdict(make_emulator: MakeEmulator, tmp_path: Path) -> None:
    emulator = make_emulator(clock="reads", wrench=True)
    args = ["experiment", "control-params", *machine(emulator), "--set", "1", "--duration", "1.5"]
    result = runner.invoke(app, [*args, "--json", "--no-progress", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout.strip().splitlines()[-1])
    s = data["sets"]["1"]
    assert s["param_set"] == 1 and s["torque_rms_nm"] == pytest.approx(0.0, abs=1e-9)
    assert s["torque_detector_oscillating"] is False  # a constant torque does not ring
    assert data["platform_alpha"] is None and "motion capture" in data["platform_alpha_note"]
    assert s["alpha_rms_deg"] is None and s["platform_oscillates"] is None and data["agreement"] is None
    assert data["reproduces_paper"] is None and data["extra"] == {}  # the paper's runs need set switching
    assert "the user states set 1" in data["param_set_note"] and data["backend"] == "ads"
    assert Path(data["record"]).is_file() and (tmp_path / "report.md").is_file()


def test_control_params_without_wrenches_says_so(make_emulator: MakeEmulator, tmp_path: Path) -> None:
    emulator = make_emulator(clock="reads", wrench=False)
    result = runner.invoke(app, ["experiment", "control-params", *machine(emulator), "--out", str(tmp_path)])
    assert result.exit_code == 2
    assert "exposes no controller wrenches" in result.output


def test_a_study_without_a_machine_path_refuses_it_with_a_way_to_record() -> None:
    from magbot6d.errors import ConfigError
    from magbot6d.experiments.runner import ads_refusal, check_backend

    for study in ("payload", "gear-calibration", "accuracy"):
        assert ads_refusal(study) is None
    refusal = ads_refusal("some-sim-study")
    assert refusal is not None and "analyze accuracy" in refusal
    with pytest.raises(ConfigError, match="simulation only"):
        check_backend("ads", "some-sim-study")


def test_sim_refuses_plc_and_ip(tmp_path: Path) -> None:
    result = runner.invoke(app, ["experiment", "accuracy", "--plc", "5.1.2.3.1.1", "--out", str(tmp_path)])
    assert result.exit_code == 2 and "--backend ads" in result.output
    result = runner.invoke(app, ["experiment", "accuracy", "--backend", "ads", "--identify", "--out", str(tmp_path)])
    assert result.exit_code == 2 and "--identify" in result.output


def test_experiment_all_on_ads_passes_plc_and_skips_refusals(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import subprocess

    from magbot6d.commands import experiments

    calls: list[list[str]] = []

    def fake_run(cmd: list[str], stdout: object, text: bool, check: bool) -> subprocess.CompletedProcess[str]:
        calls.append(cmd)
        name = cmd[cmd.index("experiment") + 1]
        return subprocess.CompletedProcess(cmd, 0, stdout=json.dumps({"study": name}) + "\n")

    monkeypatch.setattr(experiments, "_studies", lambda: ["accuracy", "control-params", "payload", "gear-calibration"])
    monkeypatch.setattr(experiments.subprocess, "run", fake_run)
    args = ["experiment", "all", "--backend", "ads", "--plc", "5.1.2.3.1.1", "--ip", "10.0.0.2", "--json"]
    result = runner.invoke(app, [*args, "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert set(summary["studies"]) == {"accuracy", "control-params", "gear-calibration"} and summary["failed"] == []
    assert set(summary["skipped"]) == {"payload"}  # it waits for a person: skipped, not blocking
    assert "needs a person" in summary["skipped"]["payload"]
    assert len(calls) == 3
    for cmd in calls:
        assert cmd[cmd.index("--backend") + 1] == "ads"
        assert cmd[cmd.index("--plc") + 1] == "5.1.2.3.1.1" and cmd[cmd.index("--ip") + 1] == "10.0.0.2"
    assert "skipped" in (tmp_path / "report.md").read_text(encoding="utf-8")
