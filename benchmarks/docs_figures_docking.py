"""How ``benchmarks/docs_figures.py`` writes the docking, application and reconfiguration figures of
docs/docking.md from the stored results of the studies and benchmarks behind them. Every number is read from a
result."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

from docs_figures_stamp import Results, Saved, stamp

KINDS = ("drop_off", "pick_up")


def _span(values: Iterable[float | None], digits: int, unit: str = "") -> str:
    """``a-b unit`` over the values that are there (one value: ``a unit``), or ``-``."""
    present = [v for v in values if v is not None]
    if not present:
        return "-"
    lo, hi = min(present), max(present)
    text = f"{lo:.{digits}f}" if f"{lo:.{digits}f}" == f"{hi:.{digits}f}" else f"{lo:.{digits}f}-{hi:.{digits}f}"
    return f"{text} {unit}".rstrip()


def _largest(values: Iterable[float | None]) -> float:
    return max(v for v in values if v is not None)


def _rate(part: dict[str, Any]) -> str:
    return f"{part['success']}/{part['trials']}"


def _metric(runs: Sequence[dict[str, Any]], key: str) -> list[float | None]:
    """The metric ``key`` of every run (a per-mover list counts as its values)."""
    out: list[float | None] = []
    for r in runs:
        value = r["metrics"].get(key)
        out.extend(value if isinstance(value, list) else [value])
    return out


def _minutes(saved: Saved) -> str:
    seconds = saved["meta"]["wall_s"]
    return f"{seconds / 60:.1f} min" if seconds >= 90 else f"{seconds:.0f} s"


def _load(saved: Saved) -> str:
    meta = saved["meta"]
    return f"load {meta['load_average']:.0f}-{meta['load_average_end']:.0f}"


def docking_times(results: Results) -> str:
    """The commands of the page with the wall time of their last measured run here."""
    rows = [
        (
            "`magbot6d experiment docking`",
            "10 drop-offs + 10 pick-ups, then success vs station misplacement in x, y, yaw",
            results["docking"],
        ),
        (
            "`magbot6d experiment application`",
            "10 rack-to-container cycles: success, cycle time, throughput",
            results["application"],
        ),
        (
            "`magbot6d experiment reconfiguration`",
            "drop-off, transport on the movers alone, pick-up, in one story",
            results["reconfiguration"],
        ),
        (
            "`magbot6d calibrate station [--plant FILE --write]`",
            "feel where the station stands; write it into the plant file's `[station]`",
            results["calibrate_station_a"],
        ),
    ]
    lines = ["| command | what | wall time of the run this page shows (its command; machine load) |", "|---|---|---|"]
    for command, what, saved in rows:
        lines.append(f"| {command} | {what} | {_minutes(saved)} (`{saved['meta']['command']}`; {_load(saved)}) |")
    return "\n\n" + "\n".join(lines) + "\n\n"


def docking_nominal(results: Results) -> str:
    """The nominal study: successes next to the paper's, per-trial measurements, the machine verdicts' agreement."""
    data = results["docking"]["result"]
    drops, picks = data["drop_off"]["runs"], data["pick_up"]["runs"]
    noise = data["placement_noise"] or {"xy_mm": 0.0, "yaw_deg": 0.0}
    agree = data["agreement"] or {}
    nominal_agree = sum(1 for r in drops + picks if r.get("agree"))
    change = _metric(drops + picks, "z_force_change_N")
    magnitudes = [abs(c) for c in change if c is not None]
    lines = [
        f"Seed {data['seed']}; station placement noise {noise['xy_mm']:.2f} mm, {noise['yaw_deg']:.2f} deg per trial:",
        "",
        "| | simulated | paper (hardware) |",
        "|---|---|---|",
        f"| drop-off | {_rate(data['drop_off'])} | {_rate(data['paper']['drop_off'])} |",
        f"| pick-up | {_rate(data['pick_up'])} | {_rate(data['paper']['pick_up'])} |",
        "",
        f"Per trial: largest station force {_span(_metric(drops + picks, 'max_station_force_N'), 0, 'N')}, rest "
        f"{_span(_metric(drops, 'rest_position_error_mm'), 2, 'mm')} from the hold pose "
        f"({_span(_metric(drops, 'rest_z_below_hold_mm'), 2, 'mm')} low), MagBot shift while the "
        f"movers move alone {_span(_metric(drops, 'free_move_shift_mm'), 2, 'mm')}, pick-up test move "
        f"{_span(_metric(picks, 'follow_position_error_mm'), 2, 'mm')} vs FK. The machine verdicts beside the truth "
        f"(load transfer: each mover's z force changes by {_span(magnitudes, 2, 'N')} against the "
        f"{data['expected_share_N']:.2f} N share) agree with it in {nominal_agree} of the {len(drops + picks)} "
        f"nominal trials, and over trials and sweep in {_agree(agree, 'drop_off')} drop-offs and "
        f"{_agree(agree, 'pick_up')} pick-ups. ({stamp(results['docking'])})",
    ]
    return "\n\n" + "\n".join(lines) + "\n\n"


def _agree(agree: dict[str, Any], kind: str) -> str:
    counts = agree.get(kind) or {}
    return f"{counts.get('agree', 0)}/{counts.get('compared', 0)}"


def _offset(value: float) -> str:
    return "0" if value == 0 else f"{value:+g}"


def docking_sweep(results: Results) -> str:
    """The study's misplacement sweep: successes per axis and offset."""
    summary = results["docking"]["result"]["sweep_summary"]
    out = []
    for axis in ("x", "y", "yaw"):
        entries = sorted(summary.get(axis, []), key=lambda e: e["offset"])
        if not entries:
            continue
        unit = entries[0]["unit"]
        header = f"| {axis} [{unit}] | " + " | ".join(_offset(e["offset"]) for e in entries) + " |"
        cells = " | ".join(
            f"{e['drop_off'][0]}/{e['drop_off'][1]} {e['pick_up'][0]}/{e['pick_up'][1]}" for e in entries
        )
        out.append(f"{header}\n|---|" + "---|" * len(entries) + f"\n| drop-off pick-up | {cells} |")
    trials = {e["drop_off"][1] for entries in summary.values() for e in entries}
    per = "one trial" if trials == {1} else f"{', '.join(str(t) for t in sorted(trials))} trials"
    return (
        f"\n\nRobustness (true station moved, planner believes the nominal pose; {per} per offset; drop-off / "
        f"pick-up):\n\n" + "\n\n".join(out) + f"\n\n({stamp(results['docking'])})\n\n"
    )


def docking_ads(results: Results) -> str:
    """The study over ADS against the emulator with the simulated plant."""
    data = results["docking_ads"]["result"]
    nominal, off = data["nominal"], data["station_off"]
    study = nominal["study"]
    runs = study["drop_off"]["runs"] + study["pick_up"]["runs"]
    change = [abs(c) for c in _metric(runs, "z_force_change_N") if c is not None]
    follow = _metric(runs, "max_contact_following_error_mm")
    stopped = study.get("stopped")
    first = (
        "On the PLC emulator with the simulated plant (`magbot6d plc-emulator --station "
        f"{nominal['emulated_station']}`, "
        f"then `magbot6d experiment docking --backend ads ... --station {nominal['believed_station']} --trials "
        f"{nominal['trials']}`): {_rate(study['drop_off'])} drop-offs, {_rate(study['pick_up'])} pick-ups, "
        f"`verdict_source: {study['verdict_source']}`, z force changes {_span(change, 3, 'N')} per mover, contact "
        f"following errors {_span(follow, 3, 'mm')}"
        + (f"; the study stopped: {stopped} (exit {nominal['exit_code']})" if stopped else "")
        + "."
    )
    off_study = off["study"]
    off_runs = off_study["drop_off"]["runs"]
    detail = off_runs[0]["detail"] if off_runs else "no trial ran"
    verdict = off_runs[0].get("failure") or ("success" if off_runs and off_runs[0]["success"] else "?")
    second = (
        f"With the emulated station {off['emulated_station']} (x 2 mm closer than believed) the first drop-off is "
        f'reported as a {verdict} ("{detail}")'
        + (f" and the study stops (exit {off['exit_code']})" if off_study.get("stopped") else "")
        + f". ({stamp(results['docking_ads'])})"
    )
    lost = [r for case in (study, off_study) for r in case["drop_off"]["runs"] + case["pick_up"]["runs"]]
    lost = [r for r in lost if "lost the ADS connection" in (r.get("detail") or "")]
    caveat = (
        f" {len(lost)} of these trials ended because the emulated PLC stopped answering within the ADS timeout "
        "(it runs its 1 ms cycles in real time on this machine, which the load in the stamp starved): that is the "
        "host, not the docking; rerun the benchmark on a quieter machine."
        if lost
        else ""
    )
    return f"\n\n{first} {second}{caveat}\n\n"


def application(results: Results) -> str:
    data = results["application"]["result"]
    cycle = data["cycle_time_s"]
    steps = ", ".join(f"{name} {seconds:.3f}" for name, seconds in data["segments_s"].items())
    paper = data.get("paper") or {}
    return (
        f"**{data['success']}/{data['trials']}**, cycle **{cycle['median']:.3f} s** (median; max "
        f"{cycle['max']:.3f} s), throughput **{data['throughput_per_min']:.1f} per minute** (paper: "
        f"{paper.get('success', '?')}/{paper.get('trials', '?')}, {paper.get('cycle_time_s', float('nan')):.3f} s). "
        f"Steps (s): {steps}. ({stamp(results['application'])})"
    )


def reconfiguration(results: Results) -> str:
    data = results["reconfiguration"]["result"]
    words = {True: "ok", False: "FAILED", None: "not verified"}
    parts = [f"{label} {words[data[key].get('success')]}" for key, label in
             (("drop_off", "drop-off"), ("transport", "transport"), ("pick_up", "pick-up"))]  # fmt: skip
    return (
        f"{', '.join(parts)}; story {words[data.get('success')]} in {data['story_time_s']:.1f} s simulated, "
        f"{_minutes(results['reconfiguration'])} wall ({stamp(results['reconfiguration'])})"
    )


def _points(*saved: Saved) -> dict[tuple[str, float, float, float], dict[str, Any]]:
    """The points of one or more stored runs of the benchmark (its ``--part`` runs together)."""
    return {(p["group"], p["dx_mm"], p["dy_mm"], p["dyaw_deg"]): p for one in saved for p in one["result"]["points"]}


def _guarded(results: Results) -> list[Saved]:
    """The parts of the guarded sweep, in order."""
    return [results[name] for name in sorted(results) if name.startswith("docking_misplacement_guarded")]


ORDER = {"x": 0, "y": 1, "yaw": 2, "combined": 3}


def misplacement(results: Results) -> str:
    """The planned against the guarded insertion at each station offset."""
    planned, guarded = _points(results["docking_misplacement_planned"]), _points(*_guarded(results))
    lines = [
        "| group | offset (dx mm, dy mm, dyaw deg) | planned: drop-off pick-up | guarded | planned peak force [N] "
        "| guarded peak (held 30 ms) [N] | guarded executed drop-off / pick-up [s] |",
        "|---|---|---|---|---|---|---|",
    ]
    keys = sorted(set(planned) & set(guarded), key=lambda k: (ORDER.get(k[0], 9), k[1], k[2], k[3]))

    def force(part: dict[str, Any], key: str) -> str:
        value = part.get(key)
        return "-" if value is None else f"{value:.0f}"

    for key in keys:
        p, g = planned[key], guarded[key]
        executed = " / ".join(_span(g[kind]["executed_s"], 2) for kind in KINDS)
        lines.append(
            f"| {key[0]} | {_offset(key[1])}, {_offset(key[2])}, {_offset(key[3])} "
            f"| {_rate(p['drop_off'])} {_rate(p['pick_up'])} | {_rate(g['drop_off'])} {_rate(g['pick_up'])} "
            f"| {force(p['drop_off'], 'peak_contact_force_N')} / {force(p['pick_up'], 'peak_contact_force_N')} "
            f"| {force(g['drop_off'], 'peak_contact_force_N')} / {force(g['pick_up'], 'peak_contact_force_N')} "
            f"({force(g['drop_off'], 'sustained_contact_force_N')} / "
            f"{force(g['pick_up'], 'sustained_contact_force_N')}) "
            f"| {executed} |"
        )
    n = len(keys)

    def count(points: dict[Any, dict[str, Any]], kind: str) -> int:
        return sum(points[k][kind]["success"] for k in keys)

    machine = [
        (s, t)
        for k in keys
        for kind in KINDS
        for s, t in zip(guarded[k][kind].get("machine_success", []), [guarded[k][kind]["success"]], strict=False)
    ]
    false_success = sum(1 for s, t in machine if s and not t)
    held = {kind: [guarded[k][kind].get("sustained_contact_force_N") for k in keys] for kind in KINDS}
    peaks = [guarded[k][kind].get("peak_contact_force_N") for k in keys for kind in KINDS]
    nominal = ("x", 0.0, 0.0, 0.0)
    base = {kind: planned[nominal][kind]["executed_s"] for kind in KINDS} if nominal in planned else None
    timing = ""
    if base:
        added = {
            kind: [t - base[kind][0] for k in keys for t in guarded[k][kind]["executed_s"] if t is not None]
            for kind in KINDS
        }
        timing = (
            f"- **Time**: the guarded insertion adds {_span(added['drop_off'], 2, 's')} to a drop-off (against "
            f"{base['drop_off'][0]:.2f} s planned at the nominal station) and {_span(added['pick_up'], 2, 's')} to a "
            f"pick-up (against {base['pick_up'][0]:.2f} s).\n"
        )
    bullets = (
        f"- **Success**: guarded {min(count(guarded, 'drop_off'), count(guarded, 'pick_up'))}/{n} offsets for both "
        f"(drop-offs {count(guarded, 'drop_off')}, pick-ups {count(guarded, 'pick_up')}); planned: "
        f"{count(planned, 'drop_off')} drop-offs and {count(planned, 'pick_up')} pick-ups of {n}; machine verdicts "
        f"(load transfer) that call a failure a success: {false_success}.\n"
        f"- **Force**: the largest contact force held for 30 ms is {_largest(held['drop_off']):.0f} N "
        f"(drop-offs) and {_largest(held['pick_up']):.0f} N (pick-ups); the raw 10 ms peaks "
        f"reach {_span(peaks, 0, 'N')}.\n" + timing
    )
    return (
        "\n\n" + "\n".join(lines) + "\n\n" + bullets + f"\n({stamp(results['docking_misplacement_planned'])}; "
        f"{stamp(*_guarded(results))})\n\n"
    )


def calibration(results: Results) -> str:
    """``calibrate station`` at two known station errors: how far the measured station is from the true one."""
    parts = []
    for name in ("calibrate_station_a", "calibrate_station_b"):
        data = results[name]["result"]
        off = data["error_vs_truth"]
        parts.append(
            f"`{results[name]['meta']['command'].removeprefix('magbot6d calibrate station ').removesuffix(' --json')}`:"
            f" {off['dx_mm']:.3f} mm, {off['dy_mm']:.3f} mm, {off['dyaw_deg']:.4f} deg off"
        )
    return "; ".join(parts) + f" ({stamp(results['calibrate_station_a'], results['calibrate_station_b'])})"


def felt(results: Results) -> str:
    """How far the guarded drop-offs' felt station is from the true one, per axis, over the offsets."""
    parts = _guarded(results)
    errors: dict[str, list[float]] = {"x": [], "y": [], "yaw": []}
    for p in _points(*parts).values():
        true = (NOMINAL[0] + p["dx_mm"], NOMINAL[1] + p["dy_mm"], NOMINAL[2] + p["dyaw_deg"])
        for estimate in p["drop_off"].get("felt_station_mm_deg") or []:
            if estimate is not None:
                for axis, value, truth in zip(("x", "y", "yaw"), estimate[:3], true, strict=True):
                    errors[axis].append(abs(value - truth))
    return (
        f"y within {max(errors['y']):.2f} mm, yaw within {max(errors['yaw']):.3f} deg, x within "
        f"{max(errors['x']):.2f} mm over the {len(errors['x'])} drop-offs that felt it ({stamp(*parts)})"
    )


NOMINAL = (480.0, 600.0, 0.0)
"""The believed station of the misplacement benchmark (mm, mm, deg): ``magbot6d.cell.station.DEFAULT_STATION``."""


def felt_extremes(results: Results) -> str:
    """The guarded insertion at the extremes of the +-3 mm / +-1 deg box: the benchmark's own table
    (``bench_docking_misplacement.py --table``) and its summary."""
    return _felt_table(results["docking_felt_extremes"])


def felt_grid(results: Results) -> str:
    """The guarded insertion over the whole +-3 mm / +-1 deg box, coarsely (every combination of -3, 0, +3 mm and
    -1, 0, +1 deg): the benchmark's own table and its summary."""
    return _felt_table(results["docking_felt_grid"])


def felt_ten(results: Results) -> str:
    """Ten trials at each extreme of the +-3 mm / +-1 deg box, each its own seed and placement noise: the
    benchmark's own table and its summary."""
    return _felt_table(results["docking_felt_ten"])


def _felt_table(saved: Saved) -> str:
    from bench_docking_misplacement import table

    summary = saved["result"]["summary"]

    def part(kind: str) -> str:
        s = summary[kind]
        added = s["insertion_added_s"]
        return (
            f"{s['success']}/{s['trials']} {kind.replace('_', '-')}s, {s['false_success']} false successes, held "
            f"for 30 ms at most {s['sustained_contact_force_N']:.0f} N (raw 10 ms peaks up to "
            f"{s['peak_contact_force_N']:.0f} N), the insertion adds {added['min']:.2f}-{added['max']:.2f} s "
            f"(median {added['median']:.2f} s)"
        )

    return f"\n\n{table(saved['result'])}\n\n{part('drop_off')}; {part('pick_up')} ({stamp(saved)})\n\n"
