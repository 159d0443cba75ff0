"""The accuracy study's ``report.md`` and plots, one report for every backend (its arms' columns side by side)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from magbot6d.experiments.accuracy_results import AccuracyMetrics, figure, ratio
from magbot6d.kinematics import AXES
from magbot6d.motion.run import RunRecord

if TYPE_CHECKING:
    from magbot6d.experiments.accuracy import Protocol
    from magbot6d.experiments.accuracy_arms import Arm
    from magbot6d.experiments.tracking import ErrorFigure

SIMULATION_SETUP = (
    "Single-axis rows: the swept axis' mean absolute error ± std over the sweeps (mover set velocity 0.5 m/s, "
    "20 deg/s); multi-axis rows: the 3D position error norm (circle, helix) or the angle error norm (tilt). "
    "*Ideal*: the nominal simulation. *Hardware-like*: the same with the imperfections of "
    "`magbot6d.experiments.hardware_like` (tilt play per belt stage, two belts for α and one for β, end-stop "
    "compliance, mover lag, mover position and flight-height noise). Control parameter set 1, 1 ms cycle; the "
    "movers get position, velocity and acceleration setpoints as from the paper's PLC (no MagBot wrench "
    "feed-forward)."
)


def _fmt(r: ErrorFigure) -> str:
    return f"{r['mae']:.4f} ± {r['std']:.4f} {r['unit']}"


def write_report(
    out_dir: Path,
    metrics: AccuracyMetrics,
    records: dict[str, dict[str, RunRecord]],
    protocol: Protocol,
    arms: Sequence[Arm],
) -> None:
    """Write ``report.md`` and one set-vs-actual plot per arm and row into ``out_dir``."""
    from magbot6d.experiments.accuracy import AXIS_KEY, ORDERING_MARGIN, ROW_TITLES
    from magbot6d.experiments.machine import PLATFORM_SOURCE, PLATFORM_SOURCE_NOTE
    from magbot6d.report import markdown_table, plot_set_vs_actual, write_markdown

    mover_fk = metrics["platform_source"] == PLATFORM_SOURCE
    compared = [a for a in arms if a.kind != "model"]
    headers = ["Row", "kind"]
    headers += [a.title + (" (mover FK)" if mover_fk else "") for a in arms]
    headers += ["Paper (hardware)", *(f"{a.title} / paper" for a in compared), "record"]
    table = []
    for name, row in metrics["rows"].items():
        kind = "single" if name in protocol.single else "multi (not fitted)" if "profile" in metrics else "multi"
        folders = [name if len(arms) == 1 else f"{a.label}/{name}" for a in arms]
        table.append(
            [
                ROW_TITLES[name],
                kind,
                *(_fmt(figure(row, a.label)) for a in arms),
                _fmt(figure(row, "paper")),
                *(f"{ratio(row, f'{a.label}_over_paper'):.2f}" for a in compared),
                ", ".join(f"`{f}/{Path(metrics['records'][f]).name}`" for f in folders),
            ]
        )
    plots = []
    for arm in arms:
        for name, record in records[arm.label].items():
            file = f"{arm.label}_{name}.png"
            axes = [name] if name in AXIS_KEY else list(AXES[:3] if name != "tilt_cos_sin" else AXES[3:5])
            plot_set_vs_actual(record, out_dir / file, title=f"{ROW_TITLES[name]} ({arm.label})", axes=axes)
            plots.append(f"![{arm.label} {name}]({file})")
    order_rows = []
    labels = ["paper", *(a.label for a in arms)]
    for key in metrics["orderings"]["paper"]:
        cells = []
        for label in labels:
            o = metrics["orderings"][label].get(key)
            cells.append("" if o is None else f"{'yes' if o['holds'] else 'no'} ({o['ratio']:.2f})")
        order_rows.append([key, *cells])
    setup = f"Plant `{metrics['plant']}`, seed {metrics['seed']}, backend `{metrics['backend']}`" + (
        " (quick protocol)" if metrics["quick"] else ""
    )
    setup += ". " + " ".join(f"*{a.title}*: {a.setup}." for a in arms)
    if "profile" in metrics:
        setup += " " + SIMULATION_SETUP
    sections = [("Setup", setup)]
    if "profile" in metrics:
        sections.append(("Hardware-like profile", _profile_text(metrics)))
    if metrics["backend"] != "sim":
        source = (
            "**Platform pose: forward kinematics of the measured movers (`platform_source: mover_fk`).** "
            + PLATFORM_SOURCE_NOTE
            + ". These figures show how well the movers follow their setpoints, seen through the kinematics."
            if mover_fk
            else "Platform pose measured by the backend."
        )
        sections.append(("Platform pose source", source))
    sections += [
        ("Accuracy (mean abs. error ± std)", markdown_table(headers, table)),
        (
            "Orderings",
            f"Holds when the worse row's MAE is at least {ORDERING_MARGIN:.2f} times the better one's (ratio in "
            "brackets).\n\n" + markdown_table(["ordering", *(["paper"] + [a.title for a in arms])], order_rows),
        ),
    ]
    if mover_fk:
        sections.append(
            (
                "The paper's figures",
                "Record the platform with motion capture during the runs, add its poses as `<axis>_meas_<unit>` "
                "columns (x, y, z in mm; alpha, beta, gamma in deg) to each `record.csv` by time, and run "
                "`magbot6d analyze accuracy ROW/record.csv` (docs/experiments.md, File formats).",
            )
        )
    sections.append(("Set vs actual", "\n\n".join(plots)))
    title = "magbot6d experiment accuracy" + ("" if metrics["backend"] == "sim" else " (machine)")
    write_markdown(out_dir / "report.md", title, sections)


def _profile_text(metrics: AccuracyMetrics) -> str:
    from magbot6d.report import markdown_table

    prof = metrics["profile"]["readable"]
    ident = metrics["identification"]
    ident_text = (
        "Parameters as stored in `magbot6d.experiments.hardware_like.IDENTIFIED` (identified earlier with "
        "`magbot6d experiment accuracy --identify`; docs/experiments.md)."
        if ident is None
        else (
            f"Identified in this run: {ident['evaluations']} evaluations, {ident['seconds']:.0f} s, cost "
            f"{ident['cost']:.4f}.\n\n"
            + markdown_table(
                ["axis", "fit (shortened protocol)", "paper", "ratio"],
                [
                    [a, f"{v['fit']:.4f}", f"{v['paper']:.4f}", f"{v['ratio']:.2f}"]
                    for a, v in ident["single_axis"].items()
                ],
            )
        )
    )
    return (
        f"mover lag {prof['mover_lag_ms']:.3f} ms, mover x-y noise {prof['mover_noise_mm']:.4f} mm, flight-height "
        f"noise {prof['mover_z_noise_mm']:.4f} mm, play {prof['belt_play_deg']:.3f} deg per belt "
        f"(α {prof['alpha_play_deg']:.3f} deg, β {prof['beta_play_deg']:.3f} deg).\n\n" + ident_text
    )
