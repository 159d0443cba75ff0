"""The experiment commands: one JSON object on stdout, discovery for `experiment all`, backend errors."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from magbot6d.cli import app

runner = CliRunner()

pytest.importorskip("mujoco")


def test_gear_calibration_json(tmp_path) -> None:
    args = ["experiment", "gear-calibration", "--out", str(tmp_path), "--json", "--seed", "2"]
    args += ["--quick", "--dwell", "0.2"]  # 6 readings per axis, short dwells: the same study, faster
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert set(data["s_a"]) >= {"fit", "true"} and set(data["s_b"]) >= {"fit", "true"}
    assert data["s_a"]["fit"] == pytest.approx(data["s_a"]["true"], rel=0.01)


def test_backend_choice_errors(tmp_path) -> None:
    result = runner.invoke(app, ["experiment", "payload", "--out", str(tmp_path), "--backend", "ads"])
    assert result.exit_code == 2 and "a person must place the payload" in " ".join(result.output.split())
    result = runner.invoke(app, ["experiment", "payload", "--out", str(tmp_path), "--backend", "nope"])
    assert result.exit_code == 2 and "unknown backend" in result.output


def test_experiment_all_discovers_every_study() -> None:
    from magbot6d.commands.experiments import _studies

    studies = _studies()
    assert {"accuracy", "control-params", "payload", "gear-calibration"} <= set(studies)
    assert "all" not in studies


def test_experiment_all_runs_the_discovered_studies(tmp_path, monkeypatch) -> None:
    import subprocess

    from magbot6d.commands import experiments

    calls = []

    def fake_run(cmd, stdout, text, check):
        calls.append(cmd)
        name = cmd[cmd.index("experiment") + 1]
        if name == "payload":
            return subprocess.CompletedProcess(cmd, 1, stdout="")
        return subprocess.CompletedProcess(cmd, 0, stdout=json.dumps({"study": name}) + "\n")

    monkeypatch.setattr(experiments, "_studies", lambda: ["control-params", "payload"])
    monkeypatch.setattr(experiments.subprocess, "run", fake_run)
    result = runner.invoke(app, ["experiment", "all", "--out", str(tmp_path), "--json", "--seed", "3"])
    assert result.exit_code == 1  # one study failed
    summary = json.loads(result.stdout)
    assert summary["studies"]["control-params"] == {"study": "control-params"}
    assert summary["failed"] == ["payload"]
    assert all("--seed" in c and "3" in c and "--json" in c for c in calls)
    assert (tmp_path / "report.md").exists()
