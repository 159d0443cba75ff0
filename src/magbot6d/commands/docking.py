"""``magbot6d experiment docking | application | reconfiguration``: the reconfigurability studies.

Simulated by default (``--backend sim``); on a real machine with ``--backend ads --plc AMS_NET_ID [--ip ADDRESS]``
(:mod:`magbot6d.experiments.machine_docking`: verdicts from what the machine reports, docs/docking.md).
"""

from __future__ import annotations

import json
from datetime import UTC, datetime
from pathlib import Path
from typing import Annotated, Any

import typer

from magbot6d.cli import err, experiment_app, out, user_errors
from magbot6d.commands.experiments import BackendOption, IpOption, PlantOpt, PlcOption

OutOption = Annotated[
    Path | None,
    typer.Option("--out", help="Folder for report.md, plots and metrics.json (default: runs/<name>-<UTC>)."),
]
SeedOption = Annotated[int, typer.Option("--seed", help="Seed of the small random perturbations (placement noise).")]
JsonFlag = Annotated[bool, typer.Option("--json", help="Print one JSON object (the metrics) instead of a summary.")]
QuietFlag = Annotated[bool, typer.Option("--quiet", "--no-progress", help="No progress lines on stderr.")]
StationOption = Annotated[
    str | None,
    typer.Option(
        "--station",
        help="The station's hold point X_MM,Y_MM,YAW_DEG (default 480,600,0, the simulated lab's); on a machine: "
        "where it is mounted.",
        show_default=False,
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


def _prepare(study: str, backend: str, plc: str | None, ip: str | None, plant: str | None, confirm: bool) -> Any:
    """Check the backend choice; the plant and the operator's question callback (None without ``--confirm``).

    ``--confirm`` needs a person on stdin (a terminal): refused here, before anything moves, without one.
    """
    from magbot6d.commands import experiments
    from magbot6d.errors import ConfigError
    from magbot6d.experiments.machine_docking import NOBODY_TO_CONFIRM, operator_confirm
    from magbot6d.experiments.runner import check_backend

    check_backend(backend, study, plc, ip)
    ask = None
    if confirm:
        if backend == "sim":
            raise ConfigError(
                "--confirm asks the operator of a real machine (--backend ads); the simulation measures itself"
            )
        if not experiments._interactive():
            raise ConfigError(f"stdin is not a terminal: {NOBODY_TO_CONFIRM}")
        ask = operator_confirm()
    return experiments._plant(plant), ask


def _station(text: str | None, plant: Any) -> Any:
    from magbot6d.experiments.machine_docking import parse_station
    from magbot6d.motion.docking import DEFAULT_STATION

    return DEFAULT_STATION if text is None else parse_station(text, plant)


def _on_machine(
    study: Any,
    write: Any,
    folder: Path,
    *,
    backend: str,
    plant: str | None,
    plant_obj: Any,
    plc: str | None,
    ip: str | None,
    quiet: bool,
    **options: Any,
) -> Any:
    """Run ``study(backend, ...)`` on the machine, close it and write the report with ``write(metrics, folder)``.

    ``backend``, ``plant`` (--plant), ``plc``, ``ip``, ``quiet``: the command's options; ``plant_obj`` the loaded
    plant; ``options`` go to ``study``. Returns the metrics and the report path.
    """
    from contextlib import closing

    from magbot6d.commands.experiments import _open_machine

    with closing(_open_machine(backend, plant, plant_obj, plc, ip)) as opened:
        metrics = study(opened, plant=plant_obj, progress=_progress(not quiet), backend_name=backend, **options)
    return metrics, write(metrics, folder)


def _rate_text(rate: dict[str, Any]) -> str:
    """``3/3`` or, where some trials were not verified, ``not verified (1 of 3)``."""
    if rate["success"] is None:
        return f"not verified ({rate.get('unverified', '?')} of {rate['trials']})"
    return f"{rate['success']}/{rate['trials']}"


def _folder(out_dir: Path | None, name: str) -> Path:
    if out_dir is not None:
        return out_dir
    return Path("runs") / f"{name}-{datetime.now(UTC).strftime('%Y%m%d-%H%M%S')}"


def _record(metrics: dict[str, Any], report: Path, as_json: bool) -> bool:
    """Put the report's path into ``metrics``; with ``as_json`` print them as one JSON object and return True."""
    from magbot6d.experiments.runner import clean_json

    metrics["report"] = str(report)
    if as_json:
        print(json.dumps(clean_json(metrics)))
    return as_json


def _progress(enabled: bool) -> Any:
    if not enabled:
        return None
    return lambda line: err.print(f"[dim]{line}[/]")


@experiment_app.command("docking")
@user_errors
def docking(
    out_dir: OutOption = None,
    seed: SeedOption = 0,
    trials: Annotated[int, typer.Option("--trials", min=1, help="Drop-offs and pick-ups each (paper: 10).")] = 10,
    sweep_trials: Annotated[
        int | None,
        typer.Option(
            "--sweep-trials",
            min=0,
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
) -> None:
    """Drop the MagBot off at the station and pick it up again (10/10 in the paper), then sweep misplacements (sim).

    With --backend ads: drop-offs and pick-ups on the machine, judged by the load transfer (controller z forces),
    the operator (--confirm) or not at all; no sweep."""
    from magbot6d.errors import ConfigError

    plant_obj, ask = _prepare("docking", backend, plc, ip, plant, confirm)
    where = _station(station, plant_obj)
    folder = _folder(out_dir, "docking")
    if backend != "sim":
        from magbot6d.experiments.machine_docking import run_machine_docking, write_machine_docking_report

        if sweep_trials:
            raise ConfigError(
                "--sweep-trials > 0 needs the station moved by known offsets between trials, which on a machine a "
                "person has to do: drop --sweep-trials (no sweep on --backend ads) and run once per placement with "
                "--station X_MM,Y_MM,YAW_DEG instead"
            )
        metrics, report = _on_machine(
            run_machine_docking,
            write_machine_docking_report,
            folder,
            backend=backend,
            plant=plant,
            plant_obj=plant_obj,
            plc=plc,
            ip=ip,
            quiet=quiet,
            trials=trials,
            station=where,
            ask=ask,
            seed=seed,
        )
    else:
        from magbot6d.experiments.docking import SWEEP_OFFSETS, run_docking, write_docking_report

        sweep_trials = 1 if sweep_trials is None else sweep_trials
        sweep = SWEEP_OFFSETS if sweep_trials > 0 else {}
        metrics = run_docking(
            trials,
            plant=plant_obj,
            station=where,
            seed=seed,
            sweep=sweep,
            sweep_trials=max(1, sweep_trials),
            progress=_progress(not quiet),
        )
        report = write_docking_report(metrics, folder)
    if _record(metrics, report, as_json):
        return
    for kind in ("drop_off", "pick_up"):
        r = metrics[kind]
        f = r["failures"]
        out.print(
            f"{kind.replace('_', '-'):9s} {_rate_text(r)} (paper 10/10)  "
            f"jam {f['jam']}, miss {f['miss']}, fall {f['fall']}"
        )
    if metrics.get("verdict_source"):
        out.print(
            f"verdicts from: {metrics['verdict_source']}" + (f"; {metrics['stopped']}" if metrics["stopped"] else "")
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
    trials: Annotated[int, typer.Option("--trials", min=1, help="Pick-and-deliver cycles (paper: 10).")] = 10,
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
    from magbot6d.experiments.application import PAPER_CYCLE_S

    plant_obj, ask = _prepare("application", backend, plc, ip, plant, confirm)
    folder = _folder(out_dir, "application")
    if backend != "sim":
        from magbot6d.experiments.machine_docking import run_machine_application, write_machine_application_report

        metrics, report = _on_machine(
            run_machine_application,
            write_machine_application_report,
            folder,
            backend=backend,
            plant=plant,
            plant_obj=plant_obj,
            plc=plc,
            ip=ip,
            quiet=quiet,
            trials=trials,
            ask=ask,
            seed=seed,
        )
    else:
        from magbot6d.experiments.application import run_application, write_application_report

        metrics = run_application(trials, plant=plant_obj, seed=seed, progress=_progress(not quiet))
        report = write_application_report(metrics, folder)
    if _record(metrics, report, as_json):
        return
    c = metrics["cycle_time_s"]
    out.print(
        f"success {_rate_text(metrics)} (paper 10/10), cycle {c['median']:.3f} s median, "
        f"{c['max']:.3f} s max (paper {PAPER_CYCLE_S} s), throughput {metrics['throughput_per_min']:.1f} per minute "
        "(paper ~14)"
    )
    out.print(f"report: {report}")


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
    plant_obj, ask = _prepare("reconfiguration", backend, plc, ip, plant, confirm)
    where = _station(station, plant_obj)
    folder = _folder(out_dir, "reconfiguration")
    if backend != "sim":
        from magbot6d.experiments.machine_docking import (
            run_machine_reconfiguration,
            write_machine_reconfiguration_report,
        )

        metrics, report = _on_machine(
            run_machine_reconfiguration,
            write_machine_reconfiguration_report,
            folder,
            backend=backend,
            plant=plant,
            plant_obj=plant_obj,
            plc=plc,
            ip=ip,
            quiet=quiet,
            station=where,
            ask=ask,
            seed=seed,
        )
        ran = "executed on the machine"
    else:
        from magbot6d.experiments.reconfiguration import run_reconfiguration, write_reconfiguration_report

        metrics, logs = run_reconfiguration(plant=plant_obj, station=where, seed=seed)
        report = write_reconfiguration_report(metrics, logs, folder)
        ran = "simulated"
    if _record(metrics, report, as_json):
        return
    words = {True: "ok", False: "FAILED", None: "not verified"}
    for key, label in (("drop_off", "drop-off"), ("transport", "transport"), ("pick_up", "pick-up")):
        step = metrics[key]
        success = step.get("success")
        out.print(f"{label:10s} {words[None if success is None else bool(success)]}: {step.get('detail', 'not run')}")
    story = {True: "succeeded", False: "FAILED", None: "not verified"}[metrics["success"]]
    out.print(f"story {story} in {metrics['story_time_s']:.2f} s {ran}")
    out.print(f"report: {report}")
