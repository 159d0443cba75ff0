"""The demo: metrics shape, report files, runtime."""

from __future__ import annotations

import time

import pytest

pytest.importorskip("mujoco")
pytest.importorskip("magbot6d.sim")

from magbot6d.experiments import demo
from magbot6d.experiments.tracking import TRACKING_AXES
from magbot6d.motion.motions import MULTI_AXIS_MOTIONS, multi_axis_motion


def _short(plant):  # type: ignore[no-untyped-def]
    return {name: multi_axis_motion(name, plant, turns=0.5) for name in MULTI_AXIS_MOTIONS}


def _still(plant=None):  # type: ignore[no-untyped-def]
    """Each motion's start held for 0.1 s: enough to see where the report goes."""
    from magbot6d.motion.trajectory import PlatformTrajectory

    return {
        name: PlatformTrajectory.dwell(traj.start_pose, 0.1, traj.period, name) for name, traj in _short(plant).items()
    }


def test_demo_default_out_dir_and_table(tmp_path, monkeypatch, capsys) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setattr(demo, "demo_trajectories", _still)
    monkeypatch.chdir(tmp_path)
    result = demo.run_demo(None, progress=True)
    out = tmp_path / result["out_dir"]
    assert out.parent.name == "runs" and (out / "report.md").exists()
    printed = capsys.readouterr().out
    assert "Paper, hardware" in printed and "Helix" in printed


@pytest.mark.slow
def test_full_demo_is_fast_and_accurate(tmp_path) -> None:  # type: ignore[no-untyped-def]
    started = time.perf_counter()
    result = demo.run_demo(tmp_path, progress=False, echo=False)
    assert time.perf_counter() - started < 180.0
    for name, metrics in result["motions"].items():
        for axis in TRACKING_AXES:
            assert metrics[axis]["mae"] <= 0.05, (name, axis, metrics[axis])
