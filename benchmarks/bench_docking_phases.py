"""Where a guarded docking manoeuvre's time goes: per phase, against the same manoeuvre planned position-controlled.

One drop-off and pick-up (``experiments.docking.cycle``, guarded, a fresh simulation, no placement noise) per
station error; per manoeuvre the executed phases of its record (approach, the guarded insertion, release, ...), the
guarded insertion split at its events (``GuardedInsertion.events``: the baseline hold until the first piece moves,
the way to the first stop felt, from there to both stops pressed and aligned, the seat verification) and, for the
drop-off, by where the platform was commanded (the fast part, the prong tips' zone, the search zone), and the
planned manoeuvre's phases beside it. ``insertion_added_s`` is the study's (executed minus planned, both with their
settle dwells). Also the peak contact force per trial (the simulation's contact truth, 10 ms samples, and held for
30 ms) and the largest force a mover felt.

    python benchmarks/bench_docking_phases.py --json                       # (0,0,0) and three offsets
    python benchmarks/bench_docking_phases.py --json --error 3,-3,1 --error 0,3,0

Runs alone (about 15 s of wall time per offset on 2 cores).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from typing import Any

import numpy as np

from magbot6d.cell.record import Record
from magbot6d.cell.station import DEFAULT_STATION, Station
from magbot6d.experiments.docking import cycle, start_pose
from magbot6d.experiments.docking_verdicts import with_settle
from magbot6d.experiments.runner import clean_json
from magbot6d.geometry import LAB_PLANT
from magbot6d.motion.docking import drop_off
from magbot6d.motion.trajectory import DEFAULT_PERIOD

DEFAULT_ERRORS = ((0.0, 0.0, 0.0), (3.0, 0.0, 0.0), (0.0, 3.0, 0.0), (-3.0, 3.0, 1.0))
"""(dx mm, dy mm, dyaw deg): the nominal station, an x and a y extreme, a corner (the slowest in the last sweep)."""


def phase_seconds(record: Record) -> list[list[Any]]:
    """[[name, seconds], ...] of the record's phases in order (consecutive pieces of one name joined)."""
    out: list[list[Any]] = []
    for seg in record.plan.phases:
        seconds = (seg.stop - seg.start) * record.plan.period
        if out and out[-1][0] == seg.name:
            out[-1][1] += seconds
        else:
            out.append([seg.name, seconds])
    return [[n, round(s, 4)] for n, s in out]


def one(dx: float, dy: float, dyaw: float, seed: int) -> dict[str, Any]:
    """The breakdown at one station error (mm, mm, deg)."""
    believed = DEFAULT_STATION
    true = Station(believed.x + dx * 1e-3, believed.y + dy * 1e-3, believed.yaw + math.radians(dyaw), believed.z_hold)
    begin = start_pose(believed, np.random.default_rng(seed))
    records: list[tuple[str, Record]] = []
    drop, pick = cycle(believed, true, seed=seed, records=records, insertion="guarded", start=begin)
    out: dict[str, Any] = {"dx_mm": dx, "dy_mm": dy, "dyaw_deg": dyaw}
    # the planned manoeuvre's phases (the same start and believed station)
    planned_drop = with_settle(drop_off(begin, believed, LAB_PLANT, period=DEFAULT_PERIOD))
    runs = {"drop_off": (drop, "drop-off", planned_drop), "pick_up": (pick, "pick-up", None)}
    for kind, (trial, label, planned) in runs.items():
        if trial is None:
            out[kind] = None
            continue
        m = trial.metrics
        rec = next((r for name, r in records if name == label), None)
        part: dict[str, Any] = {
            "success": trial.success,
            "machine_success": trial.machine.success if trial.machine else None,
            "detail": trial.detail,
            "insertion": m.get("insertion"),
            "insertion_added_s": m.get("insertion_added_s"),
            "manoeuvre_s": m.get("manoeuvre_s"),
            "planned_manoeuvre_s": m.get("planned_manoeuvre_s"),
            "guarded_s": m.get("guarded_s"),
            "events_s": m.get("insertion_events_s"),
            "peak_contact_force_N": trial.peak_contact_force,
            "sustained_contact_force_N": trial.sustained_contact_force,
            "felt_peak_force_N": m.get("felt_peak_force_N"),
            "phases_s": None if rec is None else phase_seconds(rec),
        }
        if planned is not None:
            seconds = [len(ph.movers.position) * DEFAULT_PERIOD for ph in planned.phases]
            part["planned_phases_s"] = [[ph.name, round(t, 4)] for ph, t in zip(planned.phases, seconds, strict=True)]
        out[kind] = part
    return out


def _parse(text: str) -> tuple[float, float, float]:
    parts = [float(v) for v in text.split(",")]
    if len(parts) != 3 or not all(math.isfinite(v) for v in parts):
        raise argparse.ArgumentTypeError(f"--error wants DX_MM,DY_MM,DYAW_DEG, got {text!r}")
    return parts[0], parts[1], parts[2]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--json", action="store_true", help="one JSON object on stdout")
    parser.add_argument("--error", type=_parse, action="append", help="DX_MM,DY_MM,DYAW_DEG (repeatable)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the start pose (as the study's)")
    args = parser.parse_args(argv)
    errors = args.error or list(DEFAULT_ERRORS)
    started = time.perf_counter()
    rows = []
    for dx, dy, dyaw in errors:
        t0 = time.perf_counter()
        row = one(dx, dy, dyaw, args.seed)
        rows.append(row)
        d, p = row["drop_off"], row["pick_up"]
        print(
            f"{dx:+.1f},{dy:+.1f},{dyaw:+.2f}: drop-off {d['success']} added {d['insertion_added_s']}"
            f" events {d['events_s']} phases {d['phases_s']}; pick-up "
            f"{None if p is None else (p['success'], p['insertion_added_s'], p['events_s'])}"
            f" ({time.perf_counter() - t0:.0f} s)",
            file=sys.stderr,
            flush=True,
        )
    out = {"benchmark": "docking_phases", "seed": args.seed, "points": rows, "wall_s": time.perf_counter() - started}
    if args.json:
        print(json.dumps(clean_json(out)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
