"""Tests of ``auvplan/PipelineTrackingContinuous-v0`` (auvplan.gym.pipeline_continuous_env):
API conformance, the simulator's stepper and the one pipeline reward, the observation's
geometry and believed current, faults, rendering and argument errors.

Every configuration is small (an 8 x 8 x 6 map of 5 m cells) and every episode short.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import auvplan.gym
from auvplan.adapter.pipeline_reward import distance_to_go, shaping, step_reward
from auvplan.gym.pipeline_continuous_env import N_FEATURES, PipelineTrackingContinuousEnv
from auvplan.mission.schema import MissionError
from auvplan.sim.continuous import ContinuousStepper
from auvplan.world.pipeline_geometry import PipelinePath

ENV_ID = "auvplan/PipelineTrackingContinuous-v0"
# one straight leg east at depth 4 (20 m), the vehicle a cell west of and above its entrance
SMALL: dict[str, Any] = {
    "size": (8, 8, 6),
    "start": (1, 2, 3),
    "start_heading": "E",
    "pipeline": [[2, 2, 4], [6, 2, 4]],
}
# two legs: east, then north
TURN: dict[str, Any] = {**SMALL, "pipeline": [[2, 2, 4], [6, 2, 4], [6, 6, 4]]}


def make(**kw: Any) -> PipelineTrackingContinuousEnv:
    return PipelineTrackingContinuousEnv(**{**SMALL, **kw})


def los_setpoints(env: PipelineTrackingContinuousEnv) -> np.ndarray:
    """A hand-written pilot in the leg frame: LOS steering onto the leg (Δ = 3 m), the
    leg's depth, 0.6 of the top speed."""
    g = env.geometry()
    return np.array([-math.atan(g.cross_track_m / 3.0) / math.pi, 0.0, 0.6], dtype=np.float32)


def run_episode(
    env: PipelineTrackingContinuousEnv, policy: Any, seed: int = 0
) -> tuple[list[float], list[dict[str, Any]]]:
    _, info = env.reset(seed=seed)
    rewards, infos = [], [info]
    while True:
        _, r, terminated, truncated, info = env.step(policy(env))
        rewards.append(float(r))
        infos.append(info)
        if terminated or truncated:
            return rewards, infos


# =========================================================================== registration
def test_registered_with_the_others() -> None:
    auvplan.gym.register_envs()
    assert gym.registry[ENV_ID].entry_point == (
        "auvplan.gym.pipeline_continuous_env:PipelineTrackingContinuousEnv"
    )
    env = gym.make(ENV_ID, **SMALL)
    assert isinstance(env.unwrapped, PipelineTrackingContinuousEnv)
    env.close()


@pytest.mark.parametrize("action", ["thrusters", "setpoints"])
def test_passes_check_env(action: str) -> None:
    flow = {"lo": [3, 0, 0], "hi": [4, 7, 5], "direction": "+y", "strength": 0.4}
    kw = {**SMALL, "currents": [flow]}
    env = gym.make(ENV_ID, action=action, render_mode="rgb_array", max_episode_steps=30, **kw)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any checker warning fails the test
        check_env(env.unwrapped)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=".*different from the unwrapped.*")
        check_env(env)
    env.close()


def test_spaces() -> None:
    thrusters, setpoints = make(), make(action="setpoints")
    assert thrusters.action_space.shape == (5,) and setpoints.action_space.shape == (3,)
    for env in (thrusters, setpoints):
        space = env.action_space
        assert isinstance(space, gym.spaces.Box)
        assert np.all(space.low == -1.0) and np.all(space.high == 1.0)
        assert env.observation_space.shape == (N_FEATURES,)
        obs, _ = env.reset(seed=0)
        assert obs.dtype == np.float32 and env.observation_space.contains(obs)


# =========================================================================== the stepper
def test_a_step_is_the_simulators_stepper_advancing_the_truth() -> None:
    """The env's step and ContinuousStepper.advance with the same thrusts give the same
    vehicle, bit for bit: one stepper for the simulator and the environment."""
    env = make(random_start=False, period_s=0.5)
    env.reset(seed=0)
    ref = ContinuousStepper.for_mission(env.mission)
    vehicle = env.mission.new_vehicle()
    a = np.array([0.5, 0.3, 0.4, 0.4, -0.2], dtype=np.float32)
    thrust = a.astype(np.float64) * ref.model.spec.max_thrust()
    for _ in range(6):
        env.step(a)
        flight = ref.advance(vehicle, lambda nav: thrust, 5, 0)
    assert np.array_equal(env.sim.model.state(), ref.model.state())
    assert env.vehicle.cell == vehicle.cell == flight.cell
    assert env.vehicle.battery_wh == pytest.approx(vehicle.battery_wh)
    assert env.sim.model.time_s == pytest.approx(3.0)


def test_the_simulators_move_flies_through_advance() -> None:
    """ContinuousStepper.move is advance with its manoeuvre's law for a whole step."""
    env = make(random_start=False)
    mission = env.mission
    stepper = ContinuousStepper.for_mission(mission)
    vehicle = mission.new_vehicle()
    out = stepper.move(vehicle, 0, 0, np.random.default_rng(0))  # forward: one cell east
    assert vehicle.cell == (2, 2, 3) and out.duration_s == pytest.approx(10.0)
    assert out.energy_wh == pytest.approx(stepper.model.energy_wh)


def test_the_vehicle_never_enters_an_obstacle() -> None:
    env = make(random_start=False, obstacles=[{"lo": [2, 1, 2], "hi": [2, 3, 3]}])
    env.reset(seed=0)
    full_ahead = np.array([1.0, 1.0, 0.0, 0.0, 0.0], dtype=np.float32)
    for _ in range(20):
        *_, info = env.step(full_ahead)
        assert info["cell"][0] == 1
    assert all(p["x"] < 2 * 5.0 - 2.5 for p in env.sim.samples)


# =========================================================================== the reward
def test_the_reward_is_the_one_pipeline_reward() -> None:
    """Each step's reward is step_reward over the cells passed plus the shaping; a pilot
    that flies the leg collects the MDP's table along it (+10 at the entrance, +1 a cell,
    +100 at the end) and the shaping telescopes to D(start) / s."""
    env = make(action="setpoints", random_start=False, max_episode_steps=120)
    env.reset(seed=0)
    d_start = distance_to_go(env.geometry(), env.n_legs)
    total_table, total_shaping, phase = 0.0, 0.0, 0
    while True:
        before, sensor = env.geometry(), env.sensor
        assert sensor is not None
        _, r, terminated, truncated, info = env.step(los_setpoints(env))
        scored, phase = step_reward(
            env.pipeline, sensor, env.rewards, phase, info["cells"], info["energy_wh"]
        )
        shaped = shaping(before, env.geometry(), env.n_legs, 5.0, 1.0)
        assert float(r) == pytest.approx(scored + shaped)
        assert info["phase"] == phase
        total_table += info["reward_parts"]["table"]
        total_shaping += info["reward_parts"]["shaping"]
        if terminated or truncated:
            break
    assert terminated and info["pipeline_done"]
    assert total_table == pytest.approx(10.0 + 4 * 1.0 + 100.0)
    assert total_shaping == pytest.approx(d_start / 5.0)


def test_shaping_zero_leaves_the_table_and_the_energy() -> None:
    env = make(action="setpoints", random_start=False, shaping=0.0)
    env.reset(seed=0)
    for _ in range(10):
        _, r, *_, info = env.step(np.array([0.0, 0.0, 0.6], dtype=np.float32))
        parts = info["reward_parts"]
        assert parts["shaping"] == 0.0
        assert float(r) == pytest.approx(parts["table"] + parts["energy"])
        assert parts["energy"] == pytest.approx(-0.03 * info["energy_wh"]) and parts["energy"] < 0


def test_hovering_in_still_water_pays_the_hotel_load_only() -> None:
    env = make(random_start=False)
    env.reset(seed=0)
    _, r, *_, info = env.step(np.zeros(5, dtype=np.float32))
    assert info["energy_wh"] == pytest.approx(200.0 / 3600.0, rel=1e-3)  # 200 W for 1 s
    assert float(r) == pytest.approx(-0.03 * info["energy_wh"])


def test_a_learned_policy_transfers_across_legs_in_the_leg_frame() -> None:
    """The same leg-frame pilot inspects an east and then a north leg to the end."""
    env = make(action="setpoints", max_episode_steps=150, **{"pipeline": TURN["pipeline"]})
    _, infos = run_episode(env, los_setpoints, seed=3)
    assert infos[-1]["pipeline_done"] and infos[-1]["phase"] == 3
    assert max(abs(i["cross_track_m"]) for i in infos[20:]) < 2.5  # within the leg's cell


# =========================================================================== observation
def test_the_geometry_features() -> None:
    env = make(random_start=False)
    obs, _ = env.reset(seed=0)
    # at (5, 10, 15) m facing east; the approach runs to the entrance (10, 10, 20) m
    assert obs[0:3] == pytest.approx([5 / 35, 10 / 35, 15 / 25])
    assert obs[3:5] == pytest.approx([1.0, 0.0]) and np.all(obs[5:9] == 0.0)
    assert obs[9] == pytest.approx(0.0) and obs[10] == pytest.approx(0.0)
    assert obs[11:13] == pytest.approx([0.0, 1.0])  # facing along the approach
    assert obs[13] == pytest.approx(math.sqrt(50.0) / 5.0 + 4.0)  # the approach + 4 cells
    assert obs[14] == pytest.approx(-1.0)  # a cell above the entrance
    assert obs[18] == 0.0 and obs[19] == pytest.approx(1.0)
    assert obs[20:22] == pytest.approx([1.0, 0.0])


def test_pipeline_path_geometry() -> None:
    env = make(random_start=False)
    path = PipelinePath(env.pipeline, env.mission.frame, (5.0, 10.0, 20.0))
    g = path.geometry(1, (18.0, 12.0, 21.0))  # on leg 1, 8 m along, 2 m left, 1 m deep
    assert g.along_track_m == pytest.approx(8.0) and g.cross_track_m == pytest.approx(2.0)
    assert g.depth_error_m == pytest.approx(1.0) and g.to_go_m == pytest.approx(12.0)
    assert g.leg_yaw == pytest.approx(0.0) and g.progress == pytest.approx(0.4)
    right = path.geometry(1, (18.0, 7.0, 20.0))
    assert right.cross_track_m == pytest.approx(-3.0)
    done = path.geometry(2, (30.0, 10.0, 20.0))
    assert done.to_go_m == 0.0 and distance_to_go(done, 1) == 0.0


def test_the_believed_current_is_observed_in_the_body_frame() -> None:
    """Drifting in a 0.3 m/s northward flow while facing east, the observer's current
    shows on the body's port axis."""
    flow = {"lo": [0, 0, 0], "hi": [7, 7, 5], "direction": "+y", "strength": 0.6, "speed_mps": 0.3}
    env = make(random_start=False, currents=[flow])
    env.reset(seed=0)
    for _ in range(30):
        obs, *_ = env.step(np.zeros(5, dtype=np.float32))
    assert obs[16] == pytest.approx(0.3, abs=0.03)  # port
    assert abs(obs[15]) < 0.05 and abs(obs[17]) < 0.05


# =========================================================================== episodes
def test_same_seed_same_episode_and_random_starts() -> None:
    env = make()
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (15, 5)).astype(np.float32)

    def trace(seed: int) -> list[np.ndarray]:
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for a in actions:
            out.append(env.step(a)[0])
        return out

    assert all(np.array_equal(a, b) for a, b in zip(trace(4), trace(4), strict=True))
    starts = {tuple(env.reset(seed=s)[0][0:5].round(4)) for s in range(5)}
    assert len(starts) == 5  # the start pose is drawn from the seed
    for s in range(5):
        env.reset(seed=s)
        assert env.vehicle.cell == (1, 2, 3)  # always in the start cell


def test_truncated_after_max_episode_steps() -> None:
    env = make(max_episode_steps=7)
    env.reset(seed=0)
    for k in range(7):
        _, _, terminated, truncated, info = env.step(np.zeros(5, dtype=np.float32))
        assert not terminated and truncated == (k == 6)
    assert info["time_s"] == pytest.approx(7.0)


def test_the_default_limit_is_the_missions_duration() -> None:
    env = make(period_s=2.0)
    spec = env.mission.spec
    assert env.max_steps == spec.max_steps * spec.vehicle.energy.step_seconds / 2.0


def test_scripted_events_fire_at_their_mission_step() -> None:
    """at_step k fires once k · step_seconds of simulated time have passed; a camera that
    fails leaves the sonar; both failing ends the episode."""
    events = [
        {"at_step": 1, "kind": "camera_fails"},
        {"at_step": 2, "kind": "sonar_fails"},
    ]
    env = make(events=events)
    env.reset(seed=0)
    fired: list[tuple[int, list[str]]] = []
    for _ in range(25):
        _, _, terminated, _, info = env.step(np.zeros(5, dtype=np.float32))
        if info["events"]:
            fired.append((info["step"], info["events"]))
        if terminated:
            break
    assert fired == [(10, ["camera_fails"]), (20, ["sonar_fails"])]
    assert terminated and info["failure"] is not None and info["step"] == 20


def test_battery_empty_terminates() -> None:
    env = make(battery_wh=0.2)
    env.reset(seed=0)
    for _ in range(10):
        *_, terminated, _, info = env.step(np.ones(5, dtype=np.float32))
        if terminated:
            break
    assert terminated and info["battery_wh"] == 0.0


# =========================================================================== rendering
def test_rgb_array_render_draws_the_vehicle_where_it_is() -> None:
    env = make(render_mode="rgb_array", random_start=False)
    env.reset(seed=0)
    img = env.render()
    assert isinstance(img, np.ndarray) and img.dtype == np.uint8
    px = env.cell_px
    assert img.shape == (8 * px, 8 * px, 3)
    row, col = env._pixel(4.0, 10.0)  # 1 m behind the start, (5, 10) m, facing east
    assert tuple(img[row, col]) == (225, 45, 45)
    for _ in range(5):
        env.step(np.array([1.0, 1.0, 0.0, 0.0, 0.0], dtype=np.float32))
    moved = env.render()
    assert not np.array_equal(img, moved)
    ansi = PipelineTrackingContinuousEnv(render_mode="ansi", **SMALL)
    ansi.reset(seed=0)
    assert "phase 0/1" in ansi.render()


# =========================================================================== errors
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"action": "rudder"}, "action must be one of thrusters, setpoints"),
        ({"period_s": 0.15}, "period_s must be a whole number"),
        ({"period_s": 0.0}, "period_s"),
        ({"shaping": -1.0}, "shaping"),
        ({"max_episode_steps": 0}, "max_episode_steps"),
        ({"cell_size_m": -5.0}, "cell_size_m"),
        ({"pipeline": [[2, 2, 4]]}, "pipeline"),
    ],
)
def test_bad_arguments_raise_mission_error(kwargs: dict[str, Any], match: str) -> None:
    with pytest.raises(MissionError, match=match):
        make(**kwargs)


def test_bad_actions_raise() -> None:
    env = make()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="not in"):
        env.step(np.zeros(3, dtype=np.float32))
    with pytest.raises(ValueError, match="not in"):
        env.step(np.array([np.nan, 0, 0, 0, 0], dtype=np.float32))
