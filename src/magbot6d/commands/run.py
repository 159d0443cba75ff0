"""``magbot6d run``, ``magbot6d doctor`` and ``magbot6d render``: motions on a backend, machine checks, pictures."""

from __future__ import annotations

import json
import math
from contextlib import closing
from pathlib import Path
from typing import Annotated, Any

import typer

from magbot6d.cli import app, err, out, user_errors
from magbot6d.errors import ConfigError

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


def build_motion(name: str, plant: Any) -> Any:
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
    motion: Annotated[str, typer.Argument(help=f"One of: {', '.join(MOTIONS)}.")],
    backend: BackendName = "sim",
    plc: PlcOption = None,
    ip: IpOption = None,
    plant: PlantOption = None,
    out_dir: Annotated[Path | None, typer.Option("--out", help="Folder for record.csv and metrics.json.")] = None,
    seed: Annotated[int, typer.Option("--seed", help="Simulation seed.")] = 0,
    as_json: JsonOption = False,
) -> None:
    """Run a motion on a backend through the guard; record set and actual values of every cycle."""
    from rich.progress import Progress

    from magbot6d.backends.factory import open_backend
    from magbot6d.config import load_plant
    from magbot6d.experiments.runner import resolve_out_dir, write_json
    from magbot6d.experiments.tracking import format_accuracy, record_errors
    from magbot6d.motion.run import run

    plant_obj = load_plant(plant or "lab")
    trajectory = build_motion(motion, plant_obj)
    folder = resolve_out_dir(out_dir, f"run-{motion}")
    from magbot6d.commands.experiments import plant_path as plant_file

    plant_path = plant_file(plant)
    with (
        closing(
            open_backend(
                backend,
                plant=plant_obj,
                plant_path=plant_path,
                start_pose=tuple(trajectory.start_pose),
                cycle_period=trajectory.period,
                seed=seed,
                plc=plc,
                ip=ip,
            )
        ) as plant_backend,
        Progress(console=err, transient=True) as progress,
    ):
        task = progress.add_task(f"{motion} on {backend}", total=len(trajectory))
        record = run(
            trajectory,
            plant_backend,
            plant=plant_obj,
            progress=lambda done, total: progress.update(task, completed=done, total=total),
        )
    record.save(folder / "record.csv")
    metrics: dict[str, Any] = {"motion": motion, "backend": backend, "duration_s": trajectory.duration}
    if plant_backend.measures_platform:
        metrics["errors"] = record_errors(record)
    metrics["record"] = str(folder / "record.csv")
    write_json(folder / "metrics.json", metrics)
    if as_json:
        typer.echo(json.dumps(metrics))
        return
    out.print(f"{motion}: {trajectory.duration:.2f} s on {backend}, record {folder / 'record.csv'}")
    if "errors" in metrics:
        out.print(format_accuracy(metrics["errors"]))
    else:
        out.print("the backend measures no platform pose: analyse a motion-capture log with `magbot6d analyze`")


@app.command()
@user_errors
def doctor(
    backend: BackendName = "ads",
    plc: PlcOption = None,
    ip: IpOption = None,
    plant: PlantOption = None,
    timeout: Annotated[float, typer.Option("--timeout", help="Give up after this many seconds.")] = 3.0,
    as_json: JsonOption = False,
) -> None:
    """Check a real machine: connection, symbol map and PLC program version (exit 1 if anything is wrong)."""
    if backend != "ads":
        raise ConfigError("doctor checks a real machine: use --backend ads (the simulation needs no check)")
    if not (math.isfinite(timeout) and timeout > 0.0):
        raise ConfigError(f"--timeout must be a positive number of seconds, got {timeout}")
    from magbot6d.backends.doctor import doctor as run_doctor
    from magbot6d.commands.experiments import plant_path

    report = run_doctor(plc, ip, plant=plant_path(plant), timeout_s=timeout)
    if as_json:
        typer.echo(json.dumps(report, default=str))
    else:
        out.print(report["summary"])
    if not report["ok"]:
        raise typer.Exit(1)


@app.command()
@user_errors
def render(
    out_dir: Annotated[Path, typer.Option("--out", help="Folder for the MP4 (or GIF) and the PNG.")] = Path("runs"),
    seconds: Annotated[float, typer.Option("--seconds", help="Simulated seconds of the circle motion.")] = 4.0,
    fps: Annotated[int, typer.Option("--fps", help="Frames per second.")] = 30,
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
        typer.echo(json.dumps({kind: str(path) for kind, path in paths.items()}))
        return
    for kind, path in paths.items():
        out.print(f"{kind}: {path}")
