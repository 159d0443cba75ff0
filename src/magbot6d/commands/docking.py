"""``magbot6d experiment docking | application | reconfiguration``: the reconfigurability studies.

Simulated by default (``--backend sim``); on a real machine with ``--backend ads --plc AMS_NET_ID [--ip ADDRESS]``.
One study implementation runs on either (:mod:`magbot6d.experiments.docking`, ``.application``,
``.reconfiguration``): the command only opens where it runs (:func:`_where`), calls the study and prints.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from magbot6d.commands.app import calibrate_app, err, exit_incomplete, experiment_app, out, user_errors
from magbot6d.commands.experiments import BackendOption, IpOption, PlantOpt, PlcOption
from magbot6d.commands.workers import RayOption, WorkersOption, execution
from magbot6d.files import json_text

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.cell.backend import Backend
    from magbot6d.cell.station import Station
    from magbot6d.experiments.docking_cells import DockingCell
    from magbot6d.experiments.docking_results import DockingJson
    from magbot6d.experiments.docking_verdicts import Ask
    from magbot6d.experiments.reconfiguration import ReconfigurationJson
    from magbot6d.geometry import Plant

OutOption = Annotated[
    Path | None,
    typer.Option("--out", help="Folder for report.md, plots and metrics.json (default: runs/<name>-<UTC>)."),
]
SeedOption = Annotated[
    int, typer.Option("--seed", min=0, max=2**32 - 1, help="Seed of the small random perturbations (placement noise).")
]
JsonFlag = Annotated[bool, typer.Option("--json", help="Print one JSON object (the metrics) instead of a summary.")]
QuietFlag = Annotated[bool, typer.Option("--quiet", "--no-progress", help="No progress lines on stderr.")]
StationOption = Annotated[
    str | None,
    typer.Option(
        "--station",
        help="The station's hold point X_MM,Y_MM,YAW_DEG (default: the plant file's 'station' table, else "
        "480,600,0, the simulated lab's); on a machine: where it is mounted.",
        show_default=False,
    ),
]
StationErrorOption = Annotated[
    str | None,
    typer.Option(
        "--station-error",
        help="The TRUE station stands DX_MM,DY_MM,DYAW_DEG from where the plans believe it; no sweep. Simulation: "
        "built that far from where the plant file (or --station) says. Machine (--insertion guarded only): the "
        "station is where it is mounted, the plans believe it that far off.",
        show_default=False,
    ),
]
SimStationErrorOption = Annotated[
    str | None,
    typer.Option(
        "--station-error",
        help="Simulation: the TRUE station stands DX_MM,DY_MM,DYAW_DEG from where the plant file (or --station) says.",
        show_default=False,
    ),
]
InsertionOption = Annotated[
    str,
    typer.Option(
        "--insertion",
        help="planned: position-controlled manoeuvres as planned; guarded: insert by feel (the movers' controller "
        "forces: finds the stops, gives way to the lead-ins, stops at the force limit; docs/docking.md).",
    ),
]
ConfirmFlag = Annotated[
    bool,
    typer.Option(
        "--confirm",
        help="--backend ads: ask the operator (on stderr) after each step the machine cannot judge itself (no "
        "controller wrenches; the application's product).",
    ),
]


def _prepare(
    study: str, backend: str, plc: str | None, ip: str | None, plant: str | None, confirm: bool
) -> tuple[Plant, Ask | None]:
    """Check the backend choice; the plant and the operator's question callback (None without ``--confirm``).

    ``--confirm`` needs a person on stdin (a terminal): refused here, before anything moves, without one.
    """
    from magbot6d.commands import experiments
    from magbot6d.errors import ConfigError
    from magbot6d.experiments.confirm import NOBODY_TO_CONFIRM, operator_confirm
    from magbot6d.experiments.runner import check_backend

    check_backend(backend, study, plc, ip)
    ask: Ask | None = None
    if confirm:
        if backend == "sim":
            raise ConfigError(
                "--confirm asks the operator of a real machine (--backend ads); the simulation measures itself"
            )
        if not experiments._interactive():
            raise ConfigError(f"stdin is not a terminal: {NOBODY_TO_CONFIRM}")
        ask = operator_confirm()
    return experiments._plant(plant), ask


def _station(text: str | None, plant: Plant, plant_file: str | None = None) -> Station:
    """``--station`` where given, else the plant file's ``[station]`` (``calibrate station`` writes it), else the
    default (the simulated lab's)."""
    from magbot6d.experiments.confirm import parse_station
    from magbot6d.motion.docking import DEFAULT_STATION
    from magbot6d.station_file import load_station

    if text is not None:
        return parse_station(text, plant)
    in_file = None if plant_file is None else load_station(plant_file)
    return DEFAULT_STATION if in_file is None else in_file


@contextmanager
def _where(
    backend: str, plant: str | None, plant_obj: Plant, plc: str | None, ip: str | None
) -> Iterator[Backend | None]:
    """Where a study runs: None for the simulation (the study builds its scene per trial), else the opened machine
    (closed afterwards)."""
    if backend == "sim":
        yield None
        return
    from contextlib import closing

    from magbot6d.commands.experiments import _open_machine

    with closing(_open_machine(backend, plant, plant_obj, plc, ip)) as opened:
        yield opened


def _docking_cell(machine: Backend | None, plant_obj: Plant) -> DockingCell:
    """The study's :class:`~magbot6d.experiments.docking.DockingCell`: fresh simulations, or the one machine."""
    from magbot6d.experiments.docking import MachineCell, SimulatedCell

    return SimulatedCell(plant_obj) if machine is None else MachineCell(machine, plant_obj)


def _rate_text(rate: Mapping[str, object]) -> str:
    """``3/3`` or, where some trials were not verified, ``not verified (1 of 3)``."""
    if rate["success"] is None:
        return f"not verified ({rate.get('unverified', '?')} of {rate['trials']})"
    return f"{rate['success']}/{rate['trials']}"


def _folder(out_dir: Path | None, name: str) -> Path:
    from magbot6d.experiments.runner import resolve_out_dir

    return resolve_out_dir(out_dir, name)


def _record(metrics: Mapping[str, object], report: Path, as_json: bool) -> bool:
    """With ``as_json`` print ``metrics`` and the report's path (``report``, last) as one JSON object and return
    True."""
    from magbot6d.experiments.runner import clean_json

    if as_json:
        print(json_text(clean_json({**metrics, "report": str(report)})))
    return as_json


def _progress(enabled: bool) -> Callable[[str], None] | None:
    if not enabled:
        return None
    return lambda line: err.print(line, style="dim")


@experiment_app.command("docking")
@user_errors
def docking(
    out_dir: OutOption = None,
    seed: SeedOption = 0,
    trials: Annotated[
        int, typer.Option("--trials", min=1, max=1000, help="Drop-offs and pick-ups each (paper: 10).")
    ] = 10,
    sweep_trials: Annotated[
        int | None,
        typer.Option(
            "--sweep-trials",
            min=0,
            max=100,
            help="Trials per misplacement of the sweep (0: no sweep). Default 1 on sim; on ads only 0 (a person "
            "would have to move the station).",
            show_default=False,
        ),
    ] = None,
    as_json: JsonFlag = False,
    quiet: QuietFlag = False,
    backend: BackendOption = "sim",
    plc: PlcOption = None,
    ip: IpOption = None,
    plant: PlantOpt = None,
    station: StationOption = None,
    confirm: ConfirmFlag = False,
    workers: WorkersOption = None,
    ray: RayOption = None,
    station_error: StationErrorOption = None,
    insertion: InsertionOption = "planned",
) -> None:
    """Drop the MagBot off at the station and pick it up again (10/10 in the paper), then sweep misplacements (sim).

    With --backend ads: drop-offs and pick-ups on the machine, judged by the load transfer (controller z forces),
    the operator (--confirm) or not at all; no sweep."""
    from magbot6d.errors import ConfigError
    from magbot6d.experiments.confirm import parse_station_error
    from magbot6d.experiments.docking import SWEEP_OFFSETS, run_docking
    from magbot6d.experiments.docking_report import write_docking_report
    from magbot6d.experiments.docking_trials import INSERTIONS

    if insertion not in INSERTIONS:
        raise ConfigError(f"--insertion {insertion!r}: choose one of {', '.join(INSERTIONS)}")
    plant_obj, ask = _prepare("docking", backend, plc, ip, plant, confirm)
    run_on = execution(workers, ray)
    where = _station(station, plant_obj, plant)
    error = None if station_error is None else parse_station_error(station_error)
    folder = _folder(out_dir, "docking")
    if error is not None and backend != "sim" and insertion != "guarded":
        from magbot6d.experiments.docking import STATION_ERROR_PLANNED_ON_A_MACHINE

        raise ConfigError(STATION_ERROR_PLANNED_ON_A_MACHINE)
    if error is not None and sweep_trials:
        raise ConfigError("--station-error runs the trials at one misplacement, without a sweep; drop --sweep-trials")
    if backend != "sim" and sweep_trials:  # refused before a machine is opened (the study refuses it too)
        from magbot6d.experiments.docking import SWEEP_ON_A_MACHINE

        raise ConfigError(SWEEP_ON_A_MACHINE)
    sweep_trials = (1 if backend == "sim" and error is None else 0) if sweep_trials is None else sweep_trials
    with _where(backend, plant, plant_obj, plc, ip) as machine:
        result = run_docking(
            trials,
            cell=_docking_cell(machine, plant_obj),
            plant=plant_obj,
            station=where,
            seed=seed,
            sweep=SWEEP_OFFSETS if sweep_trials > 0 else {},
            sweep_trials=max(1, sweep_trials),
            ask=ask,
            progress=_progress(not quiet),
            backend_name=backend,
            execution=run_on,
            station_error=error,
            insertion=insertion,
        )
    report = write_docking_report(result, folder)
    metrics = result.to_json()
    if not _record(metrics, report, as_json):
        _print_docking(metrics, report)
    if metrics["stopped"]:  # the machine study ended before its trials: the MagBot's state is unknown
        exit_incomplete(metrics["stopped"], report)


def _print_docking(metrics: DockingJson, report: Path) -> None:
    for kind in ("drop_off", "pick_up"):
        r = metrics[kind]
        f = r["failures"]
        out.print(
            f"{kind.replace('_', '-'):9s} {_rate_text(r)} (paper 10/10)  "
            f"jam {f['jam']}, miss {f['miss']}, fall {f['fall']}"
        )
    agree = metrics.get("agreement")
    out.print(
        f"verdicts from: {metrics['verdict_source']}"
        + (f"; {metrics['stopped']}" if metrics["stopped"] else "")
        + (
            f"; machine verdicts ({metrics['machine_verdict_source']}) agree with the truth in "
            f"{agree['drop_off']['agree']}/{agree['drop_off']['compared']} drop-offs, "
            f"{agree['pick_up']['agree']}/{agree['pick_up']['compared']} pick-ups"
            if agree
            else ""
        )
    )
    for axis, entries in metrics["sweep_summary"].items():
        cells = ", ".join(
            f"{e['offset']:+.2f}: {e['drop_off'][0]}/{e['drop_off'][1]} {e['pick_up'][0]}/{e['pick_up'][1]}"
            for e in sorted(entries, key=lambda e: e["offset"])
        )
        out.print(f"sweep {axis} [{entries[0]['unit']}] (drop-off pick-up): {cells}")
    out.print(f"report: {report}")


@experiment_app.command("application")
@user_errors
def application(
    out_dir: OutOption = None,
    seed: SeedOption = 0,
    trials: Annotated[int, typer.Option("--trials", min=1, max=1000, help="Pick-and-deliver cycles (paper: 10).")] = 10,
    as_json: JsonFlag = False,
    quiet: QuietFlag = False,
    backend: BackendOption = "sim",
    plc: PlcOption = None,
    ip: IpOption = None,
    plant: PlantOpt = None,
    confirm: ConfirmFlag = False,
) -> None:
    """Collect a product from the supply rack and deliver it into the container (paper: 10/10, 4.298 s).

    With --backend ads: the cycles run on the machine; a cycle's time is its executed setpoints times the PLC cycle
    (the plan's duration by construction; the host clock is reported beside it); the PLC does not see the product,
    so delivery is the operator's answer (--confirm) or not verified."""
    from magbot6d.experiments.application import PAPER_CYCLE_S, run_application, write_application_report

    plant_obj, ask = _prepare("application", backend, plc, ip, plant, confirm)
    folder = _folder(out_dir, "application")
    with _where(backend, plant, plant_obj, plc, ip) as machine:
        result = run_application(
            trials,
            backend=machine,
            plant=plant_obj,
            seed=seed,
            ask=ask,
            progress=_progress(not quiet),
            backend_name=backend,
        )
    report = write_application_report(result, folder)
    metrics = result.to_json()
    if not _record(metrics, report, as_json):
        c = metrics["cycle_time_s"]
        if math.isfinite(c["median"]):
            timing = (
                f"cycle {c['median']:.3f} s median, {c['max']:.3f} s max (paper {PAPER_CYCLE_S} s), throughput "
                f"{metrics['throughput_per_min']:.1f} per minute (paper ~14)"
            )
        else:
            timing = "no cycle completed"
        out.print(f"success {_rate_text(metrics)} (paper 10/10), {timing}")
        failed = sum(1 for r in metrics["runs"] if r["success"] is False)
        if failed and not metrics["stopped"]:
            out.print(f"{failed} of {metrics['trials']} cycles failed (measured; the study ran to its end)")
        out.print(f"report: {report}")
    if metrics["stopped"]:  # a machine fault or a plant failure ended the cycles early
        exit_incomplete(metrics["stopped"], report)


@experiment_app.command("reconfiguration")
@user_errors
def reconfiguration(
    out_dir: OutOption = None,
    seed: SeedOption = 0,
    as_json: JsonFlag = False,
    quiet: QuietFlag = False,
    backend: BackendOption = "sim",
    plc: PlcOption = None,
    ip: IpOption = None,
    plant: PlantOpt = None,
    station: StationOption = None,
    confirm: ConfirmFlag = False,
) -> None:
    """The whole story: drop the MagBot at the station, transport on the movers alone, pick the MagBot up.

    With --backend ads: on the machine, each docking step judged as in `experiment docking`; the transport by the
    movers' actual poses at their spots (the workpiece is not sensed)."""
    from magbot6d.experiments.reconfiguration import run_reconfiguration, write_reconfiguration_report

    plant_obj, ask = _prepare("reconfiguration", backend, plc, ip, plant, confirm)
    where = _station(station, plant_obj, plant)
    folder = _folder(out_dir, "reconfiguration")
    with _where(backend, plant, plant_obj, plc, ip) as machine:
        result = run_reconfiguration(
            cell=_docking_cell(machine, plant_obj),
            plant=plant_obj,
            station=where,
            seed=seed,
            ask=ask,
            progress=_progress(not quiet),
            backend_name=backend,
        )
    report = write_reconfiguration_report(result, folder)
    metrics = result.to_json()
    ran = "simulated" if result.truth else "executed on the machine"
    fault = None if result.truth else _machine_fault(metrics)
    if _record(metrics, report, as_json):
        if fault:
            exit_incomplete(fault, report)
        return
    words = {True: "ok", False: "FAILED", None: "not verified"}
    steps: tuple[tuple[Mapping[str, object], str], ...] = (
        (metrics["drop_off"], "drop-off"),
        (metrics["transport"], "transport"),
        (metrics["pick_up"], "pick-up"),
    )
    for step, label in steps:
        success = step.get("success")
        out.print(f"{label:10s} {words[None if success is None else bool(success)]}: {step.get('detail', 'not run')}")
    story = {True: "succeeded", False: "FAILED", None: "not verified"}[metrics["success"]]
    out.print(f"story {story} in {metrics['story_time_s']:.2f} s {ran}")
    out.print(f"report: {report}")
    if fault:
        exit_incomplete(fault, report)


def _machine_fault(metrics: ReconfigurationJson) -> str | None:
    """Why the machine stopped during the story (a fault, not a verdict on the docking), or None."""
    from magbot6d.experiments.docking_verdicts import VERDICT_FAULT

    for step, label in ((metrics["drop_off"], "drop-off"), (metrics["pick_up"], "pick-up")):
        if step.get("verdict_source") == VERDICT_FAULT:
            return f"the {label} stopped: {step.get('detail', '')}"
    detail = metrics["transport"]["detail"]
    return f"the transport stopped: {detail}" if "the machine stopped" in detail else None


@calibrate_app.command("station")
@user_errors
def calibrate_station_command(
    plant: PlantOpt = None,
    station: StationOption = None,
    write: Annotated[
        bool,
        typer.Option(
            "--write", help="Write the measured pose into the --plant file's 'station' table (the rest is kept)."
        ),
    ] = False,
    as_json: JsonFlag = False,
    backend: BackendOption = "sim",
    plc: PlcOption = None,
    ip: IpOption = None,
    station_error: SimStationErrorOption = None,
    seed: SeedOption = 0,
) -> None:
    """Feel where the docking station stands (light contact, the movers' own forces) and, with --write, put it into
    the plant file: a guarded drop-off that also probes across, then a guarded pick-up for the station as felt."""
    from magbot6d.errors import ConfigError
    from magbot6d.experiments.confirm import parse_station_error
    from magbot6d.experiments.runner import clean_json
    from magbot6d.experiments.station_calibration import calibrate_station
    from magbot6d.station_file import write_station

    plant_obj = _prepare("calibrate station", backend, plc, ip, plant, False)[0]
    if write and (plant is None or not Path(plant).is_file()):
        raise ConfigError("--write needs --plant FILE: the plant TOML file to write the measured station into")
    believed = _station(station, plant_obj, plant)
    error = None if station_error is None else parse_station_error(station_error)
    if error is not None and backend != "sim":
        raise ConfigError(
            "--station-error misplaces the simulated station; a machine's station stands where it is mounted, which "
            "is what calibrate station measures: drop --station-error"
        )
    true = None if error is None else believed.offset(*error)
    with _where(backend, plant, plant_obj, plc, ip) as machine:
        result = calibrate_station(
            believed,
            cell=_docking_cell(machine, plant_obj),
            plant=plant_obj,
            true=true,
            seed=seed,
            backend_name=backend,
        )
    metrics = result.to_json()
    metrics["written"] = None
    if write:
        if not result.success or result.measured is None:
            raise ConfigError(
                "the station was not measured (" + result.drop_off.detail + "); nothing was written to " + str(plant)
            )
        assert plant is not None
        write_station(plant, result.measured, comment="measured by magbot6d calibrate station")
        metrics["written"] = str(plant)
    if as_json:
        print(json_text(clean_json(metrics)))
        return
    m = metrics["station_measured"]
    if m is None:
        out.print(f"station not measured: {result.drop_off.detail}")
    else:
        out.print(f"station measured at x {m['x_mm']:.2f} mm, y {m['y_mm']:.2f} mm, yaw {m['yaw_deg']:.3f} deg")
    e = metrics["error_vs_truth"]
    if e is not None:
        out.print(f"vs the simulated station: {e['dx_mm']:+.3f} mm, {e['dy_mm']:+.3f} mm, {e['dyaw_deg']:+.4f} deg")
    out.print(f"written to {metrics['written']}" if metrics["written"] else "not written (add --write --plant FILE)")
