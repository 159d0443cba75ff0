"""The magbot6d command: JSON keys and units, exit codes, messages on stderr, no tracebacks."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from magbot6d import __version__, forward_kinematics, inverse_kinematics
from magbot6d.cli import app

runner = CliRunner()


def run(*args: str) -> tuple[int, str, str]:
    result = runner.invoke(app, list(args))
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    return result.exit_code, result.stdout, result.stderr


def test_ik_json_in_mm_and_deg() -> None:
    code, out, err = run("ik", "480", "360", "205", "0", "0", "0", "--json")
    assert code == 0 and err == ""
    data = json.loads(out)
    assert set(data) == {"mover1", "mover2"}
    assert set(data["mover1"]) == {"x", "y", "gamma"}
    m1, m2 = inverse_kinematics((0.48, 0.36, 0.205, 0.0, 0.0, 0.0))
    assert data["mover1"]["x"] == pytest.approx(m1.x * 1e3)
    assert data["mover2"]["x"] == pytest.approx(m2.x * 1e3)
    assert data["mover2"]["x"] - data["mover1"]["x"] == pytest.approx(454.2, abs=0.05)


def test_ik_negative_numbers_are_arguments() -> None:
    code, out, _ = run("ik", "480", "360", "205", "-10", "0", "0", "--json")
    assert code == 0
    data = json.loads(out)
    assert data["mover1"]["gamma"] == pytest.approx(10 / 0.119)
    code, out, _ = run("ik", "--json", "480", "360", "205", "-1.5e0", "-0.5", "-20")
    assert code == 0 and json.loads(out)["mover2"]["gamma"] == pytest.approx(-20 + 0.5 / 0.131)


def test_ik_human_output_is_a_table_with_units() -> None:
    code, out, _ = run("ik", "480", "360", "205", "0", "0", "0")
    assert code == 0
    assert "x [mm]" in out and "gamma [deg]" in out and "mover1" in out and "252.877" in out
    assert "454.247 mm" in out


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("ik", "480", "360", "300", "0", "0", "0"), "platform z = 300.000 mm is above the maximum 280.000 mm"),
        (("ik", "480", "360", "250", "15", "0", "0"), "platform alpha"),
        (("ik", "480", "360", "250", "0", "0", "nan"), "platform gamma is nan"),
        (("ik", "480", "360", "205", "-10", "0", "0", "--plant", "lab"), "mover1 yaw"),
        (("ik", "100", "360", "205", "0", "0", "0", "--plant", "lab"), "mover1 tile bounds"),
        (("fk", "0", "0", "0", "100", "0", "0"), "mover distance"),
        (("fk", "252.9", "360", "0", "707.1", "360", "0", "--z-mover", "9", "--plant", "lab"), "flight height"),
        (("ik", "480", "360", "205", "0", "0", "0", "--plant", "nowhere"), "no plant file 'nowhere'"),
    ],
)
def test_out_of_workspace_exits_2_with_the_message_on_stderr(args: tuple[str, ...], needle: str) -> None:
    code, out, err = run(*args)
    assert code == 2
    assert needle in err and "Traceback" not in err + out
    assert out == ""


def test_ik_with_a_plant_file(tmp_path: Path) -> None:
    path = tmp_path / "small.toml"
    path.write_text("[tiles]\ncolumns = 2\nrows = 1\n")
    code, _, err = run("ik", "240", "120", "205", "0", "0", "0", "--plant", str(path))
    assert code == 2 and "tile bounds" in err
    code, out, _ = run("ik", "240", "120", "280", "0", "0", "0", "--plant", str(path), "--json")
    assert code == 0, out
    bad = tmp_path / "bad.toml"
    bad.write_text("[tiles]\ncolumn = 2\n")
    code, _, err = run("ik", "240", "120", "280", "0", "0", "0", "--plant", str(bad))
    assert code == 2 and "did you mean columns" in err and str(bad) in err


def test_fk_json_and_round_trip() -> None:
    m1, m2 = inverse_kinematics((0.48, 0.36, 0.25, math.radians(3), math.radians(-4), math.radians(30)))
    args = [f"{v:.12f}" for v in (m1.x * 1e3, m1.y * 1e3, math.degrees(m1.gamma), m2.x * 1e3, m2.y * 1e3)]
    args.append(f"{math.degrees(m2.gamma):.12f}")
    code, out, err = run("fk", *args, "--json")
    assert code == 0 and err == ""
    data = json.loads(out)
    assert list(data) == ["x", "y", "z", "alpha", "beta", "gamma"]
    assert [data[k] for k in data] == pytest.approx([480, 360, 250, 3, -4, 30], abs=1e-6)


def test_fk_z_mover_and_plant() -> None:
    args = ("fk", "252.8766735640", "360", "0", "707.1233264360", "360", "0")
    code, out, _ = run(*args, "--z-mover", "3", "--json")
    assert code == 0
    expected = forward_kinematics((0.2528766735640, 0.36, 0.0), (0.7071233264360, 0.36, 0.0), flight_height=0.003)
    assert json.loads(out)["z"] == pytest.approx(expected.z * 1e3)
    code, out, _ = run(*args, "--plant", "lab")
    assert code == 0 and "z [mm]" in out and "plant 'lab'" in out


def test_workspace_command_writes_a_png(tmp_path: Path) -> None:
    target = tmp_path / "ws.png"
    code, out, err = run("workspace", "--out", str(target), "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["plot"] == str(target) and target.stat().st_size > 10_000
    assert data["mover_distance_max_mm"] == pytest.approx(454.2, abs=0.05)
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, out, _ = run("workspace", "--out", str(tmp_path / "b.png"), "--plant", "lab")
    assert code == 0 and "plot written to" in out


def test_demo_json_has_the_issue_keys(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("mujoco")
    from magbot6d.experiments import demo as demo_module
    from magbot6d.motion.motions import MULTI_AXIS_MOTIONS, multi_axis_motion

    # Half-length motions keep the test short; the full demo runs in `make demo`.
    monkeypatch.setattr(
        demo_module,
        "demo_trajectories",
        lambda plant: {name: multi_axis_motion(name, plant, turns=0.5) for name in MULTI_AXIS_MOTIONS},
    )
    code, out, err = run("demo", "--out", str(tmp_path), "--json")
    assert code == 0, err
    data = json.loads(out)
    assert set(data["motions"]) == {"circle_sine_z", "helix", "tilt_cos_sin"}
    for axes in data["motions"].values():
        for axis in ("x_mm", "y_mm", "z_mm", "alpha_deg", "beta_deg", "gamma_deg"):
            # The ideal plant (no play, wrench feed-forward on) tracks within the 0.05 mm / 0.05 deg target of
            # docs/motion.md; losing the feed-forward costs 0.5 mm on the helix, so this bound catches it.
            assert axes[axis]["mae"] <= 0.05 and axes[axis]["std"] <= 0.05, (axis, axes[axis])
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["motions"] == data["motions"]
    for name in MULTI_AXIS_MOTIONS:
        assert (tmp_path / f"{name}.png").stat().st_size > 10_000
        assert (tmp_path / f"{name}.npz").exists()
    report = (tmp_path / "report.md").read_text()
    assert "0.64346" in report and "Helix" in report and "![helix](helix.png)" in report


def test_run_streams_a_motion_and_records_it(tmp_path: Path) -> None:
    pytest.importorskip("mujoco")
    code, out, err = run("run", "helix", "--out", str(tmp_path), "--json")  # the shortest motion (4 s)
    assert code == 0, err
    data = json.loads(out)
    assert data["motion"] == "helix" and data["backend"] == "sim"
    assert data["errors"]["position_norm_mm"]["mae"] < 0.05
    # One row per 1 ms cycle from t = 0 to the end of the motion, both ends included (after comment and header).
    rows = [line for line in (tmp_path / "record.csv").read_text().splitlines() if not line.startswith("#")][1:]
    last = float(rows[-1].split(",")[0])
    assert len(rows) == round(last / 0.001) + 1 and last == pytest.approx(data["duration_s"], abs=0.01)
    # the same run as the plan and record files (docs/files.md): what was planned is what ran, row for row
    from magbot6d.cell import Plan, Record

    plan, record = Plan.load(tmp_path / "plan.npz"), Record.load(tmp_path / "record.npz")
    assert len(record) == len(plan) == len(rows) and plan.mover_count == 2
    assert np.abs(record.plan.position - plan.position).max() < 1e-12
    assert record.metadata["backend"] == "SimBackend" and record.platform_actual is not None


def test_run_rejects_unknown_motion_and_sim_with_plc(tmp_path: Path) -> None:
    code, _, err = run("run", "zigzag", "--out", str(tmp_path))
    assert code == 2 and "unknown motion" in err
    code, _, err = run("run", "helix", "--plc", "5.1.2.3.1.1", "--out", str(tmp_path))
    assert code == 2 and "--backend ads" in err


def test_doctor_gives_up_quickly_when_nothing_answers() -> None:
    pytest.importorskip("pyads")
    code, out, _ = run("doctor", "--backend", "ads", "--plc", "127.0.0.1.1.1", "--ip", "127.0.0.1:1", "--json")
    assert code == 1
    assert json.loads(out)["ok"] is False


def test_version_and_help() -> None:
    code, out, _ = run("--version")
    assert code == 0 and __version__ in out
    code, out, _ = run("--help")
    assert code == 0 and "ik" in out and "fk" in out and "workspace" in out


def test_the_installed_entry_point_prints_no_traceback() -> None:
    code = "from magbot6d.cli import main; main()"
    result = subprocess.run(
        [sys.executable, "-c", code, "ik", "480", "360", "205", "-10", "0", "0", "--plant", "lab"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert "mover1 yaw" in result.stderr and "Traceback" not in result.stderr
    result = subprocess.run(
        [sys.executable, "-c", code, "ik", "480", "360", "205", "-10", "0", "0", "--json"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 0 and set(json.loads(result.stdout)) == {"mover1", "mover2"}


def test_example_01_runs() -> None:
    example = Path(__file__).resolve().parents[1] / "examples" / "01_inverse_kinematics.py"
    result = subprocess.run([sys.executable, str(example)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert "252.877 mm" in result.stdout and "-117.6 deg" in result.stdout


def test_notes_on_an_error_reach_stderr(capsys: pytest.CaptureFixture[str]) -> None:
    """A note added to a user error (e.g. a failed clean-up after it) is printed after the message."""
    import typer

    from magbot6d.cli import user_errors
    from magbot6d.errors import ConfigError

    @user_errors
    def failing() -> None:
        error = ConfigError("the IMU went stale")
        error.add_note("levelling the movers afterwards failed too: watchdog")
        raise error

    with pytest.raises(typer.Exit) as exit_info:
        failing()
    assert exit_info.value.exit_code == 2
    text = " ".join(capsys.readouterr().err.split())
    assert "error: the IMU went stale" in text and "note: levelling the movers afterwards failed too" in text
