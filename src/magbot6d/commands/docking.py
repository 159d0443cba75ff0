"""``magbot6d experiment docking | application | reconfiguration``: the reconfigurability studies, simulated."""

from __future__ import annotations

import json
from datetime import UTC, datetime
from pathlib import Path
from typing import Annotated, Any

import typer

from magbot6d.cli import err, experiment_app, out, user_errors

OutOption = Annotated[
    Path | None,
    typer.Option("--out", help="Folder for report.md, plots and metrics.json (default: runs/<name>-<UTC>)."),
]
SeedOption = Annotated[int, typer.Option("--seed", help="Seed of the small random perturbations (placement noise).")]
JsonFlag = Annotated[bool, typer.Option("--json", help="Print one JSON object (the metrics) instead of a summary.")]
QuietFlag = Annotated[bool, typer.Option("--quiet", "--no-progress", help="No progress lines on stderr.")]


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
        int, typer.Option("--sweep-trials", min=0, help="Trials per misplacement of the sweep (0: no sweep).")
    ] = 1,
    as_json: JsonFlag = False,
    quiet: QuietFlag = False,
) -> None:
    """Drop the MagBot off at the station and pick it up again (10/10 in the paper), then sweep misplacements."""
    from magbot6d.experiments.docking import SWEEP_OFFSETS, run_docking, write_docking_report

    sweep = SWEEP_OFFSETS if sweep_trials > 0 else {}
    metrics = run_docking(
        trials, seed=seed, sweep=sweep, sweep_trials=max(1, sweep_trials), progress=_progress(not quiet)
    )
    report = write_docking_report(metrics, _folder(out_dir, "docking"))
    if _record(metrics, report, as_json):
        return
    for kind in ("drop_off", "pick_up"):
        r = metrics[kind]
        f = r["failures"]
        out.print(
            f"{kind.replace('_', '-'):9s} {r['success']}/{r['trials']} (paper 10/10)  "
            f"jam {f['jam']}, miss {f['miss']}, fall {f['fall']}"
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
) -> None:
    """Collect a product from the supply rack and deliver it into the container (paper: 10/10, 4.298 s)."""
    from magbot6d.experiments.application import PAPER_CYCLE_S, run_application, write_application_report

    metrics = run_application(trials, seed=seed, progress=_progress(not quiet))
    report = write_application_report(metrics, _folder(out_dir, "application"))
    if _record(metrics, report, as_json):
        return
    c = metrics["cycle_time_s"]
    out.print(
        f"success {metrics['success']}/{metrics['trials']} (paper 10/10), cycle {c['median']:.3f} s median, "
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
) -> None:
    """The whole story: drop the MagBot at the station, transport on the movers alone, pick the MagBot up."""
    from magbot6d.experiments.reconfiguration import run_reconfiguration, write_reconfiguration_report

    metrics, logs = run_reconfiguration(seed=seed)
    report = write_reconfiguration_report(metrics, logs, _folder(out_dir, "reconfiguration"))
    if _record(metrics, report, as_json):
        return
    for key, label in (("drop_off", "drop-off"), ("transport", "transport"), ("pick_up", "pick-up")):
        step = metrics[key]
        out.print(f"{label:10s} {'ok' if step['success'] else 'FAILED'}: {step.get('detail', '')}")
    out.print(f"story {'succeeded' if metrics['success'] else 'FAILED'} in {metrics['story_time_s']:.2f} s simulated")
    out.print(f"report: {report}")
