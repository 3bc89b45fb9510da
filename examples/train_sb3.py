"""Train a Stable-Baselines3 agent on auvplan's pipeline environments and compare it with a
random policy.

By default PPO learns ``auvplan/PipelineTrackingContinuous-v0`` with autopilot setpoints
(heading, depth and speed in the frame of the current leg) on a small pipeline: the
continuous vehicle in metres and seconds, a Box observation of its state, of the leg's
geometry and of the believed current. ``--env grid`` trains on the grid environment
``auvplan/PipelineTracking-v0`` with its feature vector instead (PPO or DQN).
Stable-Baselines3 is an optional extra (it pulls PyTorch, CPU build):

    pip install 'auvplan[sb3]'
    python examples/train_sb3.py                    # PPO, 10 000 steps, continuous, setpoints
    python examples/train_sb3.py --action thrusters --steps 100000
    python examples/train_sb3.py --algo sac --steps 20000
    python examples/train_sb3.py --env grid --algo dqn --steps 50000
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Iterable
from typing import Any

import gymnasium as gym
import numpy as np

import auvplan.gym  # noqa: F401  (registers the auvplan/ environments)

CONTINUOUS_ID = "auvplan/PipelineTrackingContinuous-v0"
GRID_ID = "auvplan/PipelineTracking-v0"
#: one straight leg at 20 m depth, the vehicle 5 m west of and 5 m above its entrance
PIPELINE: dict[str, Any] = {
    "size": (8, 8, 6),
    "start": (1, 2, 3),
    "start_heading": "E",
    "pipeline": [[2, 2, 4], [6, 2, 4]],
}
CONTINUOUS: dict[str, Any] = {**PIPELINE, "max_episode_steps": 60}  # 60 s of 1 s steps
GRID: dict[str, Any] = {**PIPELINE, "observation": "features", "max_episode_steps": 60}
EVAL_SEEDS = range(1000, 1010)

Policy = Callable[[Any], Any]


def make_env(kind: str = "continuous", action: str = "setpoints") -> gym.Env[Any, Any]:
    """The example's environment: the continuous one (``action``: setpoints or thrusters)
    or the grid one with features."""
    if kind == "grid":
        return gym.make(GRID_ID, **GRID)
    return gym.make(CONTINUOUS_ID, action=action, **CONTINUOUS)


def train(env: gym.Env[Any, Any], algo: str = "ppo", steps: int = 30_000, seed: int = 0) -> Any:
    """A Stable-Baselines3 model trained for `steps` environment steps, seeded."""
    import torch
    from stable_baselines3 import DQN, PPO, SAC

    torch.manual_seed(seed)
    common: dict[str, Any] = {"seed": seed, "verbose": 0, "device": "cpu"}
    if algo == "ppo":
        # a narrower first exploration (std e^-1 = 0.37 of the [-1, 1] range) than SB3's 1:
        # with std 1 a fresh policy swings the heading setpoint by whole turns each second
        # and the vehicle goes nowhere; with 0.37 PPO learns the leg in 10 000 steps
        kwargs = (
            {"policy_kwargs": {"log_std_init": -1.0}}
            if isinstance(env.action_space, gym.spaces.Box)
            else {}
        )
        model: Any = PPO(
            "MlpPolicy", env, n_steps=512, batch_size=64, gamma=0.99, **kwargs, **common
        )
    elif algo == "sac":
        model = SAC("MlpPolicy", env, learning_starts=1000, gamma=0.99, **common)
    elif algo == "dqn":
        model = DQN(
            "MlpPolicy",
            env,
            gamma=0.95,
            learning_starts=1000,
            exploration_fraction=0.3,
            target_update_interval=500,
            **common,
        )
    else:
        raise ValueError(f"unknown algo {algo!r} (ppo, sac, dqn)")
    model.learn(total_timesteps=steps)
    return model


def evaluate(
    env: gym.Env[Any, Any], policy: Policy, seeds: Iterable[int] = EVAL_SEEDS
) -> tuple[list[float], int]:
    """The return of one episode per seed under `policy` (observation -> action), and how
    many of them inspected the pipeline to its end."""
    returns, done = [], 0
    for seed in seeds:
        obs, info = env.reset(seed=seed)
        total = 0.0
        while True:
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            total += float(reward)
            if terminated or truncated:
                break
        returns.append(total)
        done += bool(info["pipeline_done"])
    return returns, done


def random_policy(env: gym.Env[Any, Any], seed: int = 0) -> Policy:
    """Uniform random actions from the action space, seeded."""
    space = env.action_space
    space.seed(seed)
    return lambda obs: space.sample()


def model_policy(model: Any, discrete: bool = False) -> Policy:
    """The trained model's deterministic action."""

    def act(obs: Any) -> Any:
        action, _ = model.predict(obs, deterministic=True)
        return int(action) if discrete else action

    return act


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", choices=("continuous", "grid"), default="continuous")
    parser.add_argument("--action", choices=("setpoints", "thrusters"), default="setpoints")
    parser.add_argument("--algo", choices=("ppo", "sac", "dqn"), default="ppo")
    parser.add_argument("--steps", type=int, default=10_000, help="training steps")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    try:
        import stable_baselines3  # noqa: F401
        from stable_baselines3.common.env_checker import check_env
    except ImportError:
        print(
            "This example needs Stable-Baselines3, an optional extra of auvplan that is not "
            "installed.\nInstall it with:  pip install 'auvplan[sb3]'  (it pulls PyTorch).",
            file=sys.stderr,
        )
        return 1
    if args.algo == "dqn" and args.env != "grid":
        parser.error("dqn needs discrete actions: use it with --env grid")
    if args.algo == "sac" and args.env == "grid":
        parser.error("sac needs continuous actions: the grid env trains ppo or dqn")

    env = make_env(args.env, args.action)
    check_env(env.unwrapped)  # Stable-Baselines3's own checker
    model = train(env, args.algo, args.steps, args.seed)
    learned, learned_done = evaluate(env, model_policy(model, discrete=args.env == "grid"))
    rand, rand_done = evaluate(env, random_policy(env, args.seed))
    n = len(learned)
    what = args.env if args.env == "grid" else f"{args.env}, {args.action}"
    print(
        f"{args.algo.upper()} after {args.steps} steps ({what}): mean return "
        f"{np.mean(learned):.1f}, reached the pipeline's end in {learned_done}/{n} episodes; "
        f"random policy: mean return {np.mean(rand):.1f}, {rand_done}/{n}"
    )
    env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
