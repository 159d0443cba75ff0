"""``magbot6d cell plan|run|bench``: scenarios of many movers and MagBots, planned online and checked by the guard."""

from __future__ import annotations

import math
import re
from contextlib import closing
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, TypedDict

import typer

from magbot6d.commands.app import cell_app, err, out, user_errors
from magbot6d.errors import ConfigError
from magbot6d.files import json_text

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

    from magbot6d.cell import Cell, Plan
    from magbot6d.cell.backend import Backend
    from magbot6d.geometry import Plant
    from magbot6d.motion.guard import PlanCheck
    from magbot6d.planning.planner import CellPlanner

ScenarioArg = Annotated[Path, typer.Argument(help="Scenario file (TOML, mm and degrees; docs/cell.md).")]
OutOption = Annotated[Path, typer.Option("--out", help="Folder for plan.npz, plant.toml and the report.")]
JsonOption = Annotated[bool, typer.Option("--json", help="Print one JSON object with the figures on stdout.")]


class PlanTimes(TypedDict):
    """Planning time per task, ms (None without tasks)."""

    median: float | None
    p99: float | None


class PlanFiles(TypedDict):
    """Where the plan and its plant were written."""

    plan: str
    plant: str


class CellRun(TypedDict, total=False):
    """What ``cell run`` adds: the backend it ran on, its record, the largest following error (mm)."""

    backend: str
    record: str
    max_following_error_mm: float


class _Planned(TypedDict):
    """:func:`_summary`: what the planner and the guard found."""

    tasks: int
    tasks_done: int
    refused: list[dict[str, object]]
    collisions: int
    """1 when the plan's smallest clearance between two bodies is below the plant's (the guard would refuse)."""
    guard: dict[str, object]
    plan_time_ms: PlanTimes
    makespan_s: float
    rows: int
    period_s: float
    min_clearance_mm: float | None
    docking_stations_mm_deg: list[list[float]]
    task_outcomes: list[dict[str, object]]


class _Scenario(TypedDict):
    scenario: str


class CellSummary(_Scenario, _Planned, PlanFiles, CellRun):
    """What ``cell plan --json`` and ``cell run --json`` print (``metrics.json`` without ``task_outcomes``): the
    scenario, what was planned and checked, the files, and what a run adds (the keys in that order, as
    :func:`_cell_summary` builds them)."""


def _cell_summary(
    scenario: Path, planner: CellPlanner, plan: Plan, check: PlanCheck | None, files: PlanFiles
) -> CellSummary:
    """The summary in its key order: the scenario, what was planned and checked, the files (a run adds its own)."""
    head: _Scenario = {"scenario": str(scenario)}
    run: CellRun = {}
    return {**head, **_summary(planner, plan, check), **files, **run}


def _write_plan(folder: Path, plan: Plan, plant: Plant) -> PlanFiles:
    from magbot6d.config import save_plant
    from magbot6d.files import atomic_path

    folder.mkdir(parents=True, exist_ok=True)
    plan.save(folder / "plan.npz")
    with atomic_path(folder / "plant.toml") as tmp:
        save_plant(plant, tmp)
    return {"plan": str(folder / "plan.npz"), "plant": str(folder / "plant.toml")}


def plan_clearance(planner: CellPlanner) -> float:
    """The clearance two bodies must keep, m (less a nanometre of round-off)."""
    return float(planner.cell.plant.mover_clearance) - 1e-9


def _summary(planner: CellPlanner, plan: Plan, check: PlanCheck | None) -> _Planned:
    if check is None:  # plan_scenario checks with the guard unless told not to
        raise ValueError("the cell summary needs the guard's check of the plan")
    from magbot6d.planning.docking import docking_stations

    outcomes = planner.outcomes
    times = sorted(o.plan_ms for o in outcomes)
    return {
        "tasks": len(outcomes),
        "tasks_done": sum(o.done for o in outcomes),
        "refused": [o.to_json() for o in outcomes if not o.done],
        # the guard passed (a violation raises before anything is written); its smallest gap between two bodies
        "collisions": int(check.min_clearance is not None and check.min_clearance < plan_clearance(planner)),
        "guard": check.to_json(),
        "plan_time_ms": {
            "median": times[len(times) // 2] if times else None,
            "p99": times[min(len(times) - 1, math.ceil(0.99 * len(times)) - 1)] if times else None,
        },
        "makespan_s": plan.duration,
        "rows": len(plan),
        "period_s": plan.period,
        "min_clearance_mm": None if check.min_clearance is None else check.min_clearance * 1e3,
        "docking_stations_mm_deg": [[s.x * 1e3, s.y * 1e3, math.degrees(s.yaw)] for s in docking_stations(planner)],
        "task_outcomes": [o.to_json() for o in outcomes],
    }


@cell_app.command("plan")
@user_errors
def plan_command(scenario: ScenarioArg, out_dir: OutOption, as_json: JsonOption = False) -> None:
    """Plan a scenario's tasks online (in arrival order, from the state each finds) and write the one plan that
    passed the guard, with the plant it is for; refused tasks are listed with the reason."""
    from magbot6d.planning.scenario import load_scenario, plan_scenario

    sc = load_scenario(scenario)
    planner, plan, check = plan_scenario(sc)
    summary = _cell_summary(scenario, planner, plan, check, _write_plan(out_dir, plan, sc.cell.plant))
    if as_json:
        typer.echo(json_text(summary))
        return
    _print(summary)


def _print(summary: CellSummary) -> None:
    gap = summary["min_clearance_mm"]
    out.print(
        f"{summary['tasks_done']} of {summary['tasks']} tasks planned, makespan {summary['makespan_s']:.2f} s; "
        "the guard passed every sample"
        + ("" if gap is None else f" (smallest clearance between two bodies {gap:.1f} mm)")
    )
    for o in summary["refused"]:
        out.print(f"refused: {o['task']}: {o['reason']}")
    for x, y, yaw in summary["docking_stations_mm_deg"]:
        out.print(f"a MagBot is left at the docking station {x:g},{y:g},{yaw:g} (`magbot6d run --plan` --station)")
    out.print(f"plan {summary['plan']}, plant {summary['plant']}")


@cell_app.command("run")
@user_errors
def run_command(
    scenario: ScenarioArg,
    backend: Annotated[str, typer.Option("--backend", help="sim (simulated plant) or ads (TwinCAT machine).")] = "sim",
    plc: Annotated[str | None, typer.Option("--plc", help="AMS net id of the PLC (--backend ads).")] = None,
    ip: Annotated[str | None, typer.Option("--ip", help="PLC address, optionally ip:port (--backend ads).")] = None,
    out_dir: Annotated[Path | None, typer.Option("--out", help="Folder for plan.npz, plant.toml, record.npz.")] = None,
    seed: Annotated[int, typer.Option("--seed", help="Simulation seed.")] = 0,
    as_json: JsonOption = False,
) -> None:
    """Plan a scenario and run the plan on a backend through the one execution loop (the guard checks every
    sample, and the start against the machine, before anything moves)."""
    from magbot6d.experiments.runner import resolve_out_dir, write_json
    from magbot6d.motion.run import MACHINE_LOOKAHEAD, run_plan
    from magbot6d.planning.scenario import load_scenario, plan_scenario

    sc = load_scenario(scenario)
    planner, plan, check = plan_scenario(sc)
    cell = run_cell(planner, plan)
    folder = resolve_out_dir(out_dir, f"cell-{scenario.stem}")
    summary = _cell_summary(scenario, planner, plan, check, _write_plan(folder, plan, sc.cell.plant))
    with closing(_open(backend, cell, plan, plc, ip, seed, folder)) as machine:
        record = run_plan(plan, machine, cell, lookahead=MACHINE_LOOKAHEAD)
    record.save(folder / "record.npz")
    error = record.following_error()
    summary["backend"] = backend
    summary["record"] = str(folder / "record.npz")
    summary["max_following_error_mm"] = float(error.max()) * 1e3
    write_json(folder / "metrics.json", {k: v for k, v in summary.items() if k != "task_outcomes"})
    if as_json:
        typer.echo(json_text(summary))
        return
    _print(summary)
    out.print(f"ran on {backend}: largest following error {summary['max_following_error_mm']:.3f} mm")


class _OpenExtra(TypedDict, total=False):
    """What :func:`_open` passes to the backend factory beyond the plant: the whole cell (where the factory builds
    one, its movers where the plan starts them), or the one MagBot's start pose."""

    cell: Cell
    start_movers: np.ndarray
    start_pose: tuple[float, ...]


def run_cell(planner: CellPlanner, plan: Plan) -> Cell:
    """The cell a scenario's plan runs in: the plan's pairs (a MagBot picked up by other movers is a second pair,
    the plan's ``magbot_ids``) and the docking stations its MagBots are left at (the backend builds them)."""
    from magbot6d.planning.docking import docking_stations

    cell = planner.cell.with_magbots(plan.magbots, () if plan.magbot_ids is None else tuple(plan.ids.tolist()))
    return replace(cell, stations=cell.stations + docking_stations(planner))


def _open(backend: str, cell: Cell, plan: Plan, plc: str | None, ip: str | None, seed: int, folder: Path) -> Backend:
    """The backend for the plan's cell; one that drives fewer movers than the cell is refused first."""
    import inspect

    from magbot6d.backends.factory import open_backend
    from magbot6d.config import save_plant

    extra: _OpenExtra = {}
    accepted = inspect.signature(open_backend).parameters
    if "cell" in accepted:  # a factory that builds a whole cell's plant, its movers where the plan starts them
        extra["cell"] = cell
        if "start_movers" in accepted:
            extra["start_movers"] = plan.position[0]
    elif (cell.movers, cell.magbots) != (2, ((0, 1),)):
        raise ConfigError(
            f"--backend {backend} drives one MagBot on two movers; this cell has {cell.movers} movers and "
            f"{cell.magbot_count} MagBots. Plan it with `magbot6d cell plan` (the plan passed the guard) and run "
            "it on a backend that drives every mover of the cell"
        )
    else:
        from magbot6d.kinematics import Kinematics

        movers = plan.position[0][:, [0, 1, 5]]
        extra["start_pose"] = tuple(Kinematics(cell.plant.platform).forward(tuple(movers[0]), tuple(movers[1])))
    plant_path = folder / "plant.toml"
    if not plant_path.exists():
        save_plant(cell.plant, plant_path)
    return open_backend(
        backend, plant=cell.plant, plant_path=plant_path, cycle_period=plan.period, seed=seed, plc=plc, ip=ip, **extra
    )


def _tiles(text: str) -> tuple[int, int]:
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not match:
        raise ConfigError(f"--tiles must be COLUMNSxROWS such as 6x4, got {text!r}")
    return int(match.group(1)), int(match.group(2))


@cell_app.command("bench")
@user_errors
def bench_command(
    movers: Annotated[int, typer.Option("--movers", help="K, movers in the cell (MagBot movers included).")],
    magbots: Annotated[int, typer.Option("--magbots", help="M, MagBots (each rides on two of the movers).")],
    tiles: Annotated[str, typer.Option("--tiles", help="Tile layout COLUMNSxROWS, e.g. 6x4.")],
    tasks: Annotated[int, typer.Option("--tasks", help="T, random tasks in the online stream.")],
    seed: Annotated[int, typer.Option("--seed", help="Seed of the cell and the tasks.")] = 0,
    out_dir: OutOption = Path("cell-bench"),
    period_ms: Annotated[float, typer.Option("--period-ms", help="Plan sample period, ms.")] = 10.0,
    report: Annotated[bool, typer.Option("--report/--no-report", help="Write report.md and the figures.")] = True,
    as_json: JsonOption = False,
) -> None:
    """A random feasible cell and an online stream of random tasks, planned like `cell plan`, against the
    sequential planner on the same tasks; the guard on the final plan."""
    from magbot6d.planning.bench import run_stream
    from magbot6d.planning.report import write_cell_report

    columns, rows = _tiles(tiles)
    if tasks < 1:
        raise ConfigError(f"--tasks must be at least 1, got {tasks}")
    if not 0.1 <= period_ms <= 100.0:
        raise ConfigError(f"--period-ms must be within 0.1-100 ms, got {period_ms}")
    err.print(f"planning {tasks} tasks for {movers} movers ({magbots} MagBots) on {columns} x {rows} tiles ...")
    result = run_stream(movers, magbots, columns, rows, tasks, seed, period=period_ms / 1e3)
    measures = {**result.to_json(), **_write_plan(out_dir, result.plan, result.cell.plant)}
    if report:
        err.print("drawing the report ...")
        measures["report"] = str(write_cell_report(out_dir, f"cell bench: {result.cell.name}", result.plan,
                                                   result.cell, result.outcomes, measures))  # fmt: skip
    from magbot6d.files import atomic_path

    with atomic_path(out_dir / "bench.json") as tmp:
        tmp.write_text(json_text(measures, indent=1))
    if as_json:
        typer.echo(json_text(measures))
        return
    t = measures["plan_time_ms"]
    assert isinstance(t, dict)
    out.print(
        f"{measures['tasks_done']} of {measures['tasks']} tasks done, {measures['collisions']} collisions (guard), "
        f"planning median {t['median']:.1f} ms p99 {t['p99']:.1f} ms per task, "
        f"makespan {measures['makespan_s']:.1f} s, "
        f"{measures['throughput_vs_sequential']:.2f} x the sequential throughput, "
        f"{measures['makespan_vs_lower_bound']:.2f} x the lower bound (the longest task), "
        f"{measures['makespan_vs_busiest_agent']:.2f} x the busiest agent's tasks; {out_dir}"
    )
