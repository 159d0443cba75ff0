"""`magbot6d cell plan|run|bench` and scenario files: the contract's outputs, and clear errors for bad files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from magbot6d.cli import app
from magbot6d.errors import ConfigError
from magbot6d.planning.scenario import load_scenario, plan_scenario

runner = CliRunner()
EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "cells"

SMALL = """
name = "small"
period_ms = 10
[tiles]
columns = 5
rows = 3
[[mover]]
[[mover]]
[[mover]]
tile = [0, 0]
[[mover]]
x_mm = 1080
y_mm = 600
[[magbot]]
movers = [1, 2]
tile = [1, 1]
[[station]]
name = "a"
tile = [0, 2]
[[station]]
name = "b"
tile = [4, 0]
[[product]]
name = "P"
station = "a"
[[task]]
kind = "transport"
product = "P"
to = "b"
dwell_s = 0.2
[[task]]
at_s = 0.3
kind = "move_magbot"
magbot = 1
tile = [2, 0]
[[task]]
at_s = 0.4
kind = "transport"
product = "P"
to = "a"
"""


_MOVE = 'kind = "move_magbot"\nmagbot = 1\ntile = [2, 0]'


def _write(tmp_path: Path, text: str, name: str = "cell.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_cell_plan_writes_a_plan_that_passes_check(tmp_path: Path) -> None:
    scenario = _write(tmp_path, SMALL)
    result = runner.invoke(app, ["cell", "plan", str(scenario), "--out", str(tmp_path / "out"), "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["tasks"] == summary["tasks_done"] == 3 and summary["collisions"] == 0
    assert (tmp_path / "out" / "plan.npz").is_file() and (tmp_path / "out" / "plant.toml").is_file()
    check = runner.invoke(
        app, ["check", str(tmp_path / "out" / "plan.npz"), "--plant", str(tmp_path / "out" / "plant.toml"), "--json"]
    )
    assert check.exit_code == 0, check.output
    assert json.loads(check.stdout)["movers"] == 4


def test_the_product_goes_where_its_transports_take_it(tmp_path: Path) -> None:
    sc = load_scenario(_write(tmp_path, SMALL))
    planner, _, _ = plan_scenario(sc)
    carriers = [o.agent for o in planner.outcomes if o.task.describe().startswith("transport")]
    assert len(carriers) == 2 and all(carriers)
    last = planner.outcomes[-1]
    assert last.task.describe() == "transport P from tile [4, 0] to [0, 2]"


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (("columns = 5", "colums = 5"), "unknown key 'colums'"),
        (("tile = [0, 0]", "tile = [9, 0]"), "tile [9, 0] is not on the 5 x 3 tiles"),
        (("x_mm = 1080", "x_mm = 1000"), "is not a tile centre"),
        (('to = "b"', 'to = "nowhere"'), "station 'nowhere' is not a [[station]]"),
        (('kind = "move_magbot"', 'kind = "fly"'), "kind must be one of"),
        (("movers = [1, 2]", "movers = [1, 7]"), "movers must be a whole number from 1 to 4"),
        (("[[mover]]\n[[mover]]\n[[mover]]", "[[mover]]\ntile = [3, 2]\n[[mover]]\n[[mover]]"), "carries a MagBot"),
        ((_MOVE, 'kind = "platform"\nmagbot = 1\nmotion = "tilt_cos_sin"'), "tilt_cos_sin is not planned in a cell"),
        ((_MOVE, 'kind = "pick_up"\nmagbot = 1\nmovers = [3, 3]'), "movers must be two different movers"),
        ((_MOVE, 'kind = "pick_up"\nmagbot = 1\nmovers = [3]'), "movers must be two mover numbers"),
    ],
)
def test_bad_scenario_files_get_clear_errors(tmp_path: Path, edit: tuple[str, str], message: str) -> None:
    path = _write(tmp_path, SMALL.replace(*edit, 1))
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
        load_scenario(path)
    result = runner.invoke(app, ["cell", "plan", str(path), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2 and "error:" in result.output and "Traceback" not in result.output


def test_cell_bench_prints_the_contract_keys(tmp_path: Path) -> None:
    args = ["cell", "bench", "--movers", "5", "--magbots", "1", "--tiles", "4x3", "--tasks", "8", "--seed", "2"]
    result = runner.invoke(app, [*args, "--out", str(tmp_path / "b"), "--no-report", "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    for key in (
        "tasks",
        "tasks_done",
        "collisions",
        "makespan_s",
        "throughput_vs_sequential",
        "makespan_vs_lower_bound",
        "makespan_vs_busiest_agent",
    ):
        assert key in data
    assert set(data["plan_time_ms"]) >= {"median", "p99"}
    assert data["tasks"] == 8 and data["collisions"] == 0
    assert (tmp_path / "b" / "plan.npz").is_file() and (tmp_path / "b" / "plant.toml").is_file()
    bad = runner.invoke(app, [*args[:-4], "--tiles", "4by3", "--tasks", "3", "--out", str(tmp_path / "c")])
    assert bad.exit_code == 2 and "--tiles must be COLUMNSxROWS" in bad.output


@pytest.mark.slow
def test_cell_run_drives_every_mover_of_a_cell_in_simulation(tmp_path: Path) -> None:
    text = SMALL.replace("period_ms = 10", "period_ms = 1").split("[[task]]")[0]
    text += (
        '[[task]]\nkind = "move"\nmover = 3\ntile = [4, 0]\n[[task]]\nkind = "move_magbot"\nmagbot = 1\ntile = [2, 0]\n'
    )
    result = runner.invoke(app, ["cell", "run", str(_write(tmp_path, text)), "--out", str(tmp_path / "r"), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["tasks_done"] == data["tasks"] == 2 and data["max_following_error_mm"] < 1.0


def test_the_examples_plan() -> None:
    for path in sorted(EXAMPLES.glob("*.toml")):
        _, _, check = plan_scenario(load_scenario(path))
        assert check is not None, path


@pytest.mark.slow
def test_cell_run_on_the_simulated_lab(tmp_path: Path) -> None:
    result = runner.invoke(app, ["cell", "run", str(EXAMPLES / "lab.toml"), "--out", str(tmp_path / "r"), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["tasks_done"] == data["tasks"] and data["max_following_error_mm"] < 1.0
