"""``magbot6d view``: the cell in the browser (explore, replay a file, watch a simulation or a machine)."""

from __future__ import annotations

import math
import signal
import sys
import time
from pathlib import Path
from typing import Annotated, Any

import typer

from magbot6d.commands.app import app, err, user_errors
from magbot6d.errors import ConfigError

VIEW_EXTRA_HINT = "pip install 'magbot6d[view]'"


def _idle(seconds: float) -> None:
    """The command's wait between checks of the live loop (a test replaces it)."""
    time.sleep(seconds)


def require_viser() -> None:
    """Refuse with the install command when the ``view`` extra is missing."""
    try:
        import viser  # noqa: F401
    except ImportError as exc:
        raise ConfigError(f"magbot6d view needs the view extra (viser): {VIEW_EXTRA_HINT} ({exc})") from None


def parse_station(text: str) -> Any:
    """``X,Y[,YAW]`` (mm, deg) as a :class:`~magbot6d.cell.station.Station`."""

    from magbot6d.cell.station import Station

    try:
        numbers = [float(part) for part in text.split(",")]
    except ValueError:
        numbers = []
    if len(numbers) not in (2, 3) or not all(math.isfinite(v) for v in numbers):
        raise ConfigError(f"--station {text!r}: give X,Y or X,Y,YAW in mm and degrees, e.g. --station 480,600,0")
    yaw = math.radians(numbers[2]) if len(numbers) == 3 else 0.0
    return Station(numbers[0] / 1e3, numbers[1] / 1e3, yaw)


@app.command("view")
@user_errors
def view_command(
    file: Annotated[
        Path | None, typer.Argument(help="A record or plan file (.npz, docs/files.md) to replay; none: explore.")
    ] = None,
    plant: Annotated[str | None, typer.Option("--plant", help="Plant TOML file, or 'lab' (default).")] = None,
    host: Annotated[
        str, typer.Option("--host", help="Address to serve on (default only this computer: 127.0.0.1).")
    ] = "127.0.0.1",
    port: Annotated[int, typer.Option("--port", help="TCP port; 0 picks a free one.")] = 8080,
    backend: Annotated[
        str | None, typer.Option("--backend", help="Live: sim (run --motion) or ads (mirror a machine read-only).")
    ] = None,
    motion: Annotated[str | None, typer.Option("--motion", help="Motion of --backend sim (default helix).")] = None,
    plc: Annotated[str | None, typer.Option("--plc", help="AMS net id of the PLC (--backend ads).")] = None,
    ip: Annotated[str | None, typer.Option("--ip", help="PLC address, optionally ip:port (--backend ads).")] = None,
    seed: Annotated[int, typer.Option("--seed", help="Simulation seed (--backend sim).")] = 0,
    station: Annotated[
        list[str] | None,
        typer.Option("--station", help="A docking station to draw, X,Y[,YAW] in mm and deg (repeat for more)."),
    ] = None,
    resolution: Annotated[
        float | None,
        typer.Option(
            "--resolution",
            help="Pixels drawn per CSS pixel, 0.1-4 (default: the screen's, lowered by the page when frames are"
            " slow). 0.5 for a browser without a GPU: a quarter of the pixels to fill.",
        ),
    ] = None,
) -> None:
    """A live 3D view in the browser; prints its URL as the first line and serves until Ctrl-C.

    No FILE: move the platform with six sliders (the IK moves the movers; the workspace check of `magbot6d ik`).
    FILE: replay a record or plan. --backend sim: watch a simulated motion. --backend ads: mirror a machine.
    """
    if not 0 <= port <= 65535:
        raise ConfigError(f"--port must be 0..65535 (0 picks a free port), got {port}")
    if backend is not None and backend not in ("sim", "ads"):
        raise ConfigError(f"unknown backend {backend!r}; choose sim or ads")
    if file is not None and backend is not None:
        raise ConfigError("give a FILE to replay or --backend to watch live, not both")
    if motion is not None and backend != "sim":
        raise ConfigError("--motion runs on the simulation: add --backend sim")
    if (plc is not None or ip is not None) and backend != "ads":
        raise ConfigError("--plc and --ip address a machine: add --backend ads")
    if resolution is not None and not (math.isfinite(resolution) and 0.1 <= resolution <= 4.0):
        raise ConfigError(f"--resolution must be 0.1-4 pixels per CSS pixel (e.g. 0.5), got {resolution:g}")
    require_viser()
    from magbot6d.cell import Cell
    from magbot6d.commands.experiments import plant_path
    from magbot6d.config import load_plant
    from magbot6d.view import app as sessions

    plant_obj = load_plant(plant or "lab")
    stations = tuple(parse_station(text) for text in station or ())
    session: Any

    # viser's page reads its drawing resolution from the link (fixedDpr), so the printed URL carries it
    query = "" if resolution is None else f"/?fixedDpr={resolution:g}"

    def announce(url: str) -> None:  # the first line on stdout, as soon as the server listens
        print(url + query, flush=True)

    try:
        if file is not None:
            session = sessions.replay_session(
                file, plant_obj, host=host, port=port, stations=stations, announce=announce
            )
        elif backend == "sim":
            from magbot6d.commands.run import build_motion

            trajectory = build_motion(motion or "helix", plant_obj)
            session = sessions.live_sim_session(
                trajectory, plant_obj, host=host, port=port, seed=seed, announce=announce
            )
        elif backend == "ads":
            session = sessions.live_ads_session(
                plc, ip, plant_obj, plant_path=plant_path(plant), host=host, port=port, announce=announce
            )
        else:
            cell = Cell(plant_obj, stations=stations, name=plant_obj.name)
            session = sessions.explore_session(
                plant_obj, host=host, port=port, plant_arg=plant, cell=cell, announce=announce
            )
    except OSError as exc:  # the port is taken, the address is not this computer's
        raise ConfigError(f"cannot serve on {host}:{port}: {exc}; pick another --port (0: any free one)") from None
    err.print(f"magbot6d view ({session.mode}) at {session.viewer.url}; Ctrl-C stops it")
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    try:
        while True:
            _idle(0.5)
            live = session.live_sim or session.live_ads
            if live is not None and live.error is not None:
                raise ConfigError(f"the live view stopped: {live.error}")
    except KeyboardInterrupt:
        pass
    finally:
        session.close()
