"""``magbot6d run``, ``magbot6d doctor`` and ``magbot6d render``: motions on a backend, machine checks, pictures."""

from __future__ import annotations

import math
from contextlib import closing
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, NotRequired, TypedDict, final

import typer

from magbot6d.commands.app import app, err, out, user_errors
from magbot6d.errors import ConfigError
from magbot6d.files import json_text

if TYPE_CHECKING:  # pragma: no cover
    from rich.progress import Progress

    from magbot6d.cell import Plan
    from magbot6d.cell.backend import Backend
    from magbot6d.cell.station import Station
    from magbot6d.experiments.tracking import ErrorStats
    from magbot6d.geometry import Plant
    from magbot6d.motion.run import ProgressCallback
    from magbot6d.motion.trajectory import PlatformTrajectory

MOTIONS = (
    "circle_sine_z",
    "helix",
    "tilt_cos_sin",
    "sweep_x",
    "sweep_y",
    "sweep_z",
    "sweep_alpha",
    "sweep_beta",
    "sweep_gamma",
)
"""Motions ``magbot6d run`` knows by name: the paper's three multi-axis motions and its single-axis sweeps."""

BackendName = Annotated[str, typer.Option("--backend", help="sim (simulated plant) or ads (real TwinCAT machine).")]
PlcOption = Annotated[str | None, typer.Option("--plc", help="AMS net id of the PLC (--backend ads).")]
IpOption = Annotated[str | None, typer.Option("--ip", help="PLC address, optionally ip:port (--backend ads).")]
PlantOption = Annotated[str | None, typer.Option("--plant", help="Plant TOML file, or 'lab' (default).")]
JsonOption = Annotated[bool, typer.Option("--json", help="Print one JSON object with the figures on stdout.")]


@final
class MotionRunMetrics(TypedDict):
    """What ``run MOTION --json`` prints (``metrics.json``): the motion's timing, its accuracy, its files."""

    motion: str
    backend: str
    duration_s: float
    approach_s: float
    """The guarded approach from where the machine stood, s (0: it stood at the start)."""
    errors: NotRequired[dict[str, ErrorStats]]
    """Where the backend measures the platform: set versus measured platform pose (mm, deg)."""
    mover_fk_errors: NotRequired[dict[str, ErrorStats]]
    """Elsewhere: set versus the platform from the measured movers' forward kinematics (mm, deg)."""
    plan: str
    record: str
    record_npz: str


@final
class PlanRunMetrics(TypedDict):
    """What ``run --plan PLAN.npz --json`` prints (``metrics.json``)."""

    plan: str
    backend: str
    rows: int
    duration_s: float
    approach_s: float
    max_following_error_mm: float
    record: str


def build_motion(name: str, plant: Plant) -> PlatformTrajectory:
    """The platform trajectory called ``name`` (see :data:`MOTIONS`) for ``plant``."""
    from magbot6d.motion.motions import multi_axis_motion, single_axis_sweep

    if name not in MOTIONS:
        raise ConfigError(f"unknown motion {name!r}; choose one of {', '.join(MOTIONS)}")
    if name.startswith("sweep_"):
        return single_axis_sweep(name.removeprefix("sweep_"), plant)
    return multi_axis_motion(name, plant)


@app.command("run")
@user_errors
def run_command(
    motion: Annotated[str | None, typer.Argument(help=f"One of: {', '.join(MOTIONS)} (or give --plan).")] = None,
    plan_file: Annotated[
        Path | None, typer.Option("--plan", help="Run this plan file (.npz, see docs/files.md) instead of a motion.")
    ] = None,
    backend: BackendName = "sim",
    plc: PlcOption = None,
    ip: IpOption = None,
    plant: PlantOption = None,
    out_dir: Annotated[
        Path | None,
        typer.Option(
            "--out",
            help="Folder for plan.npz, record.npz, record.csv, metrics.json (default runs/run-<MOTION>-<UTC time>/).",
        ),
    ] = None,
    seed: Annotated[int, typer.Option("--seed", min=0, max=2**32 - 1, help="Simulation seed.")] = 0,
    station: Annotated[
        list[str] | None,
        typer.Option(
            "--station",
            help="With --plan: a docking station the plan leaves a MagBot at, X,Y[,YAW] in mm and deg (repeat for "
            "more; `magbot6d cell plan` lists them); the simulation builds it.",
        ),
    ] = None,
    as_json: JsonOption = False,
) -> None:
    """Run a motion or a plan file on a backend through the guard; record set and actual values of every cycle.

    A motion starts wherever the machine stands: the plan begins with a guarded approach from the measured pose.
    The whole plan passes the one guard before anything moves; setpoints are then kept 500 cycles ahead of the
    machine (0.5 s at 1 ms). Prints the accuracy where the backend measures the platform (sim), else where the
    record is: analyse it with motion capture (magbot6d analyze accuracy) or load it in Python.
    """
    from magbot6d.config import load_plant

    if (motion is None) == (plan_file is None):
        raise ConfigError("give a MOTION or --plan PLAN.npz (one of them)")
    if station and plan_file is None:
        raise ConfigError("--station is for --plan PLAN.npz (a plan that leaves a MagBot at a docking station)")
    plant_obj = load_plant(plant or "lab")
    metrics: MotionRunMetrics | PlanRunMetrics
    if plan_file is not None:
        from magbot6d.commands.view import parse_station

        stations = tuple(parse_station(text) for text in station or ())
        metrics = _run_plan_file(plan_file, backend, plc, ip, plant, plant_obj, out_dir, seed, stations)
        label = plan_file.name
    else:
        assert motion is not None
        metrics = _run_motion(motion, backend, plc, ip, plant, plant_obj, out_dir, seed)
        label = motion
    if as_json:
        typer.echo(json_text(metrics))
        return
    out.print(f"{label}: {metrics['duration_s']:.2f} s on {backend}, record {metrics['record']}")
    if "errors" in metrics:
        from magbot6d.experiments.tracking import format_accuracy

        out.print(format_accuracy(metrics["errors"]))
    elif "mover_fk_errors" in metrics:
        position, rotation = (
            metrics["mover_fk_errors"]["position_norm_mm"],
            metrics["mover_fk_errors"]["rotation_norm_deg"],
        )
        out.print(
            f"platform by forward kinematics of the measured movers: {position['mae']:.4f} ± {position['std']:.4f} mm "
            f"(max {position['max']:.4f}), {rotation['mae']:.4f} ± {rotation['std']:.4f} deg"
        )
        out.print(
            "the backend measures no platform pose: for the mechanism's own errors record it (motion capture) and "
            "run `magbot6d analyze accuracy`"
        )
    elif "max_following_error_mm" in metrics:
        out.print(f"largest following error {metrics['max_following_error_mm']:.4f} mm")


def _progress_run(label: str, total: int) -> tuple[Progress, ProgressCallback]:
    from rich.progress import Progress

    progress = Progress(console=err, transient=True)
    task = progress.add_task(label, total=total)
    return progress, lambda done, all_: progress.update(task, completed=done, total=all_)


def _run_motion(
    motion: str,
    backend: str,
    plc: str | None,
    ip: str | None,
    plant: str | None,
    plant_obj: Plant,
    out_dir: Path | None,
    seed: int,
) -> MotionRunMetrics:
    from magbot6d.backends.factory import open_backend
    from magbot6d.commands.experiments import plant_path as plant_file
    from magbot6d.experiments.runner import resolve_out_dir, write_json
    from magbot6d.experiments.tracking import record_errors
    from magbot6d.motion.run import MACHINE_LOOKAHEAD, RunRecord, run_record, trajectory_to_plan, with_approach

    trajectory = build_motion(motion, plant_obj)
    folder = resolve_out_dir(out_dir, f"run-{motion}")
    with closing(
        open_backend(
            backend,
            plant=plant_obj,
            plant_path=plant_file(plant),
            start_pose=tuple(trajectory.start_pose),
            cycle_period=trajectory.period,
            seed=seed,
            plc=plc,
            ip=ip,
        )
    ) as plant_backend:
        planned = with_approach(trajectory, plant_backend, plant_obj)
        trajectory_to_plan(planned, plant_obj).save(folder / "plan.npz")
        progress, callback = _progress_run(f"{motion} on {backend}", len(planned))
        with progress:
            record = run_record(planned, plant_backend, plant=plant_obj, progress=callback, lookahead=MACHINE_LOOKAHEAD)
        measures = plant_backend.measures_platform
    record.save(folder / "record.npz")
    run_view = RunRecord.from_record(record, planned, plant_obj)
    run_view.save(folder / "record.csv")
    approach_s = (len(planned) - len(trajectory)) * trajectory.period
    errors = record_errors(run_view)
    plan, csv, npz = str(folder / "plan.npz"), str(folder / "record.csv"), str(folder / "record.npz")
    metrics: MotionRunMetrics
    if measures:
        metrics = {
            "motion": motion,
            "backend": backend,
            "duration_s": trajectory.duration,
            "approach_s": approach_s,
            "errors": errors,
            "plan": plan,
            "record": csv,
            "record_npz": npz,
        }
    else:  # how well the movers followed, seen through the mechanism's kinematics (not the platform itself)
        metrics = {
            "motion": motion,
            "backend": backend,
            "duration_s": trajectory.duration,
            "approach_s": approach_s,
            "mover_fk_errors": errors,
            "plan": plan,
            "record": csv,
            "record_npz": npz,
        }
    write_json(folder / "metrics.json", metrics)
    return metrics


def _run_plan_file(
    path: Path,
    backend: str,
    plc: str | None,
    ip: str | None,
    plant: str | None,
    plant_obj: Plant,
    out_dir: Path | None,
    seed: int,
    stations: tuple[Station, ...] = (),
) -> PlanRunMetrics:
    from dataclasses import replace

    from magbot6d.backends.factory import open_backend
    from magbot6d.cell import Cell, Plan
    from magbot6d.commands.experiments import plant_path as plant_file
    from magbot6d.experiments.runner import resolve_out_dir, write_json
    from magbot6d.motion.guard import check_plan
    from magbot6d.motion.run import MACHINE_LOOKAHEAD, run_plan

    plan = Plan.load(path)
    cell = replace(Cell.for_plan(plan, plant_obj), stations=stations)
    check_plan(plan, cell)  # before any backend is opened: a bad plan never reaches a machine
    start_pose = _plan_start_pose(plan, plant_obj)
    paper_cell = cell.movers == 2 and cell.magbots == ((0, 1),) and not stations
    # Another cell (K movers, M MagBots, e.g. movers alone) opens as that cell: on the simulation its movers
    # start at the plan's first row, on a machine the PLC's mover count must be K and its movers must stand there.
    start_movers = None if paper_cell or backend != "sim" else plan.position[0]
    folder = resolve_out_dir(out_dir, f"run-{path.stem}")
    with closing(
        open_backend(
            backend,
            plant=plant_obj,
            plant_path=plant_file(plant),
            start_pose=start_pose,
            cycle_period=plan.period or 0.001,
            seed=seed,
            plc=plc,
            ip=ip,
            cell=None if paper_cell else cell,
            start_movers=start_movers,
        )
    ) as plant_backend:
        if plant_backend.cycle_period and len(plan) > 1 and abs(plan.period - plant_backend.cycle_period) > 1e-9:
            raise ConfigError(
                f"{path}: the plan's rows are {plan.period * 1e3:.6g} ms apart but the backend's cycle is "
                f"{plant_backend.cycle_period * 1e3:.6g} ms; resample the plan"
            )
        approach_s = _approach_plan_start(plan, plant_backend, plant_obj)
        progress, callback = _progress_run(f"{path.name} on {backend}", len(plan))
        with progress:
            record = run_plan(plan, plant_backend, cell, progress=callback, lookahead=MACHINE_LOOKAHEAD)
    record.save(folder / "record.npz")
    error = record.following_error()
    metrics: PlanRunMetrics = {
        "plan": str(path),
        "backend": backend,
        "rows": len(record),
        "duration_s": plan.duration,
        "approach_s": approach_s,
        "max_following_error_mm": float(error.max()) * 1e3,
        "record": str(folder / "record.npz"),
    }
    write_json(folder / "metrics.json", metrics)
    return metrics


def _approach_plan_start(plan: Plan, backend: Backend, plant: Plant) -> float:
    """Bring one MagBot on two movers to where ``plan`` starts by a guarded approach (its own run, checked before
    it moves); returns its duration, s (0 when the plan starts where the machine stands, or cannot be approached
    as a MagBot pose: the plan's own start check then says where the movers are)."""
    from magbot6d.motion.run import MACHINE_LOOKAHEAD, run_record, with_approach
    from magbot6d.motion.trajectory import PlatformTrajectory

    pose = _plan_start_pose(plan, plant)
    if pose is None or plan.mover_count != 2:
        return 0.0
    period = backend.cycle_period
    target = PlatformTrajectory.dwell(pose, period, period, "plan start")
    approach = with_approach(target, backend, plant)
    if len(approach) == len(target):
        return 0.0
    run_record(approach, backend, plant=plant, lookahead=MACHINE_LOOKAHEAD)
    return (len(approach) - len(target)) * period


def _plan_start_pose(plan: Plan, plant: Plant) -> tuple[float, ...] | None:
    """The platform pose of the plan's first row (the simulation starts there), or None without a MagBot."""
    import numpy as np

    from magbot6d.motion.run import platform_from_movers

    if plan.magbot_count == 0 or not plan.coupled[0, 0]:
        return None
    a, b = (int(v) for v in plan.magbots[0])
    pose = platform_from_movers(plan.position[:1, [a, b]], plant)[0]
    return tuple(float(v) for v in pose) if np.isfinite(pose).all() else None


@app.command()
@user_errors
def doctor(
    backend: BackendName = "ads",
    plc: PlcOption = None,
    ip: IpOption = None,
    plant: PlantOption = None,
    timeout: Annotated[
        float, typer.Option("--timeout", max=600.0, help="Give up after this many seconds (at most 600).")
    ] = 3.0,
    as_json: JsonOption = False,
) -> None:
    """Check a real machine: connection, symbol map and PLC program version (exit 1 if anything is wrong)."""
    if backend != "ads":
        raise ConfigError("doctor checks a real machine: use --backend ads (the simulation needs no check)")
    if not (math.isfinite(timeout) and timeout > 0.0):
        raise ConfigError(f"--timeout must be a positive number of seconds, got {timeout}")
    from magbot6d.backends.doctor import doctor as run_doctor
    from magbot6d.backends.factory import check_machine_address

    check_machine_address(plc, ip)
    from magbot6d.commands.experiments import plant_path

    report = run_doctor(plc, ip, plant=plant_path(plant), timeout_s=timeout)
    if as_json:
        typer.echo(json_text(report, default=str))
    else:
        out.print(report["summary"])
    if not report["ok"]:
        raise typer.Exit(1)


@app.command()
@user_errors
def render(
    out_dir: Annotated[Path, typer.Option("--out", help="Folder for the MP4 (or GIF) and the PNG.")] = Path("runs"),
    seconds: Annotated[
        float,
        typer.Option("--seconds", help="Simulated seconds of the circle motion (at most 120)."),
    ] = 4.0,
    fps: Annotated[int, typer.Option("--fps", help="Frames per second (1-120).")] = 30,
    as_json: JsonOption = False,
) -> None:
    """Render the simulated circle-plus-sine-z motion headless (MUJOCO_GL=egl) to a video and a snapshot."""
    if not (math.isfinite(seconds) and 0.0 < seconds <= 120.0):
        raise ConfigError(f"--seconds must be in (0, 120], got {seconds}")
    if not 1 <= fps <= 120:
        raise ConfigError(f"--fps must be in 1..120, got {fps}")
    from magbot6d.sim.render import render_demo

    paths = render_demo(out_dir, seconds=seconds, fps=fps)
    if as_json:
        typer.echo(json_text({kind: str(path) for kind, path in paths.items()}))
        return
    for kind, path in paths.items():
        out.print(f"{kind}: {path}")
