"""How ``benchmarks/docs_figures.py`` writes the simulation-speed figures (docs/scaling.md, docs/simulation.md) from
the stored results of ``bench_sim.py`` and ``bench_scale.py``. Every number is read from a result."""

from __future__ import annotations

from typing import Any

from docs_figures_stamp import Results, stamp


def scaling(results: Results) -> str:
    """Rollout against the Python loop, beside ``mj_step``; the vector env against one env."""
    sim, scale = results["sim"]["result"], results["scale_envs"]["result"]
    plan, over = sim["plan_rtf_1_magbot"], sim["plan_rtf_over_mj_step"]
    envs = scale["reach_env_steps_per_s"]
    vector_key = next(k for k in envs if k.startswith("vector_"))
    n = vector_key.split("_")[1]
    return (
        "\n\n| what | measured |\n|---|---|\n"
        f"| planned motion, 1 MagBot, rollout / Python loop (default backend, wrench feed-forward on) "
        f"| {sim['rollout_speedup']:.1f}x (RTF {plan['rollout']:.2f} vs {plan['python_loop']:.2f}) |\n"
        f"| the same without the wrench feed-forward | {sim['rollout_speedup_no_wrench_ff']:.1f}x (RTF "
        f"{plan['rollout_no_wrench_ff']:.2f} vs {plan['python_loop_no_wrench_ff']:.2f}); the rollout at "
        f"{over['rollout_no_wrench_ff']:.2f}x MuJoCo's own `mj_step` rate on the scene "
        f"({sim['mj_step_per_s']:,.0f} steps/s) |\n"
        f"{_whole_motion_row(sim)}"
        f"{_magbots_row(sim)}"
        f"| vector reach env, {n} envs on 2 threads, against one env | {envs[vector_key]:.0f} vs "
        f"{envs['one_env']:.0f} steps/s ({scale['reach_vector_speedup']:.2f}x) |\n"
        f"{_vector_sizes_row(scale)}\n"
        f"{_targets(sim, scale['reach_env_steps_per_s'][vector_key])} "
        f"({stamp(results['sim'], results['scale_envs'])})\n\n"
    )


def _vector_sizes_row(scale: dict[str, Any]) -> str:
    """The vector env by number of sub-environments, beside the ceiling MuJoCo sets (results of bench_scale.py from
    before these keys existed give no row)."""
    by_envs = scale.get("reach_vector_speedup_by_envs")
    ceiling = scale.get("reach_vector_ceiling_steps_per_s")
    if not by_envs or ceiling is None:
        return ""
    envs = scale["reach_env_steps_per_s"]
    sizes = sorted(by_envs, key=int)
    rates = " / ".join(f"{envs[f'vector_{k}_envs_2_threads']:.0f}" for k in sizes)
    gains = " / ".join(f"{by_envs[k]:.2f}x" for k in sizes)
    return (
        f"| vector reach env on 2 threads, {' / '.join(sizes)} envs | {rates} steps/s ({gains} one env); the "
        f"ceiling if the physics were all a step cost (cores x `mj_step` rate / 10): {ceiling:,.0f} steps/s |\n"
    )


def _whole_motion_row(sim: dict[str, Any]) -> str:
    """The planned motion with the whole motion queued at once, and the ceiling ``mj_step`` sets (results of
    bench_sim.py from before these keys existed give no row)."""
    whole = sim.get("plan_rtf_1_magbot_whole_motion_queued")
    over = sim.get("plan_rtf_over_mj_step_whole_motion_queued")
    if whole is None or over is None or "mj_step_rtf" not in sim:
        return ""
    return (
        f"| the same, the whole motion queued at once (one rollout), with / without the wrench feed-forward "
        f"| RTF {whole['rollout']:.2f} / {whole['rollout_no_wrench_ff']:.2f} ({over['rollout']:.2f}x / "
        f"{over['rollout_no_wrench_ff']:.2f}x `mj_step`) |\n"
        f"| MuJoCo's own `mj_step` on the scene as a real-time factor (the ceiling of every figure above) "
        f"| RTF {sim['mj_step_rtf']:.2f} |\n"
    )


def _magbots_row(sim: dict[str, Any]) -> str:
    """One and two MagBots each following a planned motion, every 100-row block of all of them in one rollout,
    beside ``mj_step`` on their own scene (results from before these keys existed give no row)."""
    rtf = sim.get("rollout_rtf_magbots")
    over = sim.get("rollout_rtf_over_mj_step_magbots")
    ceiling = sim.get("mj_step_rtf_magbots")
    if not rtf or not over or not ceiling:
        return ""
    parts = [
        f"{n} MagBot{'s' if n != '1' else ''}: RTF {rtf[n]:.2f} ({over[n]:.2f}x `mj_step`, RTF {ceiling[n]:.2f})"
        for n in rtf
    ]
    return (
        "| MagBots each on a planned motion, every 100-row block of all of them in one rollout (setpoints, wrench "
        f"feed-forward and physics; no guard or record) | {'; '.join(parts)} |\n"
    )


def _targets(sim: dict[str, Any], vector: float) -> str:
    """The scaling targets against these figures: one MagBot's planned motion at RTF >= 30 and >= 0.8x ``mj_step``
    (the rollout, default backend), the vector env >= 5,000 steps/s on 2 cores."""
    checks = [
        ("RTF >= 30 for one MagBot's planned motion", sim["plan_rtf_1_magbot"]["rollout"] >= 30.0),
        (">= 0.8x `mj_step` in 100-row blocks", sim["plan_rtf_over_mj_step"]["rollout"] >= 0.8),
    ]
    whole = sim.get("plan_rtf_over_mj_step_whole_motion_queued")
    if whole is not None:  # results from before the whole-motion figure have no such key
        checks.append((">= 0.8x `mj_step` with the whole motion queued", whole["rollout"] >= 0.8))
    checks += [
        ("the vector env >= 5,000 steps/s", vector >= 5000.0),
    ]
    met = [name for name, ok in checks if ok]
    missed = [name for name, ok in checks if not ok]
    return f"Targets met here: {', '.join(met) or 'none'}; not met: {', '.join(missed) or 'none'}."


def simulation_speed(results: Results) -> str:
    """The per-step real-time factor for 1, 2, 4 MagBots and the raw ``mj_step`` rate."""
    sim = results["sim"]["result"]
    rtf = ", ".join(f"{value:.1f} for {n} MagBot{'s' if n != '1' else ''}" for n, value in sim["rtf"].items())
    rate = sim["mj_step_per_s"]
    return (
        f"RTF {rtf} (more than one on 8 x 4 tiles); raw mj_step {rate:,.0f} steps/s ({1e6 / rate:.0f} us); "
        f"{stamp(results['sim'])}"
    )
