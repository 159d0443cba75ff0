"""``magbot6d plc-emulator``: an emulated TwinCAT PLC on this computer, to rehearse ``--backend ads`` without a machine.

It serves the magbot6d PLC contract over real AMS/ADS on 127.0.0.1 (pyads' test server with the emulator of
:mod:`magbot6d.backends.plc_emulator`) and prints how to reach it. Behind it runs either the MuJoCo simulation of
the plant (``--model sim``, default: physics, controller wrenches, an IMU on the platform, optionally a docking
station) or ideal movers (``--model echo``: actual = set). Then, in another terminal::

    magbot6d doctor --backend ads --plc NET_ID --ip 127.0.0.1:PORT
    magbot6d experiment accuracy --backend ads --plc NET_ID --ip 127.0.0.1:PORT --quick

With ``--scenario CELL.toml`` it is the PLC of that scenario's whole cell (K movers per ring row, PLC contract v3):
the movers start where the scenario puts them, the cell's simulation behind it (``--model sim``, free movers with
their products) or ideal movers (``--model echo``), so ``magbot6d cell run CELL.toml --backend ads`` rehearses it.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Annotated, Any

import typer

from magbot6d.commands.app import app, err, out, user_errors
from magbot6d.errors import ConfigError
from magbot6d.files import json_text

MODELS = ("sim", "echo")


def _pose(text: str | None) -> tuple[float, ...] | None:
    """``"X,Y,Z,A,B,G"`` in mm and deg -> SI, or None."""
    if text is None:
        return None
    parts = [p.strip() for p in text.split(",")]
    how = "give --pose X,Y,Z,ALPHA,BETA,GAMMA in mm and deg, e.g. --pose 480,360,240,0,0,0"
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise ConfigError(f"--pose {text!r} is not six numbers; {how}") from None
    if len(values) != 6 or not all(math.isfinite(v) for v in values):
        raise ConfigError(f"--pose {text!r} must be six finite numbers; {how}")
    return tuple(v * 1e-3 for v in values[:3]) + tuple(math.radians(v) for v in values[3:])


@app.command("plc-emulator")
@user_errors
def plc_emulator(
    model: Annotated[str, typer.Option("--model", help="sim (the MuJoCo plant) or echo (actual = set).")] = "sim",
    plant: Annotated[
        str | None, typer.Option("--plant", help="Plant TOML file or 'lab'; its 'ads' table (the PLC settings).")
    ] = None,
    pose: Annotated[
        str | None, typer.Option("--pose", help="Start pose X,Y,Z,ALPHA,BETA,GAMMA in mm and deg (sim).")
    ] = None,
    station: Annotated[
        str | None,
        typer.Option("--station", help="Add a docking station at X_MM,Y_MM,YAW_DEG (sim; see experiment docking)."),
    ] = None,
    scenario: Annotated[
        Path | None,
        typer.Option("--scenario", help="Serve the PLC of this cell scenario (TOML, docs/cell.md): K movers."),
    ] = None,
    imu: Annotated[bool, typer.Option("--imu/--no-imu", help="Serve the optional IMU symbol (sim model).")] = True,
    imu_noise: Annotated[
        float, typer.Option("--imu-noise", min=0.0, max=10.0, help="IMU noise per sample, deg.")
    ] = 0.01,
    wrench: Annotated[bool, typer.Option("--wrench/--no-wrench", help="Expose the controllers' wrenches.")] = True,
    seconds: Annotated[
        float,
        typer.Option("--seconds", max=604800.0, help="Serve this long, then stop (s, at most a week)."),
    ] = 3600.0,
    port: Annotated[
        int,
        typer.Option(
            "--port",
            min=0,
            max=65535,
            help="TCP port on 127.0.0.1 (0: any free one); a fixed port fixes the net id too.",
        ),
    ] = 0,
    as_json: Annotated[bool, typer.Option("--json", help="Print the connection as one JSON line, then serve.")] = False,
) -> None:
    """Serve an emulated PLC (the magbot6d contract over ADS on 127.0.0.1) until Ctrl-C or --seconds."""
    from dataclasses import replace

    from magbot6d.backends.ads_config import load_ads_config
    from magbot6d.backends.plc_emulator import PlcEmulator, mover_poses
    from magbot6d.commands.experiments import plant_path
    from magbot6d.config import load_plant

    if model not in MODELS:
        raise ConfigError(f"--model {model!r}: choose one of {', '.join(MODELS)}")
    if not (math.isfinite(seconds) and seconds > 0.0):
        raise ConfigError(f"--seconds must be > 0, got {seconds!r}")
    if not 0 <= port <= 65535:
        raise ConfigError(f"--port must be in 0..65535, got {port}")
    if not (math.isfinite(imu_noise) and imu_noise >= 0.0):
        raise ConfigError(f"--imu-noise must be >= 0 deg, got {imu_noise!r}")
    plant_obj = load_plant(plant or "lab")
    config = load_ads_config(plant_path(plant))
    start = _pose(pose)
    kwargs: dict[str, Any] = {"wrench": wrench, "lifetime_s": seconds, "port": port}
    movers = 2
    if scenario is not None:
        if pose is not None or station is not None:
            raise ConfigError("--scenario places the movers and stations itself; drop --pose and --station")
        plant_model, start_movers = _scenario_plant(scenario, model, config.cycle_period)
        movers = int(start_movers.shape[0])
        config = replace(config, movers=movers)
        kwargs.update(model=plant_model, initial_pose=start_movers, imu=False)
    elif model == "sim":
        plant_model = _simulated_plant(plant_obj, config.cycle_period, start, station, math.radians(imu_noise))
        kwargs.update(model=plant_model, imu=imu, initial_pose=plant_model.initial_mover_poses())
    else:
        if station is not None:
            raise ConfigError("--station needs --model sim (the echo model has no physics to dock with)")
        kwargs["initial_pose"] = mover_poses(start if start is not None else (0.48, 0.36, 0.240, 0.0, 0.0, 0.0))
    try:
        emulator = PlcEmulator(config, **kwargs).start()
    except OSError as exc:  # the port is taken (another emulator, a TwinCAT router)
        raise ConfigError(f"cannot serve on 127.0.0.1:{port}: {exc.strerror}; choose another --port, or 0") from None
    info = {
        "net_id": emulator.net_id,
        "address": emulator.address,
        "model": model,
        "movers": movers,
        "scenario": None if scenario is None else str(scenario),
        "imu": bool(imu and model == "sim" and scenario is None),
        "wrench": wrench,
        "station": station,
        "cycle_ms": config.cycle_time_ms,
        "seconds": seconds,
        "connect": f"--backend ads --plc {emulator.net_id} --ip {emulator.address}",
    }
    if as_json:
        print(json_text(info), flush=True)
    else:
        out.print(f"emulated PLC ({model} plant) at {emulator.address}, AMS net id {emulator.net_id}")
        out.print(f"connect with: {info['connect']}")
        out.print("Ctrl-C stops it.")
    reported = False
    try:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline and emulator.server.is_alive():
            time.sleep(0.2)
            if emulator.model_error is not None and not reported:  # the plant stays failed: restart to go on
                err.print(
                    f"the plant stopped (driver fault, restart the emulator): {emulator.model_error}", style="red"
                )
                reported = True
    except KeyboardInterrupt:
        pass
    finally:
        emulator.close()


def _simulated_plant(
    plant: Any, cycle_period: float, start: tuple[float, ...] | None, station: str | None, imu_noise: float
) -> Any:
    from magbot6d.backends.sim_plant import SimulatedPlant
    from magbot6d.sim import Simulation

    if station is None:
        simulation = Simulation(plant, timestep=cycle_period)
        simulation.reset(start)
        return SimulatedPlant(simulation, imu_noise=imu_noise)
    from magbot6d.experiments.confirm import parse_station
    from magbot6d.experiments.docking import start_pose
    from magbot6d.sim.docking import Latches, docking_scene_edit

    where = parse_station(station, plant)
    simulation = Simulation(plant, timestep=cycle_period, scene_edit=docking_scene_edit(plant, (where,)))
    latches = Latches(simulation, [where])
    simulation.reset(start if start is not None else tuple(start_pose(where)))
    latches.reset_states()
    return SimulatedPlant(simulation, on_step=latches.update, imu_noise=imu_noise)


def _scenario_plant(scenario: Path, model: str, cycle_period: float) -> tuple[Any, Any]:
    """(the plant model behind the PLC or None for echo, (K, 6) mover start poses) of a cell scenario."""
    from magbot6d.planning.planner import CellPlanner
    from magbot6d.planning.scenario import load_scenario

    sc = load_scenario(scenario)
    start_plan, _ = CellPlanner(sc.cell, sc.movers_at, sc.magbots_at, period=sc.period).plan(sc.name, guard=False)
    start = start_plan.position[0]  # where `cell run` starts the scenario's plan
    if model == "echo":
        return None, start
    from magbot6d.planning.tasks import DropMagBot

    if any(isinstance(spec, DropMagBot) for _, spec in sc.tasks):
        raise ConfigError(
            f"{scenario}: the scenario leaves a MagBot at a docking station, and the simulated cell behind the "
            "emulated PLC has no stations and spring pins yet; use --model echo (ideal movers), or --backend sim"
        )
    from magbot6d.backends.sim_cell import cell_simulation
    from magbot6d.backends.sim_plant import SimulatedCellPlant

    simulation = cell_simulation(sc.cell, start, timestep=cycle_period)  # products wait at stations, not on movers
    plant = SimulatedCellPlant(simulation, sc.cell)
    return plant, plant.initial_mover_poses()
