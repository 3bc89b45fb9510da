"""Plan and learn on auvplan's PipelineTracking environment with auvplan's own algorithms.

Value iteration solves the environment's tabular MDP (``env.unwrapped.tabular_mdp()``, the
adapter's pipeline MDP of the initial world model); Q-learning learns from the environment
itself, step by step. Both policies are then rolled out in the environment, on the true
world, and compared.

    python examples/train_tabular.py                 # the small default world
    python examples/train_tabular.py --steps 50000 --current 0.3
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import gymnasium as gym
import numpy as np

import auvplan.gym  # noqa: F401  (registers the auvplan/ environments)
from auvplan.mdp import q_learning, value_iteration

CONFIG: dict[str, Any] = {
    "size": (8, 8, 6),
    "start": (1, 2, 3),
    "start_heading": "E",
    "pipeline": [[2, 2, 4], [6, 2, 4], [6, 6, 4]],
    "max_episode_steps": 80,
}


def evaluate(env: gym.Env[Any, Any], policy: np.ndarray, episodes: int, seed: int) -> str:
    """Roll a greedy tabular policy out; a one-line summary."""
    returns, done, steps = [], 0, []
    for k in range(episodes):
        obs, info = env.reset(seed=seed + k)
        total, t = 0.0, 0
        while True:
            obs, r, terminated, truncated, info = env.step(int(policy[obs]))
            total, t = total + float(r), t + 1
            if terminated or truncated:
                break
        returns.append(total)
        steps.append(t)
        done += bool(info["pipeline_done"])
    return (
        f"reached the end {done}/{episodes}, mean return {np.mean(returns):.1f}, "
        f"mean steps {np.mean(steps):.1f}"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000, help="Q-learning steps")
    parser.add_argument("--gamma", type=float, default=0.95)
    parser.add_argument("--current", type=float, default=0.0, help="strength of a +y current")
    parser.add_argument("--episodes", type=int, default=5, help="evaluation episodes")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    config = dict(CONFIG)
    if args.current > 0:
        config["currents"] = [
            {"lo": [3, 0, 0], "hi": [4, 7, 5], "direction": "+y", "strength": args.current}
        ]
    env = gym.make("auvplan/PipelineTracking-v0", **config)
    mdp = env.unwrapped.tabular_mdp(gamma=args.gamma)  # type: ignore[attr-defined]
    print(f"PipelineTracking-v0: {mdp.n_states} states, {mdp.n_actions} actions")

    t0 = time.perf_counter()
    vi = value_iteration(mdp)
    print(
        f"value_iteration: {vi.iterations} sweeps in {time.perf_counter() - t0:.2f} s; "
        + evaluate(env, vi.policy, args.episodes, args.seed)
    )

    t0 = time.perf_counter()
    ql = q_learning(env, n_steps=args.steps, gamma=args.gamma, seed=args.seed)
    print(
        f"q_learning: {args.steps} steps ({len(ql.episode_returns)} episodes) in "
        f"{time.perf_counter() - t0:.2f} s; " + evaluate(env, ql.policy, args.episodes, args.seed)
    )
    agree = float(np.mean(vi.policy[: mdp.n_states - 1] == ql.policy[: mdp.n_states - 1]))
    print(f"the two greedy policies agree on {agree:.0%} of the states (most are never visited)")
    env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
