"""Scaling out: a docking sweep on 1 and 2 local workers and a local Ray head, and the vectorised reach env.

Docking: ``run_docking(trials)`` (placement-noise trials, each a fresh seeded simulation; no misplacement
offsets) with ``Execution(workers=1)``, ``Execution(workers=2)`` and ``Execution(workers=2, ray="local")``, wall time
of each and whether the success tables (drop-off and pick-up rates, every trial's verdict) are identical to the
one-worker table. The local processes' start (fork) is inside their figure. For Ray the start-up is measured on its
own and reported both ways: ``ray_startup_s`` is the head's start (``ray.init`` with the arguments
:mod:`magbot6d.experiments.parallel` uses) plus a warm-up round that has each of its worker processes import the
simulation; ``wall_s.ray_local`` is the sweep on the started, warm cluster, and ``wall_s.ray_local_cold`` the two
added (what a first ``--ray local`` call of a process costs). Target (issue 16): 200 trials, workers 2 >= 1.8x and
Ray local >= 1.6x faster than workers 1 on 2 cores (``speedup_over_workers_1``), identical tables.

Vectorised env: steps per second (sub-environment steps, i.e. num_envs per ``step`` call) of
:class:`magbot6d.envs.vector.ReachVectorEnv` against one :class:`~magbot6d.envs.reach.PlatformReachEnv`, with
the same seeded moderate random actions in ``workspace_mode="clip"``; resets (autoreset) included in both; medians
of ``--repeats``; for ``--num-envs`` and every ``--env-sizes`` count (``reach_vector_speedup_by_envs``: over one
env). ``reach_vector_ceiling_steps_per_s``: cores x MuJoCo's own mj_step rate on the scene / 10, what the vector
env would give if nothing but the physics cost anything. Target: >= 5,000 steps/s on 2 cores.

GPU path (``--device warp``, the ``gpu`` extra): the same vectorised env with its physics as one MuJoCo Warp batch
(``ReachVectorEnv(device="warp")``) on a CUDA GPU, steps per second and the device's name; the first step (Warp
loading or compiling its kernels) is timed apart as ``first_step_s``. ``--device warp-cpu`` runs it on Warp's CPU
device: a correctness path for machines without a GPU, not a speed figure. Without a CUDA device ``--device warp``
stops with ``error: ...`` (exit 2) naming the devices Warp found.

    python benchmarks/bench_scale.py --json
    python benchmarks/bench_scale.py --docking-only --json                  # the 200-trial docking sweep alone
    python benchmarks/bench_scale.py --docking-only --docking-trials 8 --json  # a quick check of the same
    python benchmarks/bench_scale.py --device warp --num-envs 1024 --env-steps 102400 --json   # on a GPU machine
    python benchmarks/bench_scale.py --device warp-cpu --num-envs 4 --env-steps 80 --agree-steps 50 --json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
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


def _import_simulation(_: int) -> int:
    """A warm-up task: import what a docking trial needs in the worker (returns the worker's process id)."""
    import magbot6d.experiments.docking
    import magbot6d.sim  # noqa: F401

    return os.getpid()


def start_ray(workers: int) -> float:
    """Start a local Ray head as ``Execution(ray="local")`` does and warm its workers up; seconds it took."""
    import ray

    from magbot6d.experiments.parallel import Execution, run_tasks

    start = time.perf_counter()
    ray.init(
        num_cpus=workers,
        include_dashboard=False,
        log_to_driver=False,
        configure_logging=False,
        _node_ip_address="127.0.0.1",
    )
    # One task per CPU, twice over, so every worker process Ray keeps has imported the simulation.
    warm = Execution(workers=workers, ray="local")
    run_tasks(_import_simulation, list(range(2 * workers)), warm, label="ray warm-up")
    return time.perf_counter() - start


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


def warp_env_steps_per_second(num_envs: int, steps: int, device: str) -> dict[str, Any]:
    """The vector env on MuJoCo Warp: steps per second after the first step, the device, the first step's time."""
    import numpy as np

    from magbot6d.envs.vector import ReachVectorEnv

    rng = np.random.default_rng(0)
    vec = ReachVectorEnv(num_envs, device=device, workspace_mode="clip")
    vec.reset(seed=0)
    calls = max(1, steps // num_envs)
    actions = (0.3 * rng.uniform(-1.0, 1.0, (calls + 1, num_envs, 6))).astype(np.float32)
    start = time.perf_counter()
    vec.step(actions[0])
    first = time.perf_counter() - start
    # CPU time of the batched physics (the device steps and transfers) against the whole step: the rest is the
    # per-sub-environment Python (request, setpoint filter, guard, inputs, observation, reward), which stays on a GPU.
    batch = vec._batch  # type: ignore[attr-defined]
    physics = [0.0]
    step_batch = batch.step

    def timed(*args: Any) -> Any:
        begin = time.process_time()
        try:
            return step_batch(*args)
        finally:
            physics[0] += time.process_time() - begin

    batch.step = timed
    start, cpu_start = time.perf_counter(), time.process_time()
    for a in actions[1:]:
        vec.step(a)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    name = getattr(vec, "device_name", device)
    vec.close()
    return {
        "device": device,
        "device_name": name,
        "num_envs": num_envs,
        "steps_per_s": round(calls * num_envs / wall, 1),
        "first_step_s": round(first, 2),
        "physics_cpu_s_per_step_call": round(physics[0] / calls, 4),
        "python_cpu_ms_per_sub_env_step": round((cpu - physics[0]) / (calls * num_envs) * 1e3, 3),
        "speed_figure": device == "warp",
    }


def warp_agreement(steps: int, device: str) -> dict[str, Any]:
    """The largest differences between two worlds on ``device`` and two CPU sub-environments over ``steps`` steps of
    the same seeded random actions (clip mode): poses in mm and mrad, mover velocities in mm/s, rewards."""
    import numpy as np

    from magbot6d.envs.vector import ReachVectorEnv

    kwargs: dict[str, Any] = {"workspace_mode": "clip", "time_limit": 5.0}
    warp, cpu = ReachVectorEnv(2, device=device, **kwargs), ReachVectorEnv(2, threads=1, **kwargs)
    start, _ = warp.reset(seed=11)
    cpu.reset(seed=11)
    rng = np.random.default_rng(1)
    slices = {
        "platform_position_mm": (np.r_[0:3], 1e3),
        "platform_angle_mrad": (np.r_[3:6], 1e3),
        "mover_position_mm": (np.r_[18:21, 24:27], 1e3),
        "mover_angle_mrad": (np.r_[21:24, 27:30], 1e3),
        "mover_linear_velocity_mm_s": (np.r_[30:33, 36:39], 1e3),
    }
    worst = dict.fromkeys([*slices, "reward"], 0.0)
    for _ in range(steps):
        actions = rng.uniform(-1.0, 1.0, (2, 6)).astype(np.float32)
        oa, ra, *_ = warp.step(actions)
        ob, rb, *_ = cpu.step(actions)
        for key, (index, unit) in slices.items():
            worst[key] = max(worst[key], float(np.abs(oa[:, index] - ob[:, index]).max()) * unit)
        worst["reward"] = max(worst["reward"], float(np.abs(ra - rb).max()))
    moved = float(np.abs(oa[:, 0:3] - start[:, 0:3]).max()) * 1e3
    warp.close()
    cpu.close()
    return {"steps": steps, "platform_moved_mm": round(moved, 1), **{k: float(f"{v:.3g}") for k, v in worst.items()}}


def mj_step_ceiling(seconds: float = 1.0) -> float:
    """Environment steps per second the cores could give if MuJoCo were all an env step cost: ``cores x mj_step
    rate / 10`` (10 physics steps of 1 ms per step), mj_step timed on the reach env's own scene here."""
    import mujoco

    from magbot6d.envs.reach import PlatformReachEnv

    env = PlatformReachEnv()
    env.reset(seed=0)
    model, data = env.adapter.sim.model, env.adapter.sim.data
    count = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(100):
            mujoco.mj_step(model, data)
        count += 100
    rate = count / (time.perf_counter() - start)
    return len(os.sched_getaffinity(0)) * rate / 10.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", action="store_true", help="print one JSON object and nothing else")
    parser.add_argument("--docking-trials", type=int, default=200, help="docking trials (default 200; 0: skip)")
    parser.add_argument("--no-ray", action="store_true", help="skip the Ray run")
    parser.add_argument("--docking-only", action="store_true", help="only the docking sweep (no vector env)")
    parser.add_argument("--env-steps", type=int, default=2000, help="sub-environment steps timed (default 2000)")
    parser.add_argument("--num-envs", type=int, default=8, help="sub-environments of the vector env (default 8)")
    parser.add_argument(
        "--device",
        default="cpu",
        help="cpu (default: the docking sweep and the CPU vector env), warp (the vector env on MuJoCo Warp, a CUDA "
        "GPU) or warp-cpu (the same on Warp's CPU device: correctness only, not a speed figure)",
    )
    parser.add_argument(
        "--agree-steps",
        type=int,
        default=0,
        help="with --device warp/warp-cpu: also compare two worlds with two CPU sub-environments over this many "
        "steps (largest differences; default 0: skip)",
    )
    parser.add_argument(
        "--env-sizes",
        default="1,8,32",
        help="comma-separated sub-environment counts also timed on 2 threads (default 1,8,32; '' to skip)",
    )
    parser.add_argument("--repeats", type=int, default=3, help="repeats of each env timing; the median (default 3)")
    args = parser.parse_args()
    if args.device != "cpu":
        from magbot6d.errors import ConfigError

        if args.num_envs < 1 or args.env_steps < 1 or args.agree_steps < 0:
            print("error: --num-envs and --env-steps must be >= 1, --agree-steps >= 0", file=sys.stderr)
            sys.exit(2)
        out_dev: dict[str, Any] = {"cores": len(os.sched_getaffinity(0)), "load_average_1min_start": os.getloadavg()[0]}
        print(f"vector env on {args.device} (the first step loads or compiles Warp's kernels) ...", file=sys.stderr)
        try:
            out_dev["reach_vector_env"] = warp_env_steps_per_second(args.num_envs, args.env_steps, args.device)
            if args.agree_steps:
                print(f"agreement with the CPU path over {args.agree_steps} steps ...", file=sys.stderr)
                out_dev["agreement_with_cpu_path"] = warp_agreement(args.agree_steps, args.device)
        except ConfigError as exc:
            print(f"error: {exc}", file=sys.stderr)
            sys.exit(2)
        out_dev["load_average_1min_end"] = os.getloadavg()[0]
        print(json.dumps(out_dev) if args.json else "\n".join(f"{k}: {v}" for k, v in out_dev.items()))
        return
    if args.docking_trials < 0 or (args.docking_only and args.docking_trials == 0):
        parser.error("--docking-trials must be >= 1 with --docking-only (>= 0 otherwise)")
    out: dict[str, Any] = {"cores": len(os.sched_getaffinity(0)), "load_average_1min_start": os.getloadavg()[0]}
    if not args.docking_only:
        try:
            sizes = sorted({int(v) for v in args.env_sizes.split(",") if v.strip()} - {args.num_envs})
        except ValueError:
            parser.error(f"--env-sizes takes whole numbers separated by commas, got {args.env_sizes!r}")
        if any(v < 1 for v in sizes) or args.repeats < 1:
            parser.error("--env-sizes must be >= 1 and --repeats >= 1")

        def median(num_envs: int, threads: int) -> float:
            runs = [env_steps_per_second(num_envs, threads, args.env_steps) for _ in range(args.repeats)]
            return statistics.median(runs)

        single = median(0, 1)
        vector = median(args.num_envs, 2)
        rates = {"one_env": round(single, 1), f"vector_{args.num_envs}_envs_2_threads": round(vector, 1)}
        for size in sizes:
            rates[f"vector_{size}_envs_2_threads"] = round(median(size, 2), 1)
        out["reach_env_steps_per_s"] = rates
        out["reach_vector_speedup"] = round(vector / single, 2)
        out["reach_vector_speedup_by_envs"] = {
            key.split("_")[1]: round(value / single, 2) for key, value in rates.items() if key.startswith("vector_")
        }
        out["reach_vector_ceiling_steps_per_s"] = round(mj_step_ceiling(), 1)
    if args.docking_trials > 0:
        runs: dict[str, tuple[float, Any]] = {}
        modes = [("workers_1", 1, None), ("workers_2", 2, None)] + ([] if args.no_ray else [("ray_local", 2, "local")])
        startup = None
        for name, workers, ray in modes:
            if ray is not None:
                print("starting a local Ray head and warming its workers up ...", file=sys.stderr)
                startup = start_ray(workers)
            print(f"docking {args.docking_trials} trials on {name} ...", file=sys.stderr)
            runs[name] = docking(args.docking_trials, workers, ray)
        wall = {k: v[0] for k, v in runs.items()}
        if startup is not None:
            wall["ray_local_cold"] = wall["ray_local"] + startup
        base = wall["workers_1"]
        table = runs["workers_1"][1]
        out["docking"] = {
            "trials": args.docking_trials,
            "wall_s": {k: round(v, 2) for k, v in wall.items()},
            "ray_startup_s": None if startup is None else round(startup, 2),
            "speedup_over_workers_1": {k: round(base / v, 2) for k, v in wall.items()},
            "identical_success_tables": all(v[1] == table for v in runs.values()),
            "identical_to_workers_1": {k: v[1] == table for k, v in runs.items()},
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
