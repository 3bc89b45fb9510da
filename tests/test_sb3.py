"""Stable-Baselines3 on the continuous pipeline environment (the sb3 extra; CI installs it
with the dev extra): examples/train_sb3.py's PPO, trained for a small budget, must beat a
random policy and inspect the pipeline; and the example runs end to end.

Everything is seeded (the env's resets, the model, torch, the random policy), so a run is
the same on every machine with the same torch build; the margin asked of the learned
policy (the entrance's reward above random, the end reached in 8 of 10 episodes) is one a
policy that has not learnt the leg cannot meet.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

pytestmark = pytest.mark.sb3

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
#: PPO's training budget: 10 000 steps (about 170 episodes of 60 s) learn the leg on every
#: seed tried (0, 1, 2: mean return 119 of at most ~123, 10/10 ends reached), in 20 to 50 s
#: on a loaded 2-core machine
BUDGET = 10_000


def load_example(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_ppo_beats_a_random_policy_on_the_continuous_env() -> None:
    import torch

    torch.set_num_threads(1)
    example = load_example("train_sb3")
    env = example.make_env("continuous", "setpoints")
    model = example.train(env, "ppo", BUDGET, seed=0)
    learned, learned_done = example.evaluate(env, example.model_policy(model))
    rand, rand_done = example.evaluate(env, example.random_policy(env, seed=0))
    entrance = env.unwrapped.rewards.entrance
    print(
        f"PPO {BUDGET} steps: learned {np.mean(learned):.1f} ({learned_done}/10 ends), "
        f"random {np.mean(rand):.1f} ({rand_done}/10)"
    )
    assert np.mean(learned) > np.mean(rand) + entrance
    assert learned_done >= 8 and rand_done == 0
    env.close()


def test_the_example_runs_with_the_sb3_extra(capsys: pytest.CaptureFixture[str]) -> None:
    example = load_example("train_sb3")
    assert example.main(["--steps", "1024", "--action", "thrusters"]) == 0
    out = capsys.readouterr().out
    assert "PPO after 1024 steps (continuous, thrusters)" in out and "random policy" in out
