"""Train a Stable-Baselines3 agent (PPO or DQN) on auvplan's PipelineTracking environment.

The environment gives a feature vector (``observation="features"``: position, heading,
phase, the vector to the phase's target, the drift, the battery) instead of the tabular
state index, which suits a neural network policy. Stable-Baselines3 is an optional extra
(it pulls PyTorch):

    pip install 'auvplan[sb3]'
    python examples/train_sb3.py                      # PPO, 30 000 steps
    python examples/train_sb3.py --algo dqn --steps 50000
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import gymnasium as gym
import numpy as np

import auvplan.gym  # noqa: F401  (registers the auvplan/ environments)

CONFIG: dict[str, Any] = {
    "size": (8, 8, 6),
    "start": (1, 2, 3),
    "start_heading": "E",
    "pipeline": [[2, 2, 4], [6, 2, 4]],
    "max_episode_steps": 60,
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algo", choices=("ppo", "dqn"), default="ppo")
    parser.add_argument("--steps", type=int, default=30_000, help="training steps")
    parser.add_argument("--episodes", type=int, default=5, help="evaluation episodes")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    try:
        from stable_baselines3 import DQN, PPO
        from stable_baselines3.common.env_checker import check_env
    except ImportError:
        print(
            "This example needs Stable-Baselines3, an optional extra of auvplan that is not "
            "installed.\nInstall it with:  pip install 'auvplan[sb3]'  (it pulls PyTorch).",
            file=sys.stderr,
        )
        return 1

    env = gym.make("auvplan/PipelineTracking-v0", observation="features", **CONFIG)
    check_env(env.unwrapped)  # Stable-Baselines3's own checker
    if args.algo == "ppo":
        model: Any = PPO(
            "MlpPolicy", env, gamma=0.95, n_steps=512, batch_size=64, seed=args.seed, verbose=0
        )
    else:
        model = DQN(
            "MlpPolicy",
            env,
            gamma=0.95,
            learning_starts=1000,
            exploration_fraction=0.3,
            target_update_interval=500,
            seed=args.seed,
            verbose=0,
        )
    model.learn(total_timesteps=args.steps)

    reached, returns = 0, []
    for k in range(args.episodes):
        obs, info = env.reset(seed=1000 + k)
        total = 0.0
        while True:
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(int(action))
            total += float(reward)
            if terminated or truncated:
                break
        reached += bool(info["pipeline_done"])
        returns.append(total)
    print(
        f"{args.algo.upper()} after {args.steps} steps: reached the pipeline's end in "
        f"{reached}/{args.episodes} episodes, mean return {np.mean(returns):.1f}"
    )
    env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
