"""The ``magbot6d`` command line: millimetres and degrees in and out, SI inside.

Each command is a thin function: it parses, calls plain library functions and prints. New commands attach to the
``app`` of :mod:`magbot6d.commands.app` (``@app.command()``) from here or from a module of
:mod:`magbot6d.commands`, which this module registers. Errors a user can
cause (:class:`~magbot6d.errors.Magbot6dError`) end with the message on stderr and exit code 2, never with a
traceback.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

from magbot6d.commands.app import (  # the apps and consoles live below the commands (no import cycle)
    EXIT_USER_ERROR as EXIT_USER_ERROR,
)
from magbot6d.commands.app import analyze_app as analyze_app
from magbot6d.commands.app import app as app
from magbot6d.commands.app import calibrate_app as calibrate_app
from magbot6d.commands.app import err as err
from magbot6d.commands.app import experiment_app as experiment_app
from magbot6d.commands.app import out as out
from magbot6d.commands.app import user_errors as user_errors
from magbot6d.files import json_text
from magbot6d.geometry import Plant
from magbot6d.kinematics import MoverPose, PlatformPose

_MM = 1e3
_DEG = 180.0 / math.pi
# Negative numbers are arguments, not options: "magbot6d ik 480 360 205 -10 0 0".
_NUMBERS = {"ignore_unknown_options": True}

PlantOption = Annotated[
    str | None,
    typer.Option(
        "--plant",
        help="Plant TOML file, or 'lab' for the bundled 4 x 3 lab; also checks tiles, rotation spots, clearance.",
    ),
]
JsonOption = Annotated[bool, typer.Option("--json", help="Print JSON (mm, deg) instead of a table.")]


def _load(plant: str | None) -> Plant | None:
    if plant is None:
        return None
    from magbot6d.config import load_plant

    return load_plant(plant)


# ---------------------------------------------------------------------------------------------- formatting
def movers_to_mm_deg(mover1: MoverPose, mover2: MoverPose) -> dict[str, dict[str, float]]:
    """Mover poses as ``{"mover1": {"x", "y", "gamma"}, "mover2": ...}`` in mm and deg."""
    return {
        name: {"x": m.x * _MM, "y": m.y * _MM, "gamma": m.gamma * _DEG}
        for name, m in (("mover1", mover1), ("mover2", mover2))
    }


def platform_to_mm_deg(pose: PlatformPose) -> dict[str, float]:
    """A platform pose as ``{"x", "y", "z", "alpha", "beta", "gamma"}`` in mm and deg."""
    return {
        "x": pose.x * _MM,
        "y": pose.y * _MM,
        "z": pose.z * _MM,
        "alpha": pose.alpha * _DEG,
        "beta": pose.beta * _DEG,
        "gamma": pose.gamma * _DEG,
    }


def _checked(plant: Plant | None) -> str:
    return "mechanism limits" if plant is None else f"mechanism limits and plant '{plant.name}'"


def _print_ik(pose_mm_deg: tuple[float, ...], movers: dict[str, dict[str, float]], checked: str) -> None:
    x, y, z, a, b, g = pose_mm_deg
    table = Table(title="Inverse kinematics: mover set points", title_justify="left")
    table.add_column("mover")
    table.add_column("x [mm]", justify="right")
    table.add_column("y [mm]", justify="right")
    table.add_column("gamma [deg]", justify="right")
    for name, m in movers.items():
        table.add_row(name, f"{m['x']:.3f}", f"{m['y']:.3f}", f"{m['gamma']:.3f}")
    out.print(
        f"platform set pose: x = {x:g} mm, y = {y:g} mm, z = {z:g} mm, "
        f"alpha = {a:g} deg, beta = {b:g} deg, gamma = {g:g} deg"
    )
    out.print(table)
    m1, m2 = movers["mover1"], movers["mover2"]
    distance = math.hypot(m2["x"] - m1["x"], m2["y"] - m1["y"])
    out.print(f"mover distance d_m = {distance:.3f} mm; checked: {checked}")


# ---------------------------------------------------------------------------------------------- commands
@app.command(context_settings=_NUMBERS)
@user_errors
def ik(
    x: Annotated[float, typer.Argument(help="platform x, mm")],
    y: Annotated[float, typer.Argument(help="platform y, mm")],
    z: Annotated[float, typer.Argument(help="platform z, mm (top surface above the tiles)")],
    alpha: Annotated[float, typer.Argument(help="platform rotation about x, deg")],
    beta: Annotated[float, typer.Argument(help="platform rotation about y, deg")],
    gamma: Annotated[float, typer.Argument(help="platform rotation about z, deg")],
    plant: PlantOption = None,
    as_json: JsonOption = False,
) -> None:
    """Inverse kinematics: mover set points (x, y in mm, gamma in deg) for a platform pose."""
    from magbot6d.workspace import check_pose

    loaded = _load(plant)
    pose = (x / _MM, y / _MM, z / _MM, alpha / _DEG, beta / _DEG, gamma / _DEG)
    movers = movers_to_mm_deg(*check_pose(pose, loaded))
    if as_json:
        print(json_text(movers))
    else:
        _print_ik((x, y, z, alpha, beta, gamma), movers, _checked(loaded))


@app.command(context_settings=_NUMBERS)
@user_errors
def fk(
    x1: Annotated[float, typer.Argument(help="mover 1 x, mm")],
    y1: Annotated[float, typer.Argument(help="mover 1 y, mm")],
    gamma1: Annotated[float, typer.Argument(help="mover 1 yaw, deg")],
    x2: Annotated[float, typer.Argument(help="mover 2 x, mm")],
    y2: Annotated[float, typer.Argument(help="mover 2 y, mm")],
    gamma2: Annotated[float, typer.Argument(help="mover 2 yaw, deg")],
    z_mover: Annotated[
        float | None,
        typer.Option("--z-mover", min=0.0, max=100.0, help="mover flight height, mm (default: the plant's, 1 mm)"),
    ] = None,
    plant: PlantOption = None,
    as_json: JsonOption = False,
) -> None:
    """Forward kinematics: platform pose (mm, deg) for two mover poses."""
    from magbot6d.workspace import check_mover_poses

    loaded = _load(plant)
    mover1 = (x1 / _MM, y1 / _MM, gamma1 / _DEG)
    mover2 = (x2 / _MM, y2 / _MM, gamma2 / _DEG)
    flight_height = None if z_mover is None else z_mover / _MM
    pose = platform_to_mm_deg(check_mover_poses(mover1, mover2, loaded, flight_height))
    if as_json:
        print(json_text(pose))
        return
    table = Table(title="Forward kinematics: platform pose", title_justify="left")
    for column in ("x [mm]", "y [mm]", "z [mm]", "alpha [deg]", "beta [deg]", "gamma [deg]"):
        table.add_column(column, justify="right")
    table.add_row(*(f"{v:.3f}" for v in pose.values()))
    out.print(table)
    out.print(f"checked: {_checked(loaded)}")


@app.command()
@user_errors
def workspace(
    plant: PlantOption = None,
    out_file: Annotated[Path, typer.Option("--out", help="PNG file to draw the workspace to.")] = Path("workspace.png"),
    as_json: JsonOption = False,
) -> None:
    """Reachable z/alpha/beta ranges and the x-y map of platform positions on the tile layout, as a PNG."""
    from magbot6d.plots import plot_workspace
    from magbot6d.workspace import workspace_summary

    loaded = _load(plant) or Plant()
    summary: dict[str, Any] = dict(workspace_summary(loaded))
    from magbot6d.files import claim_out_file

    path = plot_workspace(loaded, claim_out_file(out_file))
    summary["plot"] = str(path)
    if as_json:
        print(json_text(summary))
        return
    table = Table(title=f"Workspace on plant '{loaded.name}', tiles {summary['tiles']}", title_justify="left")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    for key, value in summary.items():
        if key in ("plant", "tiles", "plot"):
            continue
        table.add_row(key, f"{value:.3f}" if isinstance(value, float) else str(value))
    out.print(table)
    out.print(f"plot written to {path}")


@app.command()
@user_errors
def demo(
    out_dir: Annotated[Path | None, typer.Option("--out", help="Folder for the report (default runs/<time>).")] = None,
    runs: Annotated[Path, typer.Option("--runs", help="Parent of the timestamped run folders.")] = Path("runs"),
    seed: Annotated[int, typer.Option("--seed", min=0, max=2**32 - 1, help="Simulation seed.")] = 0,
    as_json: Annotated[bool, typer.Option("--json", help="Print the metrics as one JSON object.")] = False,
) -> None:
    """The main job: the paper's three multi-axis motions on the simulated lab plant, with a report.

    Prints the accuracy table (mm, deg) next to the paper's hardware figures and writes report.md, one
    set-versus-actual plot per motion and metrics.json under runs/<timestamp>/.
    """
    from magbot6d.experiments.demo import run_demo

    result = run_demo(out_dir, seed=seed, progress=True, echo=not as_json, runs=runs)
    if as_json:
        typer.echo(json_text(result))


def _register_command_modules() -> None:
    """Import every module of :mod:`magbot6d.commands`; each attaches its commands to the apps above.

    Command modules import only typer and this module at import time (heavy imports go inside the command
    functions), so ``magbot6d --help`` stays fast and works without the optional extras.
    """
    import importlib
    import pkgutil

    import magbot6d.commands as commands

    for module in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        importlib.import_module(f"{commands.__name__}.{module.name}")


def main() -> None:
    """Entry point of the ``magbot6d`` script."""
    import os

    # Headless machines render through EGL; MuJoCo reads this when it is first imported (by a command).
    if not os.environ.get("DISPLAY"):
        os.environ.setdefault("MUJOCO_GL", "egl")
    app(prog_name="magbot6d")


# Last, so that every name above exists when the command modules import this one.
_register_command_modules()


if __name__ == "__main__":  # pragma: no cover
    main()
