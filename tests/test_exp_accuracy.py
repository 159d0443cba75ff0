"""experiment accuracy: row metrics, orderings, a quick run's contract; the identification (slow)."""

from __future__ import annotations

import json
import math

import pytest

from magbot6d.errors import ConfigError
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


@pytest.mark.slow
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


def test_accuracy_rows_on_both_simulated_arms(tmp_path) -> None:
    """Three rows of the quick protocol: the same study code as on a machine, with the simulation's two arms."""
    from magbot6d.cell.record import Record
    from magbot6d.experiments.accuracy import run_accuracy

    metrics = run_accuracy(tmp_path, quick=True, progress=False, rows=("x", "y", "helix"))
    rows = metrics["rows"]
    assert set(rows) == {"x", "y", "helix"}
    assert rows["x"]["ideal"]["mae"] < 0.1 < rows["x"]["hardware_like"]["mae"]
    assert "ideal_over_paper" not in rows["x"] and rows["x"]["hardware_like_over_paper"] > 0.2
    assert metrics["orderings"]["hardware_like"]["y_worse_than_x"]["holds"]
    assert set(metrics["multi_axis_prediction"]) == {"helix"}
    assert metrics["platform_source"] == "simulation" and metrics["backend"] == "sim"
    assert set(metrics["arms"]) == {"ideal", "hardware_like"}
    # every row's cell files: the executed plan and its record, reloadable, as long as the row
    assert set(metrics["records"]) == {f"{arm}/{row}" for arm in ("ideal", "hardware_like") for row in rows}
    record = Record.load(metrics["records"]["hardware_like/helix"])
    assert (tmp_path / "hardware_like" / "helix" / "plan.npz").is_file()
    assert record.actual_position.shape[1:] == (2, 6) and len(record) > 1000
    report = (tmp_path / "report.md").read_text()
    assert "Hardware-like sim" in report and "hardware_like_helix.png" in report and "record.npz" in report
    with pytest.raises(ConfigError, match="no accuracy row beta"):
        run_accuracy(tmp_path / "bad", quick=True, progress=False, rows=("beta",))


def test_a_machine_arm_on_a_simulation_gives_the_fresh_simulations_figure() -> None:
    """The machine arm (rows in sequence, each reached by a guarded transfer) on a simulation backend gives the
    simulated arm's figure for a row that starts where the simulation stands: the two paths run one loop."""
    from magbot6d.backends.factory import open_backend
    from magbot6d.experiments.accuracy import evaluate, quick_protocol
    from magbot6d.experiments.accuracy_arms import machine_arm, simulated_arm
    from magbot6d.experiments.hardware_like import HardwareLikeProfile

    protocol = quick_protocol(real_time=True).only(("x",))
    fresh = evaluate(protocol, simulated_arm("ideal", HardwareLikeProfile()))["x"]
    start = tuple(protocol.single["x"].start_pose)
    backend = open_backend("sim", start_pose=start, wrench_feedforward=False)
    try:
        machine = evaluate(protocol, machine_arm(backend, "sim"))["x"]
    finally:
        backend.close()
    assert machine["mae"] == pytest.approx(fresh["mae"], rel=1e-6, abs=1e-9)


@pytest.mark.slow
def test_identification_recovers_the_stored_profile() -> None:
    from magbot6d.experiments.accuracy import identify_profile
    from magbot6d.experiments.hardware_like import IDENTIFIED

    result = identify_profile(seed=0)
    for fitted, stored in zip(result.profile.parameters(), IDENTIFIED.parameters(), strict=True):
        assert fitted == pytest.approx(stored, rel=0.05)
    for axis in ("x", "y", "z", "gamma"):
        assert result.single_axis[axis]["ratio"] == pytest.approx(1.0, abs=0.1)


def test_simulated_rows_on_workers_give_the_records_of_this_process() -> None:
    """Each simulated row is an independent task: on two worker processes the records are those of a run here,
    sample for sample, in the same order (issue: the results are the same whatever the number of workers)."""
    import numpy as np

    from magbot6d.experiments.accuracy import quick_protocol
    from magbot6d.experiments.accuracy_arms import run_arms, simulated_arms
    from magbot6d.experiments.parallel import Execution

    arms = simulated_arms()
    rows = quick_protocol().only(("x",)).all()
    here = run_arms(arms, rows)
    seen: list[int] = []
    there = run_arms(arms, rows, execution=Execution(workers=2), done=lambda n, total: seen.append(n))
    assert list(there) == ["ideal", "hardware_like"] and seen[-1] == 2
    for label in here:
        a, b = here[label]["x"], there[label]["x"]
        assert len(a) > 100 and np.array_equal(a.time, b.time)
        assert np.array_equal(a.platform_measured, b.platform_measured)
        assert np.array_equal(a.mover_actual, b.mover_actual)
    # the two arms differ (the hardware-like one has lag and noise): the comparison is not of one record twice
    assert not np.allclose(here["ideal"]["x"].platform_measured, here["hardware_like"]["x"].platform_measured)
