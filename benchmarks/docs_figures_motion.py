"""How ``benchmarks/docs_figures.py`` writes the tracking and ADS figures (docs/motion.md, docs/hardware.md) from
the stored results of ``bench_tracking.py`` and ``bench_ads.py``. Every number here is read from a result."""

from __future__ import annotations

import math
from typing import Any

from docs_figures_stamp import Results, stamp

AXES = ("x_mm", "y_mm", "z_mm", "alpha_deg", "beta_deg", "gamma_deg")
SWEPT = dict(zip(("x", "y", "z", "alpha", "beta", "gamma"), AXES, strict=True))


def about(value: float) -> str:
    """``value`` to two significant digits, for figures quoted as "about"."""
    if value <= 0 or not math.isfinite(value):
        return f"{value:g}"
    return f"{round(value, 1 - math.floor(math.log10(value))):.0f}" if value >= 10 else f"{value:.2g}"


def _cell(m: dict[str, float]) -> str:
    return f"{m['mae']:.4f} +- {m['std']:.4f}"


def _unit(key: str) -> str:
    return key.rsplit("_", 1)[1]


def tracking_multi_axis(results: Results) -> str:
    """The multi-axis table: each motion with the wrench feed-forward on and off."""
    on, off = results["tracking"]["result"], results["tracking_no_ff"]["result"]
    lines = [
        "| motion | wrench ff | sim s | x | y | z | alpha | beta | gamma | 3D norm mm |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, row in on["multi_axis"].items():
        for label, data in (("on", row), ("off", off["multi_axis"][name])):
            m = data["metrics"]
            cells = " | ".join(_cell(m[k]) for k in AXES)
            lines.append(f"| {name} | {label} | {data['duration_s']:.1f} | {cells} | {_cell(m['position_norm_mm'])} |")
    return "\n\n" + "\n".join(lines) + f"\n\n({stamp(results['tracking'], results['tracking_no_ff'])})\n\n"


def _target_words(result: dict[str, Any]) -> str:
    target = result["target"]
    worst_name, worst_ratio = "", 0.0
    failing = []
    rows = [(name, row) for name, row in result["multi_axis"].items()]
    rows += [(f"{axis} sweep", row) for axis, row in result["single_axis"].items()]
    for label, row in rows:
        for key in AXES:
            ratio = row["metrics"][key]["mae"] / target[_unit(key)]
            if ratio > 1.0:
                failing.append(f"{label} {key}")
            if ratio > worst_ratio:
                worst_name, worst_ratio = f"{label}, {key.split('_')[0]}", ratio
    limits = f"{target['mm']} mm / {target['deg']} deg"
    if failing:
        return f"Outside the {limits} target: {', '.join(failing)}."
    return (
        f"Every axis of every motion and sweep is within the {limits} target, the worst ({worst_name}) by a factor "
        f"{1.0 / worst_ratio:.1f}."
    )


def tracking_sweeps(results: Results) -> str:
    """The single-axis sweeps: the swept axis with the feed-forward on (off), and the other axes."""
    on, off = results["tracking"]["result"], results["tracking_no_ff"]["result"]
    parts = []
    other_mm, other_deg = 0.0, 0.0
    for axis, row in on["single_axis"].items():
        key = SWEPT[axis]
        text = f"{axis} {_cell(row['swept'])} {_unit(key)} ({_cell(off['single_axis'][axis]['swept'])})"
        parts.append(f"**{text}**" if axis == "y" else text)
        for other in AXES:
            if other != key:
                mae = row["metrics"][other]["mae"]
                if _unit(other) == "mm":
                    other_mm = max(other_mm, mae)
                else:
                    other_deg = max(other_deg, mae)
    counts = ", ".join(f"{a} {r['positions']}" for a, r in on["single_axis"].items())
    repeats = next(iter(on["single_axis"].values()))["repeats"]
    return (
        f"{', '.join(parts)}; every other axis of every sweep within {other_deg:.4f} deg and {other_mm:.4f} mm "
        f"(positions per sweep: {counts}; {repeats} repeats). {_target_words(on)} "
        f"({stamp(results['tracking'], results['tracking_no_ff'])})"
    )


def tracking_lateral(results: Results) -> str:
    """The study of the y error against the lateral acceleration, with and without the wrench feed-forward."""
    study = results["tracking"]["result"]["lateral_study"]
    sweep = {(r["acceleration_m_s2"], r["wrench_ff"]): r for r in study["y_sweep"]}
    helix = {(r["speed"], r["wrench_ff"]): r for r in study["helix"]}
    accs = sorted({a for a, _ in sweep})
    speeds = sorted({s for s, _ in helix})
    ratios = [sweep[a, False]["y_mm"]["mae"] / sweep[a, True]["y_mm"]["mae"] for a in accs]
    ratios += [helix[s, False]["y_mm"]["mae"] / helix[s, True]["y_mm"]["mae"] for s in speeds]

    def row(label: str, values: list[str]) -> str:
        return f"| {label} | " + " | ".join(values) + " |"

    def ycell(m: dict[str, float]) -> str:
        digits = 4 if m["mae"] < 0.01 else 3
        return f"{m['mae']:.{digits}f} +- {m['std']:.{digits}f}"

    first = [
        row("y sweep, mover acceleration limit (m/s^2)", [f"{a:g}" for a in accs]),
        "|---|" + "---|" * len(accs),
        row("y error, wrench ff off", [ycell(sweep[a, False]["y_mm"]) for a in accs]),
        row("y error, wrench ff on", [ycell(sweep[a, True]["y_mm"]) for a in accs]),
    ]
    second = [
        row("helix speed (share of the fastest rate)", [f"{s:g}" for s in speeds]),
        "|---|" + "---|" * len(speeds),
        row(
            "peak lateral platform acceleration, m/s^2",
            [f"{helix[s, True]['peak_platform_lateral_acceleration_m_s2']:.2f}" for s in speeds],
        ),
        row("y error, wrench ff off", [ycell(helix[s, False]["y_mm"]) for s in speeds]),
        row("y error, wrench ff on", [ycell(helix[s, True]["y_mm"]) for s in speeds]),
        row(
            "worst axis, wrench ff on",
            [f"{helix[s, True]['worst_mm']:.4f} mm, {helix[s, True]['worst_deg']:.4f} deg" for s in speeds],
        ),
    ]
    target = results["tracking"]["result"]["target"]["mm"]
    default = helix.get((0.6, True))
    inside = (
        f" At the helix's default 0.6 of its fastest rate the worst axis is {target / default['worst_mm']:.0f} "
        "times inside the target."
        if default
        else ""
    )
    return (
        f"\n\nWith the wrench feed-forward the y error is {min(ratios):.0f}-{max(ratios):.0f} times smaller "
        f"(mean +- std, mm):\n\n" + "\n".join(first) + "\n\n" + "\n".join(second) + f"\n\n{inside.strip()} "
        f"({stamp(results['tracking'])})\n\n"
    )


def ads_latency(results: Results) -> str:
    """docs/hardware.md: the loopback latency and the largest underrun-free setpoint rate."""
    data = results["ads"]["result"]
    wr, st = data["latency_ms"]["write_plus_read"], data["latency_ms"]["status_read"]
    tried = ", ".join(f"{t['rate_per_s']:.0f}{'' if t['ok'] else ' (failed)'}" for t in data["trials"])
    return (
        "\n\n| figure (loopback, emulator in its own process) | value |\n|---|---|\n"
        f"| write {data['latency_ms']['setpoints_per_write']} setpoints + read states, median / p99 "
        f"| {wr['median']:.2f} ms / {wr['p99']:.2f} ms ({wr['count']} samples) |\n"
        f"| one status read, median / p99 | {st['median']:.2f} ms / {st['p99']:.2f} ms |\n"
        f"| largest setpoint rate without underrun (1024-setpoint ring; tried: {tried} setpoints/s) "
        f"| {data['max_setpoint_rate_per_s']:.0f} setpoints/s |\n\n"
        f"({stamp(results['ads'])})\n\n"
    )


def ads_encoding(results: Results) -> str:
    """docs/motion.md: the host cost of the acceleration-encoded wrench feed-forward."""
    enc = results["ads"]["result"]["wrench_feedforward_encoding"]
    prepare, convert = enc["prepare_setpoints_per_s"], enc["convert_setpoints_per_s"]
    return (
        f"about {about(prepare)} setpoints/s, {enc['rows'] / prepare:.2f} s for the {enc['rows'] / 1000:.1f} s y "
        f"sweep), and each written chunk only converts it (`wrench_as_acceleration`, about {about(convert)} "
        f"setpoints/s in chunks of {enc['convert_chunk']}; {stamp(results['ads'])}"
    )
