"""Example 03: a short PPO run (stable-baselines3) on magbot6d/PlatformReach-v0, then an evaluation.

Not part of the package or CI: stable-baselines3 and torch are not dependencies of magbot6d. Run it in a
separate environment that has them (a CPU torch is enough)::

    python -m venv /tmp/sb3 && /tmp/sb3/bin/pip install stable-baselines3 torch -e ".[rl]"
    /tmp/sb3/bin/python examples/03_train_ppo_reach.py --timesteps 100000

The task is narrowed so that a short run shows learning: targets within +-100 mm in x and y of the home
pose and 215-265 mm in z, level (no tilt, no gamma), 3 s episodes, requests clipped into the workspace
rather than ending the episode. Observations and rewards are normalised with VecNormalize. The evaluation
runs the deterministic policy on 20 fixed seeds next to two baselines: doing nothing (zero action) and a
hand-tuned proportional controller on the target error. docs/rl.md records a result.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import magbot6d.envs  # noqa: F401  (registers the ids)
from magbot6d.envs import REACH_ID, TargetRange

TASK: dict[str, Any] = {
    "targets": TargetRange(xy_half_span=(0.10, 0.10), z=(0.215, 0.265), tilt=0.0, gamma=0.0, min_distance=0.03),
    "time_limit": 3.0,
    "workspace_mode": "clip",
}
EVAL_SEEDS = range(1000, 1020)


def make_env() -> gym.Env[Any, Any]:
    return gym.make(REACH_ID, **TASK)


def evaluate(policy: Any, label: str) -> dict[str, float]:
    """Mean final position error, success rate at the end and mean return over the evaluation seeds."""
    env = make_env()
    errors, successes, returns = [], [], []
    for seed in EVAL_SEEDS:
        obs, info = env.reset(seed=seed)
        total = 0.0
        while True:
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            total += float(reward)
            if terminated or truncated:
                break
        errors.append(info["position_error"])
        successes.append(info["is_success"])
        returns.append(total)
    result = {
        "final_position_error_mm": 1e3 * float(np.mean(errors)),
        "final_position_error_median_mm": 1e3 * float(np.median(errors)),
        "success_rate": float(np.mean(successes)),
        "mean_return": float(np.mean(returns)),
    }
    print(f"{label:>22}: final error {result['final_position_error_mm']:7.1f} mm mean, "
          f"{result['final_position_error_median_mm']:7.1f} mm median, success {result['success_rate']:4.0%}, "
          f"return {result['mean_return']:7.1f}")  # fmt: skip
    return result


def proportional_controller() -> Any:
    """Baseline: 10 rad/s on the target error, in action units (the environment's own rates)."""
    env: Any = make_env().unwrapped
    error = env.observation_layout["target_error"]
    increment = np.array(env.adapter.increment)

    def policy(obs: np.ndarray) -> np.ndarray:
        return np.clip(0.1 * obs[error] / increment, -1.0, 1.0).astype(np.float32)

    return policy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--timesteps", type=int, default=100_000, help="PPO environment steps (default 100000)")
    parser.add_argument("--n-envs", type=int, default=2, help="environments in the DummyVecEnv (default 2)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("out/ppo_reach"), help="where the model and result go")
    args = parser.parse_args()
    try:
        from stable_baselines3 import PPO
        from stable_baselines3.common.env_util import make_vec_env
        from stable_baselines3.common.vec_env import VecNormalize
    except ImportError:
        raise SystemExit("this example needs stable-baselines3 and torch: pip install stable-baselines3") from None
    import torch

    torch.set_num_threads(1)
    venv = VecNormalize(make_vec_env(make_env, n_envs=args.n_envs, seed=args.seed), gamma=0.99)
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=1024,
        batch_size=256,
        n_epochs=10,
        learning_rate=3e-4,
        gamma=0.99,
        gae_lambda=0.95,
        ent_coef=0.0,
        policy_kwargs={"net_arch": [128, 128]},
        seed=args.seed,
        verbose=0,
    )
    start = time.perf_counter()
    model.learn(total_timesteps=args.timesteps)
    wall = time.perf_counter() - start
    print(f"trained {args.timesteps} steps in {wall:.0f} s ({args.timesteps / wall:.0f} steps/s incl. updates)")
    venv.training = False

    def trained(obs: np.ndarray) -> np.ndarray:
        action, _ = model.predict(venv.normalize_obs(obs[None, :]), deterministic=True)
        return np.asarray(action[0], dtype=np.float32)

    results = {
        "zero action": evaluate(lambda obs: np.zeros(6, dtype=np.float32), "zero action"),
        "proportional": evaluate(proportional_controller(), "proportional baseline"),
        "ppo": evaluate(trained, f"PPO {args.timesteps // 1000}k steps"),
        "timesteps": args.timesteps,
        "train_seconds": wall,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    model.save(args.out / "model.zip")
    venv.save(str(args.out / "vecnormalize.pkl"))
    (args.out / "result.json").write_text(json.dumps(results, indent=2))
    print(f"wrote {args.out}/model.zip, vecnormalize.pkl, result.json")


if __name__ == "__main__":
    main()
