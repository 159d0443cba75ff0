"""Scaling out: a docking sweep on 1 and 2 local workers and a local Ray head, and the vectorised reach env.

Docking: ``run_docking(trials)`` (placement-noise trials, each a fresh seeded simulation; no misplacement
offsets) with ``Execution(workers=1)``, ``Execution(workers=2)`` and ``Execution(workers=2, ray="local")`` (the Ray
head's start-up included), wall time of each and whether the success tables (drop-off and pick-up rates, every
trial's verdict) are identical. Target (issue 16): 200 trials, workers 2 >= 1.8x, Ray local >= 1.6x faster than
workers 1 on 2 cores.

Vectorised env: steps per second (sub-environment steps, i.e. num_envs per ``step`` call) of
:class:`magbot6d.envs.vector.ReachVectorEnv` against one :class:`~magbot6d.envs.reach.PlatformReachEnv`, with
the same seeded moderate random actions in ``workspace_mode="clip"``; resets (autoreset) included in both.
Target: >= 5,000 steps/s on 2 cores.

    python benchmarks/bench_scale.py --json
    python benchmarks/bench_scale.py --docking-trials 200 --json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import Any


def docking(trials: int, workers: int, ray: str | None) -> tuple[float, Any]:
    """(wall s, success table) of a docking run on the given workers."""
    from magbot6d.experiments.docking import run_docking
    from magbot6d.experiments.parallel import Execution

    start = time.perf_counter()
    result = run_docking(trials, sweep={}, execution=Execution(workers=workers, ray=ray))
    wall = time.perf_counter() - start
    metrics = result.to_json()
    table = {
        kind: (metrics[kind]["success"], metrics[kind]["trials"], [r.get("success") for r in metrics[kind]["runs"]])
        for kind in ("drop_off", "pick_up")
    }
    return wall, table


def env_steps_per_second(num_envs: int, threads: int, steps: int) -> float:
    import numpy as np

    from magbot6d.envs.reach import PlatformReachEnv
    from magbot6d.envs.vector import ReachVectorEnv

    rng = np.random.default_rng(0)
    kwargs: dict[str, Any] = {"workspace_mode": "clip"}
    if num_envs == 0:  # one plain environment
        env = PlatformReachEnv(**kwargs)
        env.reset(seed=0)
        actions = (0.3 * rng.uniform(-1.0, 1.0, (steps, 6))).astype(np.float32)
        start = time.perf_counter()
        for a in actions:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        return steps / (time.perf_counter() - start)
    vec = ReachVectorEnv(num_envs, threads=threads, **kwargs)
    vec.reset(seed=0)
    calls = max(1, steps // num_envs)
    actions = (0.3 * rng.uniform(-1.0, 1.0, (calls, num_envs, 6))).astype(np.float32)
    start = time.perf_counter()
    for a in actions:
        vec.step(a)
    rate = calls * num_envs / (time.perf_counter() - start)
    vec.close()
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", action="store_true", help="print one JSON object and nothing else")
    parser.add_argument("--docking-trials", type=int, default=200, help="docking trials (default 200; 0: skip)")
    parser.add_argument("--no-ray", action="store_true", help="skip the Ray run")
    parser.add_argument("--env-steps", type=int, default=2000, help="sub-environment steps timed (default 2000)")
    parser.add_argument("--num-envs", type=int, default=8, help="sub-environments of the vector env (default 8)")
    args = parser.parse_args()
    out: dict[str, Any] = {"cores": len(os.sched_getaffinity(0)), "load_average_1min_start": os.getloadavg()[0]}
    single = env_steps_per_second(0, 1, args.env_steps)
    vector = env_steps_per_second(args.num_envs, 2, args.env_steps)
    out["reach_env_steps_per_s"] = {
        "one_env": round(single, 1),
        f"vector_{args.num_envs}_envs_2_threads": round(vector, 1),
    }
    out["reach_vector_speedup"] = round(vector / single, 2)
    if args.docking_trials > 0:
        runs: dict[str, tuple[float, Any]] = {}
        modes = [("workers_1", 1, None), ("workers_2", 2, None)] + ([] if args.no_ray else [("ray_local", 2, "local")])
        for name, workers, ray in modes:
            print(f"docking {args.docking_trials} trials on {name} ...", file=sys.stderr)
            runs[name] = docking(args.docking_trials, workers, ray)
        base = runs["workers_1"][0]
        out["docking"] = {
            "trials": args.docking_trials,
            "wall_s": {k: round(v[0], 1) for k, v in runs.items()},
            "speedup_over_workers_1": {k: round(base / v[0], 2) for k, v in runs.items()},
            "identical_success_tables": all(v[1] == runs["workers_1"][1] for v in runs.values()),
            "success": {k: [v[1]["drop_off"][0], v[1]["pick_up"][0]] for k, v in runs.items()},
        }
    out["load_average_1min_end"] = os.getloadavg()[0]
    if args.json:
        print(json.dumps(out))
        return
    for key, value in out.items():
        print(f"{key}: {value}")


if __name__ == "__main__":
    main()
