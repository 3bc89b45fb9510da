"""Tests of the Gymnasium environments (auvplan.gym): API conformance, the bridge to the
adapter's MDPs, learning on them, determinism, faults, rendering and argument errors.

Every configuration is small (an 8 x 8 x 6 or 12 x 12 x 6 world) so the file runs in
seconds; one test builds a bundled 30 x 30 x 30 scenario through gymnasium.make.
"""

from __future__ import annotations

import importlib.util
import sys
import warnings
from pathlib import Path
from types import ModuleType
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import auvplan.gym
from auvplan.gym.pipeline_env import PipelineTrackingEnv
from auvplan.gym.whale_env import WhaleTrackingEnv
from auvplan.mdp import q_learning, value_iteration
from auvplan.mission.schema import MissionError
from auvplan.world.grid import SimpleAction

PIPE_ID = "auvplan/PipelineTracking-v0"
WHALE_ID = "auvplan/WhaleTracking-v0"
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

# a short straight pipeline at depth 4, the vehicle one cell above and behind its entrance
SMALL_PIPE: dict[str, Any] = {
    "size": (8, 8, 6),
    "start": (1, 2, 3),
    "start_heading": "E",
    "pipeline": [[2, 2, 4], [6, 2, 4]],
    "max_episode_steps": 60,
}
CURRENT = {"lo": [3, 0, 0], "hi": [4, 7, 5], "direction": "+y", "strength": 0.4}
# a whale swimming +x along y = 6, the vehicle south of its path facing north
SMALL_WHALE: dict[str, Any] = {
    "size": (12, 12, 6),
    "start": (6, 2, 3),
    "start_heading": "N",
    "whale": {"path": [[1, 6, 3], [10, 6, 3]], "speed": 0.5, "loop": True},
    "area": {"lo": [0, 0, 1], "hi": [11, 11, 5]},
    "window": 4,
    "standoff": [1, 3],
    "max_episode_steps": 50,
}


def n_obs(env: gym.Env[Any, Any]) -> int:
    """The size of a Discrete observation space."""
    space = env.observation_space
    assert isinstance(space, gym.spaces.Discrete)
    return int(space.n)


def pipe(env: gym.Env[Any, Any]) -> PipelineTrackingEnv:
    inner = env.unwrapped
    assert isinstance(inner, PipelineTrackingEnv)
    return inner


def whale_env(env: gym.Env[Any, Any]) -> WhaleTrackingEnv:
    inner = env.unwrapped
    assert isinstance(inner, WhaleTrackingEnv)
    return inner


def rollout(
    env: gym.Env[Any, Any], policy: np.ndarray, seed: int = 0, max_steps: int = 200
) -> tuple[float, bool, dict[str, Any], int]:
    """Run a greedy tabular policy; (return, terminated, last info, steps)."""
    obs, info = env.reset(seed=seed)
    total, terminated = 0.0, False
    for t in range(max_steps):
        obs, r, terminated, truncated, info = env.step(int(policy[obs]))
        total += float(r)
        if terminated or truncated:
            return total, terminated, info, t + 1
    return total, terminated, info, max_steps


# =========================================================================== registration
def test_register_envs_is_idempotent() -> None:
    auvplan.gym.register_envs()
    auvplan.gym.register_envs()
    assert PIPE_ID in gym.registry and WHALE_ID in gym.registry
    assert gym.registry[PIPE_ID].entry_point == "auvplan.gym.pipeline_env:PipelineTrackingEnv"


def test_make_with_module_prefix() -> None:
    env = gym.make(f"auvplan.gym:{PIPE_ID}", observation="features", **SMALL_PIPE)
    assert isinstance(env.unwrapped, PipelineTrackingEnv)
    assert env.observation_space.shape == (13,)
    env.close()


# =========================================================================== API checks
@pytest.mark.parametrize("observation", ["discrete", "features"])
def test_pipeline_passes_check_env(observation: str) -> None:
    kw = {**SMALL_PIPE, "currents": [CURRENT]}
    env = gym.make(PIPE_ID, observation=observation, render_mode="rgb_array", **kw)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any checker warning fails the test
        check_env(env.unwrapped)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=".*different from the unwrapped.*")
        check_env(env)  # with make's default wrappers (and the TimeLimit)
    env.close()


@pytest.mark.parametrize("observation", ["discrete", "perceived", "features"])
def test_whale_passes_check_env(observation: str) -> None:
    env = gym.make(WHALE_ID, observation=observation, render_mode="ansi", **SMALL_WHALE)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=".*different from the unwrapped.*")
        check_env(env)
    env.close()


def test_spaces() -> None:
    env = PipelineTrackingEnv(**SMALL_PIPE)
    assert env.action_space == gym.spaces.Discrete(7)
    n_cells = 8 * 8 * 6
    assert env.observation_space == gym.spaces.Discrete(2 * n_cells * 4 + 1)  # 2 phases + done
    whale = WhaleTrackingEnv(**SMALL_WHALE, observation="perceived")
    assert whale.observation_space == gym.spaces.Discrete(9**3 * 4 + 4)


# =========================================================================== the MDP bridge
def test_observation_is_the_adapter_encoding() -> None:
    env = PipelineTrackingEnv(**SMALL_PIPE)
    obs, _ = env.reset(seed=0)
    pm = env.pipeline_mdp()
    assert obs == pm.encode(0, (1, 2, 3), 1)
    assert pm.decode(obs) == (0, (1, 2, 3), 1)
    assert env.tabular_mdp() is pm.mdp
    assert env.tabular_mdp().n_states == n_obs(env)


def test_steps_match_the_tabular_mdp_without_currents() -> None:
    """With no current the truth is deterministic and known: every realised step is the
    MDP's successor and earns the MDP's R(s, a) (the same reward function, energy included)."""
    env = PipelineTrackingEnv(**SMALL_PIPE)
    mdp = env.tabular_mdp()
    policy = value_iteration(mdp).policy
    rng = np.random.default_rng(3)
    checked = 0
    for episode in range(12):
        start = (int(rng.integers(0, 8)), int(rng.integers(0, 8)), int(rng.integers(0, 6)))
        s, _ = env.reset(seed=episode, options={"start": start, "heading": int(rng.integers(4))})
        for _ in range(40):
            a = int(policy[s]) if rng.random() < 0.7 else int(rng.integers(7))
            s2, r, terminated, truncated, _ = env.step(a)
            assert mdp.prob[s, a, 0] == 1.0
            assert s2 == mdp.next_state[s, a, 0]
            assert r == pytest.approx(mdp.reward[s, a], abs=1e-12)
            checked += 1
            s = s2
            if terminated or truncated:
                break
    assert checked > 100


def test_steps_lie_in_the_support_of_the_known_truth_mdp() -> None:
    env = PipelineTrackingEnv(**SMALL_PIPE, currents=[CURRENT])
    env.reset(seed=0)
    mdp = env.tabular_mdp(known_truth=True)
    assert mdp.n_successors == 2
    s, _ = env.reset(seed=0, options={"start": (3, 1, 4)})
    pushed = 0
    for t in range(60):
        a = int(SimpleAction.HOVER) if t % 3 else int(SimpleAction.FORWARD)
        s2, _, terminated, _, info = env.step(a)
        support = {
            int(x) for x, p in zip(mdp.next_state[s, a], mdp.prob[s, a], strict=True) if p > 0
        }
        assert s2 in support
        pushed += info["pushed"]
        s = s2
        if terminated:
            break
    assert pushed > 0


def test_value_iteration_policy_completes_the_episode() -> None:
    env = gym.make(PIPE_ID, **SMALL_PIPE)
    result = value_iteration(pipe(env).tabular_mdp(gamma=0.95))
    total, terminated, info, steps = rollout(env, result.policy)
    assert terminated and info["pipeline_done"]
    assert steps == 6  # down, then five cells east: the entrance and the four cells of the leg
    assert total > 100.0  # +10 entrance, +4 tracking, +100 completion, minus energy


def test_q_learning_on_the_env_reaches_the_pipeline_end() -> None:
    env = gym.make(PIPE_ID, **SMALL_PIPE)
    result = q_learning(env, n_steps=10_000, gamma=0.95, seed=0)
    total, terminated, info, _ = rollout(env, result.policy, seed=123)
    assert terminated and info["pipeline_done"]
    assert total > 100.0


# =========================================================================== dynamics
def trajectory(env: gym.Env[Any, Any], seed: int, n: int = 80) -> list[tuple[Any, ...]]:
    rng = np.random.default_rng(7)
    obs, _ = env.reset(seed=seed)
    out: list[tuple[Any, ...]] = [(np.asarray(obs).tolist(),)]
    for _ in range(n):
        obs, r, terminated, truncated, info = env.step(int(rng.integers(7)))
        out.append((np.asarray(obs).tolist(), r, terminated, truncated, info["cell"]))
        if terminated or truncated:
            obs, _ = env.reset()
    return out


@pytest.mark.parametrize("observation", ["discrete", "features"])
def test_pipeline_same_seed_same_trajectory(observation: str) -> None:
    kw = {**SMALL_PIPE, "currents": [CURRENT], "observation": observation}
    a = trajectory(gym.make(PIPE_ID, **kw), seed=5)
    b = trajectory(gym.make(PIPE_ID, **kw), seed=5)
    assert a == b
    c = trajectory(gym.make(PIPE_ID, **kw), seed=6)
    assert a != c  # the current's pushes are drawn from the seed


def test_whale_same_seed_same_trajectory() -> None:
    kw = {**SMALL_WHALE, "camera": {"detection_prob": 0.5}, "observation": "perceived"}
    assert trajectory(gym.make(WHALE_ID, **kw), seed=2) == trajectory(
        gym.make(WHALE_ID, **kw), seed=2
    )


def test_bundled_scenario_current_pushes_the_vehicle() -> None:
    env = gym.make(PIPE_ID, mission="pipeline-current")
    obs, info = env.reset(seed=0, options={"start": (12, 5, 27), "heading": "E"})
    assert n_obs(env) == 4 * 30**3 * 4 + 1
    for _ in range(3):  # the counter flow (strength 1) pushes -x every step
        obs, _, _, _, info = env.step(int(SimpleAction.HOVER))
        assert info["pushed"]
    assert info["cell"] == (9, 5, 27)
    assert pipe(env).pipeline_mdp().decode(obs) == (0, (9, 5, 27), 1)


def test_battery_empty_terminates() -> None:
    events = [{"at_step": 2, "kind": "battery_drops", "to_wh": 0.0}]
    env = PipelineTrackingEnv(**SMALL_PIPE, events=events)
    env.reset(seed=0)
    _, _, terminated, _, info = env.step(int(SimpleAction.HOVER))
    assert not terminated
    _, _, terminated, truncated, info = env.step(int(SimpleAction.HOVER))
    assert terminated and not truncated
    assert info["battery_wh"] == 0.0 and info["events"] == ["battery_drops"]


def test_truncated_at_max_episode_steps() -> None:
    env = PipelineTrackingEnv(**{**SMALL_PIPE, "max_episode_steps": 5})
    env.reset(seed=0)
    flags = [env.step(int(SimpleAction.HOVER))[2:4] for _ in range(5)]
    assert flags == [(False, False)] * 4 + [(False, True)]


def test_scripted_obstacle_blocks_the_truth_only() -> None:
    events = [
        {"at_step": 0, "kind": "obstacle_appears", "obstacle": {"lo": [2, 2, 3], "hi": [2, 2, 3]}}
    ]
    env = PipelineTrackingEnv(**SMALL_PIPE, events=events)
    _, info = env.reset(seed=0)
    assert info["events"] == ["obstacle_appears"]
    _, _, _, _, info = env.step(int(SimpleAction.FORWARD))
    assert info["cell"] == (1, 2, 3)  # blocked in the truth
    mdp, pm = env.tabular_mdp(), env.pipeline_mdp()
    s = pm.encode(0, (1, 2, 3), 1)
    assert pm.decode(int(mdp.next_state[s, SimpleAction.FORWARD, 0])) == (0, (2, 2, 3), 1)


def test_sensor_failures() -> None:
    box = {"lo": [0, 0, 0], "hi": [7, 7, 5]}
    env = PipelineTrackingEnv(**SMALL_PIPE, events=[{"on_enter": box, "kind": "camera_fails"}])
    _, info = env.reset(seed=0)
    assert info["sensor"] == "imaging_sonar" and info["failure"] is None
    both = [{"on_enter": box, "kind": "camera_fails"}, {"on_enter": box, "kind": "sonar_fails"}]
    env = PipelineTrackingEnv(**SMALL_PIPE, events=both)
    _, info = env.reset(seed=0)
    assert info["sensor"] is None and "no working sensor" in info["failure"]
    _, r, terminated, _, _ = env.step(0)
    assert terminated and r == 0.0


# =========================================================================== whale
def test_whale_collision_terminates() -> None:
    kw = {
        **SMALL_WHALE,
        "start": (5, 6, 3),
        "whale": {"path": [[1, 6, 3], [10, 6, 3]], "speed": 1.0, "loop": False},
    }
    env = WhaleTrackingEnv(**kw)
    env.reset(seed=0)
    for t in range(1, 5):
        _, r, terminated, _, info = env.step(int(SimpleAction.HOVER))
        assert terminated == (t == 4)
    assert info["collision"] and info["whale_cell"] == info["cell"] == (5, 6, 3)
    assert float(r) < -20.0  # the collision reward, and the step's energy


def test_whale_reward_follows_the_mdp_rule() -> None:
    env = WhaleTrackingEnv(**SMALL_WHALE)
    still = env.whale_mdp((0, 0, 0), 0.0)
    s = still.encode((0, -2, 0), 0)  # two cells south of the whale, facing it: in the band
    r = env.state_reward((0, -2, 0), 0)
    e = float(env.energy.step_energy(int(SimpleAction.HOVER), 0))
    assert r == pytest.approx(still.mdp.reward[s, SimpleAction.HOVER] + 0.03 * e)
    assert r == 1.0  # standoff, whale in view
    assert env.state_reward((0, -2, 0), 2) == -0.5  # facing away: out of view
    assert env.state_reward((0, 0, 0), 0) == -20.0
    assert env.state_reward((9, 0, 0), 0) == -0.5  # far, counted at the window (W = 4)


def test_whale_perceived_observation() -> None:
    near = {**SMALL_WHALE, "start": (2, 2, 3)}  # the whale 4 cells north, 1 west: in view
    blind = WhaleTrackingEnv(**near, observation="perceived", camera={"detection_prob": 0.0})
    obs, info = blind.reset(seed=0)
    assert obs == blind.n_relative + 0 and not info["whale_seen"]  # "not seen, facing N"
    sharp = WhaleTrackingEnv(**near, observation="perceived")
    obs, info = sharp.reset(seed=0)
    assert info["whale_seen"] and obs == sharp.whale_mdp().encode((1, -4, 0), 0)
    far = WhaleTrackingEnv(**SMALL_WHALE, observation="perceived")  # 6.4 cells: out of range
    obs, info = far.reset(seed=0)
    assert not info["whale_seen"] and obs == far.n_relative


def test_whale_area_veto() -> None:
    kw = {**SMALL_WHALE, "area": {"lo": [0, 2, 1], "hi": [11, 11, 5]}, "start_heading": "S"}
    env = WhaleTrackingEnv(**kw)
    env.reset(seed=0)
    _, _, _, _, info = env.step(int(SimpleAction.FORWARD))
    assert info["vetoed"] and info["cell"] == (6, 2, 3)


def test_whale_value_iteration_beats_hovering() -> None:
    env = gym.make(WHALE_ID, **SMALL_WHALE)
    policy = value_iteration(whale_env(env).tabular_mdp()).policy
    followed, terminated, info, _ = rollout(env, policy)
    assert not terminated and not info["collision"]
    hover = np.full(n_obs(env), int(SimpleAction.HOVER))
    stayed, _, _, _ = rollout(env, hover)
    assert followed > stayed + 20.0


# =========================================================================== rendering
def test_rgb_array_render() -> None:
    env = PipelineTrackingEnv(**SMALL_PIPE, currents=[CURRENT], render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    px = env.cell_px
    assert img.dtype == np.uint8 and img.shape == (8 * px, 8 * px, 3)
    row, col = (8 - 1 - 2) * px + px // 2, 1 * px + px // 3  # the vehicle's cell (1, 2)
    assert tuple(img[row, col]) == (225, 45, 45)
    whale = WhaleTrackingEnv(**SMALL_WHALE, render_mode="rgb_array")
    whale.reset(seed=0)
    wimg = whale.render()
    wp = whale.cell_px
    assert tuple(wimg[(12 - 1 - 6) * wp + wp // 2, 1 * wp + wp // 2]) == (245, 245, 245)


def test_ansi_render() -> None:
    env = PipelineTrackingEnv(**SMALL_PIPE, render_mode="ansi")
    env.reset(seed=0)
    env.step(int(SimpleAction.DOWN))
    text = env.render()
    lines = text.splitlines()
    assert lines[0].startswith("step 1") and "phase 0/1" in lines[0]
    grid_rows = lines[1:9]
    assert grid_rows[8 - 1 - 2] == ".>E====."  # the vehicle over the entrance's row at z = 4
    whale = WhaleTrackingEnv(**SMALL_WHALE, render_mode="ansi")
    whale.reset(seed=0)
    assert "@" in whale.render() and "^" in whale.render()


def test_render_without_mode_warns() -> None:
    env = PipelineTrackingEnv(**SMALL_PIPE)
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


# =========================================================================== bad arguments
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"size": (1, 8, 8)}, r"world\.size"),
        ({"pipeline": [[2, 2, 4], [6, 3, 4]]}, "axis-aligned"),
        ({"start": (9, 2, 3)}, r"world\.start"),
        ({"currents": [{**CURRENT, "strength": 2.0}]}, "currents"),
        ({"rewards": {"entrance": "lots"}}, r"rewards\.entrance"),
        ({"observation": "pixels"}, "observation"),
        ({"render_mode": "human"}, "render_mode"),
        ({"mission": "whale-p50"}, "pipeline_tracking"),
        ({"mission": "no-such-scenario"}, "neither a bundled scenario"),
        ({"max_episode_steps": 0}, "max_steps"),
    ],
)
def test_bad_pipeline_arguments_raise_mission_error(kwargs: dict[str, Any], match: str) -> None:
    with pytest.raises(MissionError, match=match):
        PipelineTrackingEnv(**{**SMALL_PIPE, **kwargs})


def test_bad_arguments_through_make() -> None:
    with pytest.raises(MissionError, match=r"world\.start"):
        gym.make(PIPE_ID, **{**SMALL_PIPE, "start": (1, 2, 9)})
    with pytest.raises(MissionError, match="standoff"):
        gym.make(WHALE_ID, **{**SMALL_WHALE, "standoff": [3, 5]})
    with pytest.raises(MissionError, match="whale_tracking"):
        WhaleTrackingEnv(mission="pipeline-nominal")


def test_bad_reset_options() -> None:
    env = PipelineTrackingEnv(**SMALL_PIPE)
    with pytest.raises(MissionError, match="start"):
        env.reset(options={"start": (8, 0, 0)})
    with pytest.raises(MissionError, match="heading"):
        env.reset(options={"heading": "NE"})
    with pytest.raises(MissionError, match="unknown"):
        env.reset(options={"phase": 1})
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(7)


# =========================================================================== examples
def load_example(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_train_tabular_example(capsys: pytest.CaptureFixture[str]) -> None:
    example = load_example("train_tabular")
    assert example.main(["--steps", "5000"]) == 0
    out = capsys.readouterr().out
    assert "q_learning" in out and "value_iteration" in out and "reached the end" in out


def test_train_sb3_example_without_sb3(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # import fails
    example = load_example("train_sb3")
    assert example.main([]) == 1
    assert "pip install 'auvplan[sb3]'" in capsys.readouterr().err


def test_importing_auvplan_gym_registers_the_environments() -> None:
    import subprocess
    import sys

    code = (
        "import gymnasium, auvplan.gym; "
        "assert 'auvplan/PipelineTracking-v0' in gymnasium.registry; "
        "assert 'auvplan/WhaleTracking-v0' in gymnasium.registry"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_the_engine_does_not_import_gymnasium() -> None:
    """`import auvplan.mdp` (and `import auvplan`) load no Gymnasium: the environments
    register only on `import auvplan.gym`."""
    import subprocess
    import sys

    code = (
        "import sys, auvplan, auvplan.mdp; "
        "assert 'gymnasium' not in sys.modules, 'gymnasium imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
