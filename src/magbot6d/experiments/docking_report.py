"""Reports of the docking study (:mod:`magbot6d.experiments.docking`): one writer for every backend.

Sections by what was measured: the result and the machine verdicts always; where the simulation's ground truth
was known, its per-trial measurements, how often the machine verdicts agreed with it and the robustness sweep;
on a machine the z forces (``load.png``) and what it cannot measure.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from numbers import Real
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from magbot6d.cell.record import Record
from magbot6d.files import save_figure

if TYPE_CHECKING:
    from magbot6d.experiments.docking import DockingResult
    from magbot6d.experiments.docking_results import DockingJson, SweepEntry, SweepRow, TrialJson
    from magbot6d.experiments.docking_verdicts import VerdictJson


def sweep_summary(rows: Sequence[SweepRow]) -> dict[str, list[SweepEntry]]:
    """Per axis and offset of the sweep: [successes, trials] of drop-offs and pick-ups."""
    out: dict[str, list[SweepEntry]] = {}
    for row in rows:
        entry = next((e for e in out.setdefault(row["axis"], []) if e["offset"] == row["offset_display"]), None)
        if entry is None:
            entry = {"offset": row["offset_display"], "unit": row["unit"], "drop_off": [0, 0], "pick_up": [0, 0]}
            out[row["axis"]].append(entry)
        for trial, count in ((row["drop_off"], entry["drop_off"]), (row["pick_up"], entry["pick_up"])):
            if trial is not None:
                count[1] += 1
                count[0] += int(bool(trial["success"]))
    return out


def plot_sweep(metrics: DockingJson, path: Path) -> Path:
    """Success rate against station misplacement, one panel per axis."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    summary = metrics["sweep_summary"]
    axes = [a for a in ("x", "y", "yaw") if a in summary]
    fig = Figure(figsize=(4.0 * max(1, len(axes)), 3.4), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.subplots(1, max(1, len(axes)), squeeze=False)[0]
    for ax, axis in zip(grid, axes, strict=False):
        rows = sorted(summary[axis], key=lambda e: e["offset"])
        xs = [e["offset"] for e in rows]
        styles: tuple[tuple[Literal["drop_off", "pick_up"], str], ...] = (("drop_off", "o-"), ("pick_up", "s--"))
        for kind, style in styles:
            rate = [100.0 * e[kind][0] / e[kind][1] if e[kind][1] else math.nan for e in rows]
            ax.plot(xs, rate, style, label=kind.replace("_", "-"))
        unit = rows[0]["unit"] if rows else ""
        ax.set_xlabel(f"station offset {axis} [{unit}]")
        ax.set_ylabel("success [%]")
        ax.set_ylim(-5, 105)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
    fig.suptitle("Docking success vs station misplacement (planner believes the nominal pose)")
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=90)
    return path


def plot_load(records: Sequence[tuple[str, Record]], path: Path) -> Path | None:
    """Each mover's controller z force over the manoeuvres in ``records``, phases marked (None: no wrenches)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    shown = [(label, r) for label, r in records if r.wrench is not None and label in ("drop-off", "pick-up")]
    if not shown:
        return None
    fig = Figure(figsize=(5.5 * len(shown), 3.4), layout="constrained")
    FigureCanvasAgg(fig)
    for ax, (label, record) in zip(fig.subplots(1, len(shown), squeeze=False)[0], shown, strict=True):
        assert record.wrench is not None
        t = record.time - record.time[0]
        for i in range(2):
            ax.plot(t, record.wrench[:, i, 2], lw=0.9, label=f"mover {i + 1}")
        for seg in record.plan.phases:
            if seg.start < len(t):
                ax.axvline(t[seg.start], color="0.85", lw=0.6)
                ax.text(
                    t[seg.start], 0.99, seg.name, rotation=90, va="top", fontsize=6, transform=ax.get_xaxis_transform()
                )
        ax.set_title(label)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("controller z force [N]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=90)
    return path


def cell(value: object, digits: int = 2) -> str:
    """A number (or list of numbers) for a table; ``-`` for None or non-finite."""
    if value is None:
        return "-"
    if isinstance(value, list):
        return ", ".join(cell(v, digits) for v in value)
    if not isinstance(value, Real):
        raise TypeError(f"a table cell takes a number, a list of numbers or None, got {value!r}")
    return f"{value:.{digits}f}" if math.isfinite(value) else "-"


def result_word(run: TrialJson | VerdictJson) -> str:
    if run["success"] is None:
        return "not verified"
    return "ok" if run["success"] else str(run.get("failure") or "FAIL")


TRIAL_HEADERS = (
    "manoeuvre",
    "result",
    "verdict from",
    "max following error in contact [mm]",
    "z force before [N] (m1, m2)",
    "z force after [N]",
    "change [N]",
    "expected share [N]",
    "detail",
)


def trial_rows(kind: str, runs: Sequence[TrialJson], numbered: bool = True) -> list[list[str]]:
    """The machine-verdict table's rows of ``runs`` (trial JSON)."""
    rows = []
    for i, t in enumerate(runs, start=1):
        m = t["metrics"]
        machine = t.get("machine") or t
        rows.append(
            [
                kind.replace("_", "-") + (f" {i}" if numbered else ""),
                result_word(machine),
                machine["verdict_source"],
                cell(m.get("max_contact_following_error_mm"), 3),
                cell(m.get("z_force_before_N")),
                cell(m.get("z_force_after_N")),
                cell(m.get("z_force_change_N")),
                cell(m.get("expected_share_N")),
                machine["detail"],
            ]
        )
    return rows


def criteria_text(metrics: Mapping[str, Any]) -> str:
    """The machine verdicts' criteria in words."""
    c = metrics["criteria"]
    return (
        f"Jam: the plant stopped, or a mover following error above {c['jam_following_error'] * 1e3:.1f} mm in a "
        f"contact phase. Load transfer: each mover's mean controller z force over the last "
        f"{c['load_window_s'] * 1e3:.0f} ms of a {c['settle_s'] * 1e3:.0f} ms dwell at rest before and after the "
        f"manoeuvre must drop (drop-off) or rise (pick-up) by at least {(1 - c['load_share_tolerance']) * 100:.0f} % "
        f"of the MagBot's weight share, {c['expected_share_N']:.2f} N per mover (half the plant's MagBot mass "
        "times g); less is a miss. The movers cannot tell a MagBot that fell from one never taken up (both: a miss)."
    )


def truth_criteria_text(c: Mapping[str, float]) -> str:
    """The ground truth's criteria in words."""
    from magbot6d.experiments.docking import TEST_ACCELERATION, TEST_SPEED

    rest = f"{c['rest_position'] * 1e3:.1f} mm / {math.degrees(c['rest_angle']):.1f} deg"
    follow = f"{c['follow_position'] * 1e3:.1f} mm / {math.degrees(c['follow_angle']):.1f} deg"
    return (
        f"Drop-off: pins out, platform within {rest} of the true hold pose, speed below "
        f"{c['rest_speed'] * 1e3:.1f} mm/s, and the MagBot moves less than {c['free_shift'] * 1e3:.2f} mm while "
        "the movers back off 80 mm and return. Pick-up: both pins in, and in a test move (50 mm x, -120 mm y, "
        f"-30 mm z, 8 deg gamma and back, {TEST_SPEED} m/s, {TEST_ACCELERATION} m/s^2) the platform stays within "
        f"{follow} of the FK of the actual movers. Jam: the plant stopped (the simulation's following-error guard), "
        f"or in a contact phase a station force above {c['jam_force']:.0f} N held for "
        f"{c['jam_force_duration'] * 1e3:.0f} ms or a mover following error above "
        f"{c['jam_following_error'] * 1e3:.1f} mm. Miss: a pin did not release / snap in, or the MagBot is off the "
        f"hold pose. Fall: platform more than {c['fall_drop'] * 1e3:.0f} mm below the hold height or tilted more "
        f"than {math.degrees(c['fall_tilt']):.0f} deg."
    )


def _truth_sections(metrics: DockingJson, plot: Path | None) -> list[tuple[str, str]]:
    from magbot6d.report import markdown_table

    details = []
    for kind in ("drop_off", "pick_up"):
        for i, t in enumerate(metrics[kind]["runs"], start=1):
            m = t["metrics"]
            machine = t["machine"]
            details.append(
                [
                    kind.replace("_", "-"),
                    i,
                    result_word(t),
                    result_word(machine) if machine else "-",
                    cell(m.get("max_station_force_N"), 1),
                    cell(m.get("max_contact_following_error_mm"), 3),
                    cell(m.get("rest_position_error_mm"), 3),
                    cell(m.get("free_move_shift_mm"), 4),
                    cell(m.get("follow_position_error_mm"), 4),
                    f"{t['duration_s']:.2f}",
                ]
            )
    detail_table = markdown_table(
        [
            "manoeuvre",
            "#",
            "truth",
            "machine verdict",
            "max station force [N]",
            "max following error in contact [mm]",
            "rest pose error [mm]",
            "MagBot shift, movers alone [mm]",
            "test move platform vs FK [mm]",
            "duration [s]",
        ],
        details,
    )
    agree = metrics["agreement"]
    agreement_rows = (
        []
        if agree is None
        else [
            [kind.replace("_", "-"), f"{a['agree']}/{a['compared']}"]
            for kind, a in (("drop_off", agree["drop_off"]), ("pick_up", agree["pick_up"]))
        ]
    )
    sections = [
        ("Ground truth criteria", truth_criteria_text(metrics["criteria"])),
        ("Trials", detail_table),
        (
            "Machine verdicts vs ground truth",
            "What a machine would have said (from the record alone: stops, following errors, the load transfer in "
            "the controllers' z forces) against the simulation's truth, over the trials and the sweep:\n\n"
            + markdown_table(["manoeuvre", "agree / compared"], agreement_rows),
        ),
    ]
    summary = metrics["sweep_summary"]
    if summary:
        sweep_rows = [
            [
                axis,
                f"{e['offset']:+.2f} {e['unit']}",
                f"{e['drop_off'][0]}/{e['drop_off'][1]}",
                f"{e['pick_up'][0]}/{e['pick_up'][1]}",
            ]
            for axis, entries in summary.items()
            for e in sorted(entries, key=lambda e: e["offset"])
        ]
        failures = [
            [
                r["axis"],
                f"{r['offset_display']:+.2f} {r['unit']}",
                kind.replace("_", "-"),
                t["failure"],
                t["detail"],
            ]
            for r in metrics["sweep"]
            for kind, t in (("drop_off", r["drop_off"]), ("pick_up", r["pick_up"]))
            if t is not None and not t["success"]
        ]
        sections.append(
            (
                "Robustness: station misplacement",
                markdown_table(["axis", "offset", "drop-off", "pick-up"], sweep_rows)
                + (f"\n\n![sweep]({plot.name})" if plot else ""),
            )
        )
        sections.append(
            (
                "Failures in the sweep",
                markdown_table(["axis", "offset", "manoeuvre", "failure", "detail"], failures) if failures else "none",
            )
        )
    return sections


def setup_text(metrics: Mapping[str, Any]) -> str:
    """Backend, plant, station and where the verdicts come from."""
    station = metrics.get("station")
    where = (
        f", station at ({station['x_mm']:.1f}, {station['y_mm']:.1f}) mm, {station['yaw_deg']:.2f} deg (as given)"
        if station
        else ""
    )
    source = {
        "simulation_truth": "the simulation's ground truth (pins, station forces, the platform's true pose); the "
        "machine verdicts are computed beside it",
        "load_transfer": "the load transfer: each mover's controller z force at rest before and after a manoeuvre",
        "operator": "the operator's answers (--confirm)",
        "none": "nothing: the success of a step is not verified (no controller wrenches, no --confirm)",
    }[metrics["verdict_source"]]
    stopped = f"\n\n**{metrics['stopped']}.**" if metrics.get("stopped") else ""
    return (
        f"Backend `{metrics['backend']}`, plant `{metrics['plant']}`{where}. Verdicts from {source}; a jam from a "
        "plant stop or a mover following error in a contact phase." + stopped
    )


def not_measured(metrics: Mapping[str, Any], extra: Sequence[str] = ()) -> str:
    return "\n".join(f"- {line}" for line in [*metrics.get("not_measured", []), *extra])


def write_docking_report(result: DockingResult | DockingJson, out_dir: Path) -> Path:
    """``report.md``, ``metrics.json``, ``sweep.png`` (with a sweep) and ``load.png`` (first trial's z forces,
    where the backend reports them) in ``out_dir``."""
    from magbot6d.experiments.runner import write_json
    from magbot6d.report import markdown_table, write_markdown

    if isinstance(result, dict):
        metrics, records = result, []
    else:
        metrics, records = result.to_json(), result.records
    out_dir.mkdir(parents=True, exist_ok=True)
    truth = metrics["verdict_source"] == "simulation_truth"
    plot = plot_sweep(metrics, out_dir / "sweep.png") if truth else None
    load = plot_load(records, out_dir / "load.png")
    write_json(out_dir / "metrics.json", metrics)
    rows = []
    for kind in ("drop_off", "pick_up"):
        r = metrics[kind]
        f = r["failures"]
        done = "-" if r["success"] is None else r["success"]
        rows.append(
            [kind.replace("_", "-"), f"{done}/{r['trials']}", r["unverified"], f["jam"], f["miss"], f["fall"], "10/10"]
        )
    where = "simulated" if truth else "machine"
    headline = markdown_table(["manoeuvre", where, "not verified", "jam", "miss", "fall", "paper (hardware)"], rows)
    noise = metrics.get("placement_noise")
    if noise:
        headline += (
            f"\n\nStation placement noise per trial (seed {metrics['seed']}): {noise['xy_mm']:.2f} mm (x, y) and "
            f"{noise['yaw_deg']:.3f} deg (yaw), one standard deviation; the start pose varies by +-5 mm, +-1 deg."
        )
    else:
        headline += (
            f"\n\n{metrics['trials_requested']} trial(s) requested; no station sweep on a machine (a person would "
            "have to move the station between trials)."
        )
    machine_rows = [row for kind in ("drop_off", "pick_up") for row in trial_rows(kind, metrics[kind]["runs"])]
    sections: list[tuple[str, str]] = [
        ("Setup", setup_text(metrics)),
        ("Result", headline),
        ("Machine verdict criteria", criteria_text(metrics)),
        ("Machine verdicts", markdown_table(TRIAL_HEADERS, machine_rows)),
    ]
    if truth:
        sections += _truth_sections(metrics, plot)
    else:
        sections.append(("Not measured", not_measured(metrics)))
    if load is not None:
        sections.append(("Load (first trial)", f"![z forces]({load.name})"))
    return write_markdown(out_dir / "report.md", "Docking: drop-off and pick-up", sections)
