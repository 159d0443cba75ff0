"""The online cell planner on random streams of tasks, in several cell sizes up to 16 movers on 8 x 6 tiles.

For each size a random feasible cell (seeded) gets an online stream of random tasks (moves of free movers and
MagBots, 10 % of a MagBot's tasks platform motions: the paper's circle_sine_z and helix, or a pose), arriving
in a closed loop (two tasks per agent in flight: a new task whenever one of the last 2 x agents is done, so the
cell always has work and the queue stays short); each task is planned at its arrival from the state it finds.
Measured: tasks done, collisions (the one guard on every sample of the final plan), planning time per task
(median, p99), the makespan against the sequential planner on the same tasks (throughput) and against a lower
bound: ``makespan_vs_lower_bound`` over the issue's bound, the longest task alone, and ``makespan_vs_busiest_agent``
over a tighter one, the busiest agent's tasks alone back to back (in a stream one agent does many tasks one after
another, so the longest task alone cannot be attained there). The lower bound is attainable only where all
tasks can run at once without conflicts; the ``attainable`` runs give every agent one move at once (no platform
motions, planned as a batch), in the benchmark's cells and in sparser ones (8 x 6 tiles): five seeds as they come
(``makespan_vs_lower_bound``, each with its certificate's verdict in ``certificates``), and ``certified``: batches
drawn until five are certified attainable (:mod:`magbot6d.planning.certificate`: a conflict-free schedule of
fastest routes that ends with the longest move, passed by the guard), at most ``--draws`` per size; the target
"within 1.5 x where attainable" is judged on those.

    python benchmarks/bench_cell.py                # readable lines; 2,500 tasks per size (10,000 in all)
    python benchmarks/bench_cell.py --json         # one JSON object on stdout, progress on stderr
    python benchmarks/bench_cell.py --quick        # 100 tasks per size
    python benchmarks/bench_cell.py --attainable-only --json   # only the one-move-per-agent runs (minutes)
    python benchmarks/bench_cell.py --size 12:2:6x4 --seeds 3 --json   # one size, the streams with seeds 0, 1, 2

Targets (docs/cell.md): 0 collisions; every feasible task done; with 12 movers and 2 MagBots on 6 x 4 tiles a
median planning time <= 50 ms and p99 <= 500 ms; throughput >= 3 x sequential with 12 movers; makespan within
1.5 x the lower bound where it is attainable.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from typing import Any

from magbot6d.planning.bench import random_batch, run_stream
from magbot6d.planning.certificate import certify

SIZES = ((4, 0, 4, 3), (8, 1, 6, 4), (12, 2, 6, 4), (16, 2, 8, 6))
"""(movers, MagBots, columns, rows) of the benchmark's cells."""
ATTAINABLE_SEEDS = 5
DRAWS = 200
"""Batches drawn per size at most in search of ATTAINABLE_SEEDS certified attainable ones."""
NODES = 20_000
"""The certificate search's node budget per batch (beyond it: "unknown")."""
SPARSE = ((4, 0, 8, 6), (6, 1, 8, 6), (8, 1, 8, 6))
"""Sparser cells for the attainable runs: there an agent's fastest route is rarely blocked by another's spot."""


def attainable(movers: int, magbots: int, columns: int, rows: int, seed: int, draws: int = DRAWS) -> dict[str, Any]:
    """One move per agent, all at once, planned as a batch; the makespan over the lower bound.

    ``one_move_per_agent``: five seeds, whatever they are (the figure before the certificates), each with its
    certificate's verdict. ``certified``: seeds drawn from the same one on until five batches are certified
    attainable (:func:`magbot6d.planning.certificate.certify`: a conflict-free schedule of the fastest routes
    that ends with the longest move, passed by the guard) or ``draws`` were drawn; the planner on those."""
    ratios, verdicts = [], []
    planned: dict[int, float | None] = {}
    for s in range(ATTAINABLE_SEEDS):
        ratio = planned[seed + 100 + s] = _one_batch(movers, magbots, columns, rows, seed + 100 + s)
        cell, movers_at, magbots_at, batch = random_batch(movers, magbots, columns, rows, seed + 100 + s)
        verdicts.append(certify(cell, movers_at, magbots_at, batch, node_budget=NODES).status)
        if ratio is not None:
            ratios.append(ratio)
    certified: list[float] = []
    certified_seeds: list[int] = []
    statuses: dict[str, int] = {}
    drawn = 0
    for s in range(draws):
        if len(certified) >= ATTAINABLE_SEEDS:
            break
        drawn += 1
        cell, movers_at, magbots_at, batch = random_batch(movers, magbots, columns, rows, seed + 100 + s)
        verdict = certify(cell, movers_at, magbots_at, batch, node_budget=NODES)
        statuses[verdict.status] = statuses.get(verdict.status, 0) + 1
        if verdict.attained:
            if seed + 100 + s not in planned:
                planned[seed + 100 + s] = _one_batch(movers, magbots, columns, rows, seed + 100 + s)
            ratio = planned[seed + 100 + s]
            if ratio is not None:
                certified.append(ratio)
                certified_seeds.append(seed + 100 + s)
    return {
        "movers": movers,
        "magbots": magbots,
        "tiles": [columns, rows],
        "runs": ATTAINABLE_SEEDS,
        "makespan_vs_lower_bound": ratios,
        "makespan_vs_lower_bound_median": statistics.median(ratios) if ratios else None,
        "makespan_vs_lower_bound_max": max(ratios) if ratios else None,
        "certificates": verdicts,
        "certified": {
            "draws": drawn,
            "verdicts": statuses,
            "seeds": certified_seeds,
            "makespan_vs_lower_bound": certified,
            "makespan_vs_lower_bound_median": statistics.median(certified) if certified else None,
            "makespan_vs_lower_bound_max": max(certified) if certified else None,
        },
    }


def _one_batch(movers: int, magbots: int, columns: int, rows: int, seed: int) -> float | None:
    """The planner's makespan over the lower bound on one batch (one move per agent, all at once)."""
    one = run_stream(movers, magbots, columns, rows, movers - magbots, seed, arrival_gap=0.0, sequential=False,
                     platform_share=0.0)  # fmt: skip
    if one.violation is not None:
        raise SystemExit(f"the guard refused a batch: {one.violation}")
    ratio = one.to_json()["makespan_vs_lower_bound"]
    return ratio if isinstance(ratio, float) else None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--quick", action="store_true", help="100 tasks per size")
    parser.add_argument("--tasks", type=int, default=None, help="tasks per size (default 2500, quick 100)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--attainable-only", action="store_true", help="only the one-move-per-agent runs (minutes)")
    parser.add_argument(
        "--draws", type=int, default=DRAWS, help=f"batches drawn per size for the certified runs (default {DRAWS})"
    )
    parser.add_argument(
        "--size",
        action="append",
        default=None,
        metavar="K:M:CxR",
        help="only this size (movers:MagBots:columns x rows), repeatable; default all four",
    )
    parser.add_argument(
        "--seeds",
        type=int,
        default=1,
        help="streams per size with seeds seed .. seed + N - 1 (medians reported); default 1",
    )
    args = parser.parse_args(argv)
    chosen = SIZES if args.size is None else tuple(_size(text) for text in args.size)
    if args.seeds < 1:
        parser.error("--seeds must be >= 1")
    if args.draws < 0:
        parser.error("--draws must be >= 0")
    if args.attainable_only:
        runs = [attainable(*size, args.seed, args.draws) for size in (*SIZES, *SPARSE)]
        if args.json:
            print(json.dumps({"benchmark": "bench_cell attainable", "attainable": runs}, allow_nan=False))
        else:
            for r in runs:
                print(_attainable_line(r))
        return 0
    tasks = args.tasks or (100 if args.quick else 2500)
    began = time.perf_counter()
    sizes: list[dict[str, Any]] = []
    for movers, magbots, columns, rows in chosen:
        print(f"{movers} movers, {magbots} MagBots, {columns} x {rows} tiles: {tasks} tasks ...", file=sys.stderr)
        result = run_stream(movers, magbots, columns, rows, tasks, args.seed)
        entry = result.to_json()
        entry["seed"] = args.seed
        others = [run_stream(movers, magbots, columns, rows, tasks, args.seed + s).to_json()
                  for s in range(1, args.seeds)]  # fmt: skip
        entry["seeds"] = [_brief(entry), *(_brief(o) for o in others)]
        for key in ("throughput_vs_sequential", "makespan_vs_lower_bound", "makespan_vs_busiest_agent"):
            entry[f"{key}_median"] = statistics.median(float(o[key]) for o in [entry, *others])
        if movers == 12:  # the same cell without platform motions: the work spread evenly over the agents
            moves = run_stream(movers, magbots, columns, rows, tasks, args.seed, platform_share=0.0).to_json()
            entry["moves_only"] = _brief(moves)
        entry["attainable"] = attainable(movers, magbots, columns, rows, args.seed, args.draws)
        sizes.append(entry)
        print(_line(entry), file=sys.stderr)
    total = sum(int(e["tasks"]) for e in sizes)
    main_size = next((e for e in sizes if e["movers"] == 12), None)
    targets: dict[str, bool] = {
        "collisions_zero": all(e["collisions"] == 0 for e in sizes)
        and all(o["collisions"] == 0 for e in sizes for o in e["seeds"]),
        "all_tasks_done": all(e["tasks_done"] == e["tasks"] for e in sizes)
        and all(o["tasks_done"] == o["tasks"] for e in sizes for o in e["seeds"]),
        # where the bound is attainable: on the batches certified so (sizes without one give no verdict)
        "attainable_makespan_le_1_5x": all(
            (e["attainable"]["certified"]["makespan_vs_lower_bound_median"] or 0.0) <= 1.5 for e in sizes
        ),
    }
    if main_size is not None:
        t = main_size["plan_time_ms"]
        targets.update(
            median_plan_ms_le_50=t["median"] <= 50.0,
            p99_plan_ms_le_500=t["p99"] <= 500.0,
            throughput_ge_3x=main_size["throughput_vs_sequential"] >= 3.0,
            throughput_ge_3x_median_of_seeds=main_size["throughput_vs_sequential_median"] >= 3.0,
            throughput_ge_3x_moves_only=main_size["moves_only"]["throughput_vs_sequential"] >= 3.0,
        )
    sparse = [attainable(*size, args.seed, args.draws) for size in SPARSE]
    targets["attainable_makespan_le_1_5x_sparse"] = all(
        (r["certified"]["makespan_vs_lower_bound_median"] or 0.0) <= 1.5 for r in sparse
    )
    # how many batches the 1.5 x targets above were judged on, per size (0: no verdict for that size)
    certified = {_key(r): len(r["certified"]["seeds"]) for r in [*(e["attainable"] for e in sizes), *sparse]}
    report = {
        "benchmark": "bench_cell",
        "attainable_certified_batches": certified,
        "attainable_sparse": sparse,
        "tasks": total,
        "tasks_done": sum(int(e["tasks_done"]) for e in sizes),
        "collisions": sum(int(e["collisions"]) for e in sizes),
        "sizes": sizes,
        "targets": targets,
        "seconds": time.perf_counter() - began,
        "python": platform.python_version(),
        "machine": platform.machine(),
    }
    if args.json:
        print(json.dumps(report, allow_nan=False))
    else:
        for e in sizes:
            print(_line(e))
        print(f"{report['tasks_done']} of {total} tasks done, {report['collisions']} collisions; targets {targets}")
    return 0


def _key(r: dict[str, Any]) -> str:
    return f"{r['movers']}:{r['magbots']}:{r['tiles'][0]}x{r['tiles'][1]}"


def _size(text: str) -> tuple[int, int, int, int]:
    try:
        k, m, tiles = text.split(":")
        c, r = tiles.lower().split("x")
        return int(k), int(m), int(c), int(r)
    except ValueError:
        raise SystemExit(f"error: --size {text!r}: give movers:MagBots:columns x rows, e.g. 12:2:6x4") from None


def _brief(e: dict[str, Any]) -> dict[str, Any]:
    """The load-independent figures of one stream, and its CPU time per task."""
    keys = ("tasks", "tasks_done", "collisions", "makespan_s", "sequential_makespan_s", "throughput_vs_sequential",
            "makespan_vs_lower_bound", "makespan_vs_busiest_agent", "min_clearance_mm", "tasks_refused_at_arrival",
            "plan_cpu_ms")  # fmt: skip
    return {key: e[key] for key in keys}


def _line(e: dict[str, Any]) -> str:
    t = e["plan_time_ms"]
    return (
        f"K={e['movers']:2d} M={e['magbots']} {e['tiles'][0]}x{e['tiles'][1]}: {e['tasks_done']}/{e['tasks']} done, "
        f"{e['collisions']} collisions, plan {t['median']:.1f} ms median / {t['p99']:.1f} ms p99, makespan "
        f"{e['makespan_s']:.1f} s = {e['throughput_vs_sequential']:.2f} x sequential throughput, "
        f"{e['makespan_vs_lower_bound']:.2f} x the longest task, {e['makespan_vs_busiest_agent']:.2f} x the busiest "
        f"agent's tasks (median of {len(e['seeds'])} seeds: {e['throughput_vs_sequential_median']:.2f} x, "
        f"{e['makespan_vs_lower_bound_median']:.2f} x, {e['makespan_vs_busiest_agent_median']:.2f} x); "
        + _attainable_line(e["attainable"])
    )


def _attainable_line(r: dict[str, Any]) -> str:
    c = r["certified"]
    found = (f"median {c['makespan_vs_lower_bound_median']:.2f}, max {c['makespan_vs_lower_bound_max']:.2f}"
             if c["makespan_vs_lower_bound"] else "none")  # fmt: skip
    return (
        f"K={r['movers']} M={r['magbots']} {r['tiles'][0]}x{r['tiles'][1]} one move per agent: makespan / lower "
        f"bound median {r['makespan_vs_lower_bound_median']:.2f} over {r['runs']} seeds ({r['certificates']}); "
        f"certified attainable {len(c['seeds'])} of {c['draws']} drawn {c['verdicts']}: {found}"
    )


if __name__ == "__main__":
    sys.exit(main())
