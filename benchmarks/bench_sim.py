"""Speed of the simulation: real-time factor with the controller and per-step setpoints, and raw mj_step rate.

Motion: each MagBot follows x = x0 + 80 cos t, y = y0 + 80 sin t, z = 240 + 30 sin 3.5t (mm)
around its default pose, at a 1 ms step; every step writes the platform setpoint (with velocity and
acceleration feed-forward) through the public API, ``Simulation.set_platform_target``, then ``step()``.
Real-time factor = simulated seconds per wall second on one core, median of repeats. A ratio to ``mj_step`` is the
median over repeats of each repeat's ratio, every repeat measuring the ``mj_step`` rate right before its planned
motions (the load of a shared machine drifts between minutes).

Side by side in the same run: one MagBot following a *planned* motion (``circle_sine_z``, the motion's plan through
the simulation backend and the one execution loop, ``magbot6d.motion.run.run``), with the backend stepping MuJoCo
from Python once per 1 ms (``rollout=False``) and running each setpoint block in one ``mujoco.rollout`` call
(``rollout=True``, the default), each with and without the MagBot inverse-dynamics wrench feed-forward (computed
in Python per 20 ms knot, once for the whole motion, :meth:`SimBackend.prepare`); and MuJoCo's own ``mj_step``
rate on the same scene, the ceiling of any real-time factor here (``mj_step_rtf``: steps per second x 1 ms). The
planned motion runs with ``run``'s default 100 setpoints queued ahead (one rollout per 100-row block) and, as
``plan_rtf_1_magbot_whole_motion_queued``, with the whole motion queued at once (one rollout for all of it: what is
left then is the cost per row: the rollout's, the guard's and the feed-forward's; the executed cycles reach the record
as arrays, ``StateBlock``, not one Python object each). ``rollout_rtf_magbots``: one and two MagBots (two on 8 x 4
tiles) each following a planned ``circle_sine_z`` around its own default pose, every 100-row block of all of them in
one rollout (their setpoints, wrench feed-forward and physics; no guard or record: the cell backend has no rollout
path), with ``rollout_rtf_over_mj_step_magbots`` against ``mj_step`` on the same scene (``mj_step_rtf_magbots``).

    python benchmarks/bench_sim.py            # table
    python benchmarks/bench_sim.py --json     # one JSON object on stdout
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import time
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from magbot6d.geometry import Plant
    from magbot6d.sim import Simulation

RADIUS = 0.080
"""Circle radius, m."""
Z_MEAN, Z_AMPLITUDE, Z_OMEGA = 0.240, 0.030, 3.5
"""Height sine: mean (m), amplitude (m), angular frequency (rad/s)."""


def circle_setpoint(t: float, x0: float, y0: float) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    """Pose, velocity and acceleration of the circle-plus-sine-z motion at time t (SI)."""
    c, s = math.cos(t), math.sin(t)
    sz, cz = math.sin(Z_OMEGA * t), math.cos(Z_OMEGA * t)
    pose = (x0 + RADIUS * c, y0 + RADIUS * s, Z_MEAN + Z_AMPLITUDE * sz, 0.0, 0.0, 0.0)
    vel = (-RADIUS * s, RADIUS * c, Z_AMPLITUDE * Z_OMEGA * cz, 0.0, 0.0, 0.0)
    acc = (-RADIUS * c, -RADIUS * s, -Z_AMPLITUDE * Z_OMEGA**2 * sz, 0.0, 0.0, 0.0)
    return pose, vel, acc


def make_simulation(magbots: int) -> tuple[Simulation, list[tuple[float, float]]]:
    """The lab plant for one MagBot, an 8 x 4 tile layout for more."""
    from magbot6d.sim import Simulation

    sim = Simulation(plant=bench_plant(magbots), magbots=magbots, timestep=0.001)
    centres = [(p.x - RADIUS, p.y) for p in sim.default_poses()]
    start = [circle_setpoint(0.0, x0, y0)[0] for x0, y0 in centres]
    sim.reset(start if magbots > 1 else start[0])
    return sim, centres


def real_time_factor(magbots: int, seconds: float) -> float:
    """Simulated seconds per wall second for ``magbots`` MagBots following the motion."""
    sim, centres = make_simulation(magbots)
    dt = sim.timestep
    steps = round(seconds / dt)
    set_target = sim.set_platform_target
    step = sim.step
    start = time.perf_counter()
    for k in range(steps):
        t = k * dt  # the setpoint of the instant the step starts from (sim.time)
        for b, (x0, y0) in enumerate(centres):
            pose, vel, acc = circle_setpoint(t, x0, y0)
            set_target(pose, vel, acc, b)
        step()
    wall = time.perf_counter() - start
    return steps * dt / wall


def mj_step_rate(seconds: float) -> float:
    """Raw mj_step calls per second on the one-MagBot scene (controller inside MuJoCo, no Python setpoints)."""
    import mujoco

    sim, _ = make_simulation(1)
    m, d = sim.model, sim.data
    steps = round(seconds / sim.timestep)
    start = time.perf_counter()
    mujoco.mj_step(m, d, steps)
    return steps / (time.perf_counter() - start)


def plan_rtf(rollout: bool, wrench_feedforward: bool, seconds: float, lookahead: int = 100) -> float:
    """Simulated seconds per wall second of ``run(circle_sine_z, SimBackend)`` over about ``seconds`` of motion,
    ``lookahead`` setpoints queued ahead (``run``'s default 100; 0: the whole motion at once)."""
    from magbot6d.backends.sim import SimBackend
    from magbot6d.motion.motions import circle_sine_z
    from magbot6d.motion.run import run
    from magbot6d.sim import Simulation

    traj = circle_sine_z(turns=max(0.05, seconds / (2.0 * math.pi)))
    sim = Simulation()
    sim.reset(traj.start_pose)
    backend = SimBackend(sim, rollout=rollout, wrench_feedforward=wrench_feedforward)
    start = time.perf_counter()
    record = run(traj, backend, lookahead=lookahead if lookahead > 0 else len(traj))
    wall = time.perf_counter() - start
    return len(record.time) * backend.cycle_period / wall


def bench_plant(magbots: int) -> Plant:
    """The plant of :func:`make_simulation`: the lab plant for one MagBot, 8 x 4 tiles for more."""
    from magbot6d.geometry import LAB_PLANT, Plant, TileLayout

    return LAB_PLANT if magbots == 1 else Plant(tiles=TileLayout(columns=8, rows=4), name="bench")


def mj_step_rate_magbots(magbots: int, seconds: float) -> float:
    """Raw mj_step calls per second on the scene of ``magbots`` MagBots (as :func:`mj_step_rate`)."""
    import mujoco

    sim, _ = make_simulation(magbots)
    steps = round(seconds / sim.timestep)
    start = time.perf_counter()
    mujoco.mj_step(sim.model, sim.data, steps)
    return steps / (time.perf_counter() - start)


def rollout_rtf_magbots(magbots: int, seconds: float, lookahead: int = 100) -> float:
    """Simulated seconds per wall second of ``magbots`` MagBots each following a planned ``circle_sine_z`` around
    its own default pose, every ``lookahead``-row block of all of them in one ``mujoco.rollout`` call.

    Timed: each MagBot's setpoints (IK) and wrench feed-forward for the whole motion, then per block the MuJoCo
    inputs of every MagBot (:meth:`BlockRollout.controls`) and the guarded rollout (:meth:`BlockRollout.run_controls`).
    Not in it: the plan's guard and the record (the cell backend has no rollout path: this is the physics and the
    setpoints of several MagBots inside MuJoCo, the part the one-MagBot planned motion shares with it)."""
    from magbot6d.backends.sim_rollout import block_inputs
    from magbot6d.motion.feedforward import wrench_feedforward
    from magbot6d.motion.motions import circle_sine_z
    from magbot6d.sim import Simulation
    from magbot6d.sim.dynamics import load_model
    from magbot6d.sim.rollout import BlockRollout

    plant = bench_plant(magbots)
    sim = Simulation(plant=plant, magbots=magbots, timestep=0.001)
    turns = max(0.05, seconds / (2.0 * math.pi))
    trajs = [circle_sine_z(plant, centre=(p.x - RADIUS, p.y), turns=turns) for p in sim.default_poses()]
    sim.reset([t.start_pose for t in trajs] if magbots > 1 else trajs[0].start_pose)
    runners = [BlockRollout(sim, m) for m in range(magbots)]
    models = [load_model(sim, m) for m in range(magbots)]
    start = time.perf_counter()
    blocks = [wrench_feedforward(t.to_setpoints(plant), model) for t, model in zip(trajs, models, strict=True)]
    for m, block in enumerate(blocks):
        assert block.wrench_feedforward is not None
        sim.hand_over_feedforward(m, block.wrench_feedforward[0])  # bumpless, as the backend starts it
    rows = min(len(b) for b in blocks)
    for k in range(0, rows, lookahead):
        control = None
        for runner, block in zip(runners, blocks, strict=True):
            part = block.slice(k, min(k + lookahead, rows))
            inputs = block_inputs(part, len(part), part.wrench_feedforward, True, 1, False)
            control = runner.controls(inputs, control)
        assert control is not None
        if not runners[0].run_controls(control):
            raise RuntimeError(f"the {magbots}-MagBot rollout diverged at row {k}")
    wall = time.perf_counter() - start
    return rows * sim.timestep / wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", action="store_true", help="print one JSON object and nothing else")
    parser.add_argument("--seconds", type=float, default=3.0, help="simulated seconds per repeat (default 3)")
    parser.add_argument("--repeats", type=int, default=3, help="repeats; the median is reported (default 3)")
    parser.add_argument("--magbots", type=int, nargs="+", default=[1, 2, 4], help="MagBot counts (default 1 2 4)")
    args = parser.parse_args()
    if args.seconds <= 0 or args.repeats < 1:
        parser.error("--seconds must be > 0 and --repeats >= 1")
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    rtf = {
        str(n): statistics.median(real_time_factor(n, args.seconds) for _ in range(args.repeats)) for n in args.magbots
    }
    # Interleaved: each repeat measures mj_step's rate right before its planned motions, so a ratio to mj_step
    # compares two figures of the same moment (on a shared machine the load drifts between minutes).
    modes = [
        (f"{'rollout' if fast else 'python_loop'}{'' if ff else '_no_wrench_ff'}", fast, ff, 100)
        for ff in (True, False)
        for fast in (False, True)
    ]
    modes += [(f"whole:rollout{'' if ff else '_no_wrench_ff'}", True, ff, 0) for ff in (True, False)]
    rates: list[float] = []
    runs: dict[str, list[float]] = {name: [] for name, *_ in modes}
    ratios: dict[str, list[float]] = {name: [] for name, *_ in modes}
    for _ in range(args.repeats):
        rates.append(mj_step_rate(args.seconds))
        for name, fast, ff, lookahead in modes:
            runs[name].append(plan_rtf(fast, ff, args.seconds, lookahead))
            ratios[name].append(runs[name][-1] / (rates[-1] * 0.001))
    # Several MagBots in one rollout per block, beside mj_step on the same scene (interleaved per repeat).
    counts = sorted({1, 2, *(n for n in args.magbots if n <= 2)})
    many: dict[str, list[float]] = {str(n): [] for n in counts}
    many_over: dict[str, list[float]] = {str(n): [] for n in counts}
    many_mj: dict[str, list[float]] = {str(n): [] for n in counts}
    for _ in range(args.repeats):
        for n in counts:
            many_mj[str(n)].append(mj_step_rate_magbots(n, args.seconds) * 0.001)
            many[str(n)].append(rollout_rtf_magbots(n, args.seconds))
            many_over[str(n)].append(many[str(n)][-1] / many_mj[str(n)][-1])
    rate = statistics.median(rates)
    plan = {name: statistics.median(v) for name, v in runs.items() if not name.startswith("whole:")}
    whole = {name[6:]: statistics.median(v) for name, v in runs.items() if name.startswith("whole:")}
    over = {name: statistics.median(v) for name, v in ratios.items() if not name.startswith("whole:")}
    over_whole = {name[6:]: statistics.median(v) for name, v in ratios.items() if name.startswith("whole:")}
    mj_rtf = rate * 0.001  # MuJoCo's own rate as a real-time factor at the 1 ms step
    if args.json:
        print(
            json.dumps(
                {
                    "rtf": {k: round(v, 2) for k, v in rtf.items()},
                    "mj_step_per_s": round(rate, 1),
                    "plan_rtf_1_magbot": {k: round(v, 2) for k, v in plan.items()},
                    "plan_rtf_over_mj_step": {k: round(v, 3) for k, v in over.items()},
                    "mj_step_rtf": round(mj_rtf, 2),
                    "plan_rtf_1_magbot_whole_motion_queued": {k: round(v, 2) for k, v in whole.items()},
                    "plan_rtf_over_mj_step_whole_motion_queued": {k: round(v, 3) for k, v in over_whole.items()},
                    "rollout_speedup": round(plan["rollout"] / plan["python_loop"], 2),
                    "rollout_speedup_no_wrench_ff": round(
                        plan["rollout_no_wrench_ff"] / plan["python_loop_no_wrench_ff"], 2
                    ),
                    "rollout_rtf_magbots": {k: round(statistics.median(v), 2) for k, v in many.items()},
                    "rollout_rtf_over_mj_step_magbots": {
                        k: round(statistics.median(v), 3) for k, v in many_over.items()
                    },
                    "mj_step_rtf_magbots": {k: round(statistics.median(v), 2) for k, v in many_mj.items()},
                    "load_average_1min": round(os.getloadavg()[0], 2),
                }
            )
        )
        return
    print(f"simulation speed, 1 ms step, {args.seconds:g} s simulated, median of {args.repeats}")
    print(f"{'MagBots':>8} {'RTF (sim s / wall s)':>22} {'us per step':>12}")
    for n, value in rtf.items():
        print(f"{n:>8} {value:>22.1f} {1e3 / value:>12.1f}")
    print(f"raw mj_step, 1 MagBot: {rate:,.0f} steps/s ({1e6 / rate:.1f} us per step)")
    print("one MagBot following a planned motion (simulation backend + run):")
    for name, value in plan.items():
        print(f"  {name:<28} RTF {value:6.1f}  ({over[name]:.2f} x mj_step)")
    print("the same with the whole motion queued at once (run(..., lookahead=len(motion))):")
    for name, value in whole.items():
        print(f"  {name:<28} RTF {value:6.1f}  ({over_whole[name]:.2f} x mj_step)")
    print("MagBots each following a planned motion, every 100-row block of all of them in one rollout:")
    for n in many:
        print(
            f"  {n} MagBot(s)  RTF {statistics.median(many[n]):6.1f}  "
            f"({statistics.median(many_over[n]):.2f} x mj_step, RTF {statistics.median(many_mj[n]):.1f})"
        )
    print(f"load average (1 min) {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
