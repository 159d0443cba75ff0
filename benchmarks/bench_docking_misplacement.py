"""Docking success against station misplacement, per axis and combined, with and without force-guarded insertion.

Each point: the *true* station stands (dx, dy, dyaw) from the nominal one the plans believe (the same as
``magbot6d experiment docking --station-error DX,DY,DYAW``), ``--trials`` drop-offs and pick-ups on fresh
simulations (a pick-up after a failed drop-off starts from a MagBot docked by an informed drop-off, as in the
study); ``--noise`` adds the study's placement noise (0.1 mm, 0.02 deg per trial) on top. Per point: successes /
trials of each, the failure classes, the largest station contact force of any trial (the simulation's contact
truth; raw 10 ms samples and held for 30 ms), and the time: each manoeuvre's executed duration and, for a guarded
insertion, what it adds to the same manoeuvre planned position-controlled from the same start for the same believed
station (``insertion_added_s``, per trial; ``summary`` has its median and maximum over every trial).

    python benchmarks/bench_docking_misplacement.py --json                 # today's position-controlled plans
    python benchmarks/bench_docking_misplacement.py --insertion guarded    # force-guarded insertion
    python benchmarks/bench_docking_misplacement.py --insertion guarded --points extremes --trials 10 --noise
    python benchmarks/bench_docking_misplacement.py --quick                # a few points only
    python benchmarks/bench_docking_misplacement.py --table FILE.json      # the docs' table from a stored result

Points: ``all`` (27: x and y -3..3 mm, yaw -1..1 deg, the 8 corners of the +-3 mm x +-3 mm x +-1 deg box),
``extremes`` (14: the 8 corners and the 6 axis extremes), ``grid`` (27: every combination of -3, 0, +3 mm in x and y
and -1, 0, +1 deg, the whole box coarsely). Runs alone (minutes: about 10 s per point and trial on 2
shared cores; the trials of a point run on the local workers, one per core).
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from magbot6d.cell.station import DEFAULT_STATION
from magbot6d.experiments.docking import run_docking
from magbot6d.experiments.runner import clean_json

AXES_MM = (-3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0)
YAW_DEG = (-1.0, -0.5, 0.0, 0.5, 1.0)
CORNERS = tuple(itertools.product((-3.0, 3.0), (-3.0, 3.0), (-1.0, 1.0)))
"""Combined offsets: the corners of the +-3 mm x +-3 mm x +-1 deg box."""
NOISE = (0.0001, math.radians(0.02))
"""``--noise``: the study's placement noise (one standard deviation: m, rad)."""


def points(which: str) -> list[tuple[str, float, float, float]]:
    """(group, dx mm, dy mm, dyaw deg) of the sweep."""
    if which == "quick":
        return [("x", 2.0, 0.0, 0.0), ("y", 0.0, 2.0, 0.0), ("yaw", 0.0, 0.0, 0.5), ("combined", 3.0, -3.0, 1.0)]
    if which == "grid":  # the whole box, coarsely: every combination of -3, 0, +3 mm and -1, 0, +1 deg
        grid = itertools.product((-3.0, 0.0, 3.0), (-3.0, 0.0, 3.0), (-1.0, 0.0, 1.0))
        return [("grid", dx, dy, dyaw) for dx, dy, dyaw in grid]
    if which == "extremes":
        out = [("x", v, 0.0, 0.0) for v in (-3.0, 3.0)] + [("y", 0.0, v, 0.0) for v in (-3.0, 3.0)]
        return out + [("yaw", 0.0, 0.0, v) for v in (-1.0, 1.0)] + [("combined", *c) for c in CORNERS]
    out = [("x", v, 0.0, 0.0) for v in AXES_MM] + [("y", 0.0, v, 0.0) for v in AXES_MM]
    out += [("yaw", 0.0, 0.0, v) for v in YAW_DEG]
    out += [("combined", *c) for c in CORNERS]
    return out


def _metric(runs: list[dict[str, Any]], key: str) -> list[float | None]:
    return [r["metrics"].get(key) for r in runs]


def summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Over every trial of every point: successes, the largest forces, and the time the insertion adds (s)."""
    out: dict[str, Any] = {}
    for kind in ("drop_off", "pick_up"):
        parts = [row[kind] for row in rows]
        added = [v for p in parts for v in p["insertion_added_s"] if v is not None]
        out[kind] = {
            "success": sum(p["success"] or 0 for p in parts),
            "trials": sum(p["trials"] for p in parts),
            "points_all_success": sum(1 for p in parts if p["success"] == p["trials"]),
            "points": len(parts),
            "false_success": sum(p["false_success"] for p in parts),
            "peak_contact_force_N": max((p["peak_contact_force_N"] or 0.0 for p in parts), default=None),
            "sustained_contact_force_N": max((p["sustained_contact_force_N"] or 0.0 for p in parts), default=None),
            "insertion_added_s": {
                "median": statistics.median(added) if added else None,
                "max": max(added) if added else None,
                "min": min(added) if added else None,
                "trials": len(added),
            },
        }
    return out


def table(result: dict[str, Any]) -> str:
    """The docs' table of a result (docs/docking.md): one row per point."""
    guarded = result["insertion"] == "guarded"
    head = "| group | offset (dx mm, dy mm, dyaw deg) | drop-off | pick-up | peak force (held 30 ms) [N] |"
    rule = "|---|---|---|---|---|"
    if guarded:
        head += " drop-off added [s] | pick-up added [s] |"
        rule += "---|---|"
    lines = [head, rule]
    for row in result["points"]:
        d, p = row["drop_off"], row["pick_up"]
        cells = [
            row["group"],
            f"{row['dx_mm']:+g}, {row['dy_mm']:+g}, {row['dyaw_deg']:+g}",
            f"{d['success']}/{d['trials']}",
            f"{p['success']}/{p['trials']}",
            f"{d['peak_contact_force_N']:.0f} / {p['peak_contact_force_N']:.0f} "
            f"({d['sustained_contact_force_N']:.0f} / {p['sustained_contact_force_N']:.0f})",
        ]
        if guarded:
            for part in (d, p):
                added = [v for v in part["insertion_added_s"] if v is not None]
                cells.append("-" if not added else f"{statistics.median(added):+.2f} (max {max(added):+.2f})")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--json", action="store_true", help="one JSON object on stdout")
    parser.add_argument("--quick", action="store_true", help="four points only (--points quick)")
    parser.add_argument("--points", choices=("all", "extremes", "grid", "quick"), default="all")
    parser.add_argument("--trials", type=int, default=1, help="drop-offs and pick-ups per point")
    parser.add_argument("--noise", action="store_true", help="the study's placement noise on top of each offset")
    parser.add_argument("--seed", type=int, default=0, help="seed of the placement noise and the start poses")
    parser.add_argument("--insertion", choices=("planned", "guarded"), default="planned")
    parser.add_argument("--group", choices=("x", "y", "yaw", "combined"), help="only this group of points")
    parser.add_argument("--part", default="1/1", help="K/N: run every N-th point from the K-th (parallel runs)")
    parser.add_argument("--table", type=Path, help="print the docs' table of a stored --json result and exit")
    args = parser.parse_args(argv)
    if args.table is not None:
        print(table(json.loads(args.table.read_text(encoding="utf-8"))))
        return 0
    if args.trials < 1:
        parser.error(f"--trials must be at least 1, got {args.trials}")
    rows: list[dict[str, Any]] = []
    started = time.perf_counter()
    k, n = (int(v) for v in args.part.split("/"))
    which = "quick" if args.quick else args.points
    chosen = [p for p in points(which) if args.group is None or p[0] == args.group]
    for group, dx, dy, dyaw in chosen[k - 1 :: n]:
        t0 = time.perf_counter()
        result = run_docking(
            args.trials,
            station=DEFAULT_STATION,
            seed=args.seed,
            placement_noise=NOISE if args.noise else (0.0, 0.0),
            station_error=(dx * 1e-3, dy * 1e-3, math.radians(dyaw)),
            insertion=args.insertion,
        )
        metrics = result.to_json()
        row: dict[str, Any] = {"group": group, "dx_mm": dx, "dy_mm": dy, "dyaw_deg": dyaw}
        for kind in ("drop_off", "pick_up"):
            part = metrics[kind]
            runs = part["runs"]
            row[kind] = {
                "success": part["success"],
                "trials": part["trials"],
                "failures": part["failures"],
                "false_success": sum(
                    1 for r in runs if r["machine"] and r["machine"]["success"] is True and r["success"] is False
                ),
                "peak_contact_force_N": max((f for f in part["peak_contact_force_N"] if f is not None), default=None),
                "sustained_contact_force_N": max((r["sustained_contact_force_N"] or 0.0 for r in runs), default=None),
                "machine_success": [r["machine"]["success"] if r["machine"] else None for r in runs],
                "felt_station_mm_deg": _metric(runs, "felt_station_mm_deg"),
                "details": sorted({r["detail"][:160] for r in runs if not r["success"]}),
                "manoeuvre_s": _metric(runs, "manoeuvre_s"),
                "planned_manoeuvre_s": _metric(runs, "planned_manoeuvre_s"),
                "insertion_added_s": _metric(runs, "insertion_added_s"),
                "guarded_s": _metric(runs, "guarded_s"),
                "executed_s": [r["executed_s"] for r in runs],
            }
        rows.append(row)
        d, p = row["drop_off"], row["pick_up"]
        added = [max((v for v in part["insertion_added_s"] if v is not None), default=math.nan) for part in (d, p)]
        print(
            f"{group:8s} dx {dx:+.1f} mm dy {dy:+.1f} mm dyaw {dyaw:+.2f} deg: drop-off {d['success']}/{d['trials']} "
            f"pick-up {p['success']}/{p['trials']}, peak contact {d['peak_contact_force_N']:.0f} / "
            f"{p['peak_contact_force_N']:.0f} N, held 30 ms {d['sustained_contact_force_N']:.0f} / "
            f"{p['sustained_contact_force_N']:.0f} N, added at most {added[0]:+.2f} / {added[1]:+.2f} s "
            f"({time.perf_counter() - t0:.0f} s)",
            file=sys.stderr,
            flush=True,
        )
    out = {
        "benchmark": "docking_misplacement",
        "insertion": args.insertion,
        "trials_per_point": args.trials,
        "placement_noise": {"xy_mm": NOISE[0] * 1e3, "yaw_deg": math.degrees(NOISE[1])} if args.noise else None,
        "seed": args.seed,
        "points_set": which,
        "part": args.part,
        "points": rows,
        "summary": summary(rows),
        "wall_s": time.perf_counter() - started,
    }
    if args.json:
        print(json.dumps(clean_json(out)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
