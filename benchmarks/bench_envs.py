"""Speed of the RL environments: environment steps per second at the 10 ms control period, one process.

Each environment step is one control period: 10 jerk-limited setpoint rows of 1 ms (velocity and acceleration fed
forward), checked by the one guard and run through the simulation backend (``motion.execution.PlanExecution``).
The actions are a fixed, seeded sequence of moderate random actions (0.3 x uniform) in
``workspace_mode="clip"``, so episodes run to their time limit; resets are timed apart from the steps.
Reported: median over repeats of steps per wall second, for PlatformReach, PayloadTransport and the
PettingZoo parallel environment with 2 MagBots (one step advances both), a split of the reach step into the
backend (rows through the simulation backend, physics included), the guard, the setpoint filter and the adapter
(the rest), and reset times.
Target (issue 8): >= 300 steps/s for one environment on one core. Compare figures only side by side (the same
run, or interleaved runs of two checkouts) on a shared machine: its load moves every figure.

    python benchmarks/bench_envs.py             # readable lines with units
    python benchmarks/bench_envs.py --json      # one JSON object on stdout
    python benchmarks/bench_envs.py --cpu 0     # pin the process to core 0 first
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from collections.abc import Callable
from typing import Any

TARGET = 300.0
"""Issue 8: environment steps per second for one environment on one core."""


def _actions(n: int, seed: int = 0) -> list[Any]:
    import numpy as np

    rng = np.random.default_rng(seed)
    return [(0.3 * rng.uniform(-1.0, 1.0, 6)).astype(np.float32) for _ in range(n)]


def gym_steps_per_second(make: Callable[[], Any], steps: int) -> float:
    """Steps per wall second of a Gymnasium env over ``steps`` steps (resets not timed)."""
    env = make()
    env.reset(seed=0)
    actions = _actions(steps)
    step = env.step
    wall = 0.0
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = step(a)
        if terminated or truncated:
            wall += time.perf_counter() - start
            env.reset()
            start = time.perf_counter()
    wall += time.perf_counter() - start
    return steps / wall


def parallel_steps_per_second(steps: int, magbots: int = 2) -> float:
    """Steps per wall second of the PettingZoo parallel env (one step advances every MagBot)."""
    from magbot6d.envs import parallel_env

    env = parallel_env(magbots=magbots, workspace_mode="clip")
    env.reset(seed=0)
    actions = _actions(steps * magbots)
    agents = env.possible_agents
    wall = 0.0
    start = time.perf_counter()
    for k in range(steps):
        env.step({a: actions[magbots * k + i] for i, a in enumerate(env.agents if env.agents else agents)})
        if not env.agents:
            wall += time.perf_counter() - start
            env.reset()
            start = time.perf_counter()
    wall += time.perf_counter() - start
    return steps / wall


def step_breakdown(steps: int) -> dict[str, float]:
    """Microseconds per PlatformReach step (unwrapped) in each part of it.

    ``backend``: the step's 10 setpoint rows through the simulation backend, the physics included
    (``backends.sim_batch.run_blocks`` in ``envs.batch.advance_all``, or ``motion.execution.stream`` where a chunk
    takes the usual loop); ``guard``: the one guard on those rows
    (``check_plan``); ``filter``: the jerk-limited setpoints (``SetpointFilter.rows``); ``adapter``: the rest
    (action, workspace check, the plan's construction, observation, reward, info).
    """
    import magbot6d.envs.batch as batch
    import magbot6d.motion.execution as execution
    from magbot6d.envs import PlatformReachEnv
    from magbot6d.envs.setpoints import SetpointFilter

    spent = {"backend": 0.0, "guard": 0.0, "filter": 0.0}

    def timed(name: str, inner: Callable[..., Any]) -> Callable[..., Any]:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            try:
                return inner(*args, **kwargs)
            finally:
                spent[name] += time.perf_counter() - start

        return wrapper

    originals = execution.stream, execution.check_plan, SetpointFilter.rows, batch.run_blocks
    execution.stream = timed("backend", originals[0])  # type: ignore[assignment]
    execution.check_plan = timed("guard", originals[1])  # type: ignore[assignment]
    SetpointFilter.rows = timed("filter", originals[2])  # type: ignore[method-assign]
    batch.run_blocks = timed("backend", originals[3])  # type: ignore[assignment]
    try:
        env = PlatformReachEnv(workspace_mode="clip")
        env.reset(seed=0)
        actions = _actions(steps)
        total = 0.0
        start = time.perf_counter()
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                total += time.perf_counter() - start
                env.reset()
                start = time.perf_counter()
        total += time.perf_counter() - start
    finally:
        execution.stream, execution.check_plan, SetpointFilter.rows, batch.run_blocks = originals  # type: ignore[method-assign]
    out = {k: 1e6 * v / steps for k, v in spent.items()}
    out["adapter"] = 1e6 * total / steps - sum(out.values())
    return out


def reset_times(repeats: int) -> dict[str, float]:
    """Milliseconds per reset: construction, home reset (restores the settled state), settling reset."""
    from magbot6d.envs import PlatformReachEnv

    start = time.perf_counter()
    env = PlatformReachEnv()
    make_ms = 1e3 * (time.perf_counter() - start)
    home = []
    settle = []
    for k in range(repeats):
        start = time.perf_counter()
        env.reset(seed=k)
        home.append(1e3 * (time.perf_counter() - start))
        start = time.perf_counter()
        env.reset(seed=k, options={"start": (0.45, 0.35, 0.23, 0.0, 0.0, 0.0)})
        settle.append(1e3 * (time.perf_counter() - start))
    return {"make": make_ms, "home": statistics.median(home), "start_pose": statistics.median(settle)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", action="store_true", help="print one JSON object and nothing else")
    parser.add_argument("--steps", type=int, default=1000, help="environment steps per repeat (default 1000)")
    parser.add_argument("--repeats", type=int, default=3, help="repeats; the median is reported (default 3)")
    parser.add_argument("--cpu", type=int, default=None, help="pin the process to this core first")
    args = parser.parse_args()
    if args.steps < 1 or args.repeats < 1:
        parser.error("--steps and --repeats must be >= 1")
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if args.cpu is not None:
        os.sched_setaffinity(0, {args.cpu})
    import gymnasium as gym

    from magbot6d.envs import REACH_ID, TRANSPORT_ID

    def median(fn: Callable[[], float]) -> float:
        return statistics.median(fn() for _ in range(args.repeats))

    n = args.steps
    reach = median(lambda: gym_steps_per_second(lambda: gym.make(REACH_ID, workspace_mode="clip"), n))
    transport = median(lambda: gym_steps_per_second(lambda: gym.make(TRANSPORT_ID, workspace_mode="clip"), n))
    parallel = median(lambda: parallel_steps_per_second(n))
    split = [step_breakdown(n) for _ in range(args.repeats)]
    part = {k: statistics.median(v[k] for v in split) for k in ("backend", "guard", "filter", "adapter")}
    resets = reset_times(max(3, args.repeats))
    result = {
        "control_period_s": 0.01,
        "steps": n,
        "repeats": args.repeats,
        "reach_steps_per_s": round(reach, 1),
        "transport_steps_per_s": round(transport, 1),
        "parallel_2_magbots_steps_per_s": round(parallel, 1),
        "reach_simulation_us_per_step": round(part["backend"], 1),
        "reach_guard_us_per_step": round(part["guard"], 1),
        "reach_filter_us_per_step": round(part["filter"], 1),
        "reach_adapter_us_per_step": round(part["adapter"], 1),
        "load_average_1min": round(os.getloadavg()[0], 2),
        "reset_ms": {k: round(v, 2) for k, v in resets.items()},
        "target_steps_per_s": TARGET,
        "meets_target": reach >= TARGET and transport >= TARGET,
        "cpus_allowed": len(os.sched_getaffinity(0)),
    }
    if args.json:
        print(json.dumps(result))
        return
    print(f"environment speed, 10 ms control period (10 x 1 ms physics), {n} steps, median of {args.repeats}")
    print(f"  PlatformReach-v0          {reach:8.0f} steps/s  ({1e3 / reach:.2f} ms per step)")
    print(f"  PayloadTransport-v0       {transport:8.0f} steps/s  ({1e3 / transport:.2f} ms per step)")
    print(f"  parallel env, 2 MagBots   {parallel:8.0f} steps/s  ({1e3 / parallel:.2f} ms per step, both agents)")
    print(f"  reach step, backend       {part['backend']:8.0f} us  (10 rows through SimBackend, physics included)")
    print(f"  reach step, guard         {part['guard']:8.0f} us  (check_plan on the 10 rows)")
    print(f"  reach step, filter        {part['filter']:8.0f} us  (jerk-limited setpoints, ruckig)")
    print(f"  reach step, adapter       {part['adapter']:8.0f} us  (action, workspace check, plan, obs., reward)")
    print(
        f"  reset: make {resets['make']:.1f} ms, home {resets['home']:.2f} ms, "
        f"settling at a start pose {resets['start_pose']:.1f} ms"
    )
    verdict = "meets" if result["meets_target"] else "MISSES"
    print(f"  target >= {TARGET:.0f} steps/s for one environment: {verdict} it")


if __name__ == "__main__":
    main()
