"""Docking success against station misplacement, per axis and combined, with and without force-guarded insertion.

Each point: the *true* station stands (dx, dy, dyaw) from the nominal one the plans believe (the same as
``magbot6d experiment docking --station-error DX,DY,DYAW``, no placement noise), ``--trials`` drop-offs and
pick-ups on fresh simulations (a pick-up after a failed drop-off starts from a MagBot docked by an informed
drop-off, as in the study). Per point: successes / trials of each, the failure classes, the largest station
contact force of any trial (the simulation's contact truth) and the manoeuvres' executed time.

    python benchmarks/bench_docking_misplacement.py --json                 # today's position-controlled plans
    python benchmarks/bench_docking_misplacement.py --insertion guarded    # force-guarded insertion
    python benchmarks/bench_docking_misplacement.py --quick                # a few points only

Runs alone (minutes: about 10 s per point and trial on 2 shared cores).
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
from typing import Any

from magbot6d.cell.station import DEFAULT_STATION
from magbot6d.experiments.docking import run_docking
from magbot6d.experiments.runner import clean_json

AXES_MM = (-3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0)
YAW_DEG = (-1.0, -0.5, 0.0, 0.5, 1.0)
CORNERS = tuple(itertools.product((-3.0, 3.0), (-3.0, 3.0), (-1.0, 1.0)))
"""Combined offsets: the corners of the +-3 mm x +-3 mm x +-1 deg box."""


def points(quick: bool) -> list[tuple[str, float, float, float]]:
    """(group, dx mm, dy mm, dyaw deg) of the sweep."""
    if quick:
        return [("x", 2.0, 0.0, 0.0), ("y", 0.0, 2.0, 0.0), ("yaw", 0.0, 0.0, 0.5), ("combined", 3.0, -3.0, 1.0)]
    out = [("x", v, 0.0, 0.0) for v in AXES_MM] + [("y", 0.0, v, 0.0) for v in AXES_MM]
    out += [("yaw", 0.0, 0.0, v) for v in YAW_DEG]
    out += [("combined", *c) for c in CORNERS]
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--json", action="store_true", help="one JSON object on stdout")
    parser.add_argument("--quick", action="store_true", help="four points only")
    parser.add_argument("--trials", type=int, default=1, help="drop-offs and pick-ups per point")
    parser.add_argument("--insertion", choices=("planned", "guarded"), default="planned")
    parser.add_argument("--group", choices=("x", "y", "yaw", "combined"), help="only this group of points")
    parser.add_argument("--part", default="1/1", help="K/N: run every N-th point from the K-th (parallel runs)")
    args = parser.parse_args(argv)
    rows: list[dict[str, Any]] = []
    started = time.perf_counter()
    k, n = (int(v) for v in args.part.split("/"))
    chosen = [p for p in points(args.quick) if args.group is None or p[0] == args.group]
    for group, dx, dy, dyaw in chosen[k - 1 :: n]:
        t0 = time.perf_counter()
        kwargs: dict[str, Any] = {"insertion": args.insertion} if args.insertion != "planned" else {}
        result = run_docking(
            args.trials,
            station=DEFAULT_STATION,
            placement_noise=(0.0, 0.0),
            station_error=(dx * 1e-3, dy * 1e-3, math.radians(dyaw)),
            **kwargs,
        )
        metrics = result.to_json()
        row: dict[str, Any] = {"group": group, "dx_mm": dx, "dy_mm": dy, "dyaw_deg": dyaw}
        for kind in ("drop_off", "pick_up"):
            part = metrics[kind]
            row[kind] = {
                "success": part["success"],
                "trials": part["trials"],
                "failures": part["failures"],
                "peak_contact_force_N": max((f for f in part["peak_contact_force_N"] if f is not None), default=None),
                "sustained_contact_force_N": max(
                    (r["sustained_contact_force_N"] or 0.0 for r in part["runs"]), default=None
                ),
                "machine_success": [r["machine"]["success"] if r["machine"] else None for r in part["runs"]],
                "felt_station_mm_deg": [r["metrics"].get("felt_station_mm_deg") for r in part["runs"]],
                "details": sorted({r["detail"][:160] for r in part["runs"] if not r["success"]}),
                "executed_s": [r["executed_s"] for r in part["runs"]],
                "duration_s": [r["duration_s"] for r in part["runs"]],
            }
        rows.append(row)
        d, p = row["drop_off"], row["pick_up"]
        print(
            f"{group:8s} dx {dx:+.1f} mm dy {dy:+.1f} mm dyaw {dyaw:+.2f} deg: drop-off {d['success']}/{d['trials']} "
            f"pick-up {p['success']}/{p['trials']}, peak contact {d['peak_contact_force_N']:.0f} / "
            f"{p['peak_contact_force_N']:.0f} N, held 30 ms {d['sustained_contact_force_N']:.0f} / "
            f"{p['sustained_contact_force_N']:.0f} N ({time.perf_counter() - t0:.0f} s)",
            file=sys.stderr,
            flush=True,
        )
    out = {
        "benchmark": "docking_misplacement",
        "insertion": args.insertion,
        "trials_per_point": args.trials,
        "points": rows,
        "wall_s": time.perf_counter() - started,
    }
    if args.json:
        print(json.dumps(clean_json(out)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
