"""``auvplan/PipelineTracking-v0``: inspect a pipeline on the true world, as a Gymnasium env.

## Description

The pipeline tracking mission of the thesis (section 5.2) on auvplan's simulated ground
truth: the vehicle reaches the pipeline's entrance point, then follows the pipeline leg by
leg to its end, looking at it with its camera (or, once the camera has failed, with the
imaging sonar). It is the world, mission and adapter code of ``auvplan run``, not a second
simulator: the mission file builds the :class:`~auvplan.world.truth.WorldTruth`, each step
is :meth:`WorldTruth.move` (currents push the vehicle one cell along their direction with
their strength as probability), the battery pays :class:`~auvplan.vehicle.EnergyModel`'s
energy with the true current, and the reward is the rule of the adapter's pipeline MDP
(:mod:`auvplan.adapter.pipeline`), computed by the same function for the transition that
actually happened.

## Action Space

``Discrete(7)``, the simple actions in :class:`~auvplan.world.grid.SimpleAction` order:
0 forward, 1 backward, 2 turn left, 3 turn right, 4 up, 5 down, 6 hover. Forward and
backward move along the heading (N = +y, E = +x, S = -y, W = -x); a move out of the grid
or into an obstacle leaves the vehicle where it is.

## Observation Space

``observation="discrete"`` (default): ``Discrete(n)``, the state index of the adapter's
pipeline MDP built on the whole grid (``margin=None``) from the mission's initial world
model: (phase, cell, heading) as :meth:`PipelineMDP.encode` numbers it, plus the absorbing
``done`` state ``n - 1``. Phase 0 is the approach to the entrance, phase j the tracking of
leg j. :meth:`PipelineTrackingEnv.tabular_mdp` returns that MDP.

``observation="features"``: ``Box(13,)`` float32: the cell normalised to [0, 1] (3), the
heading one-hot (4), phase / (legs + 1) (1; 1.0 when done), the vector from the vehicle to
the phase's target (the entrance, then the end of the leg being tracked) over the grid's
size, in [-1, 1] (3), the drift (Chebyshev distance to the entrance, then to the leg) over
the grid's largest side (1), and the battery's fraction (1).

## Rewards

For a step (p, s) -> (p', s') under action a (u: distance along the leg, du = u(s') - u(s)):
the approach earns ``entrance`` (+10) on reaching the entrance point; tracking earns
``level(drift(s')) * max(du, 0)`` (+1 on the pipeline, +0.5 and +0.25 one and two cells
off) when the sensor sees the pipeline from s', ``lost`` (-2) otherwise, minus ``top`` per
cell gone back, plus ``completion`` (+100) on reaching the end. Every step costs
``energy_per_wh`` times the step's energy in Wh with the true current. The values come from
the mission file's ``mission.rewards``.

## Starting State

The mission's ``world.start`` and ``world.start_heading``, phase 0, a full battery.
``reset(options={"start": (x, y, z), "heading": "E"})`` starts elsewhere.

## Episode End

Terminated: the pipeline's end is reached (the ``done`` phase), the battery is empty, or
no sensor or thrusters are left to do the mission with (``info["failure"]`` says which).
Truncated: the mission's ``max_steps`` steps (``max_episode_steps``) have passed.

## Arguments

``mission`` (a bundled scenario name, a mission file's path, a mapping or a Mission; default
``"pipeline-nominal"``), then keyword overrides of its fields, validated as a mission file
(a bad value raises :class:`~auvplan.mission.schema.MissionError`): ``size``, ``start``,
``start_heading``, ``pipeline``, ``currents``, ``obstacles``, ``events``, ``battery_wh``,
``camera``, ``imaging_sonar``, ``rewards``, ``gamma``, ``max_episode_steps``;
``observation`` and ``render_mode`` ("ansi", "rgb_array").

## Faults

The mission's currents act from the first step; its scripted events (``at_step`` and
``on_enter``) fire as in the simulator: a current or an obstacle appears in the truth, a
sensor fails (tracking goes on with the imaging sonar's reward table), the battery drops.
The observation does not reveal them: the tabular MDP is the model of the initial world.

## Version History

* v0: initial version.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from auvplan.adapter.adapter import MissionAdapter
from auvplan.adapter.pipeline import (
    PipelineMDP,
    PipelineRewardSpec,
    SensorLevels,
    build_pipeline_mdp,
)
from auvplan.adapter.pipeline_reward import cells_reward, step_reward
from auvplan.mdp import TabularMDP
from auvplan.mission.mission import Mission, load_mission
from auvplan.mission.schema import (
    MissionError,
    PipelineMission,
    parse_mission,
)
from auvplan.sim.stepper import Stepper, WorldStepper
from auvplan.vehicle import Mode, VehicleState
from auvplan.world.grid import (
    HEADING_NAMES,
    N_ACTIONS,
    N_HEADINGS,
    Cell,
    chebyshev,
    heading_index,
)
from auvplan.world.model import BelievedCurrent, WorldModel
from auvplan.world.truth import MoveOutcome, WorldTruth

__all__ = ["MissionEnv", "PipelineTrackingEnv", "build_mission"]

# keyword argument -> path of the mission file's field it overrides
COMMON_FIELDS: dict[str, tuple[str, ...]] = {
    "size": ("world", "size"),
    "start": ("world", "start"),
    "start_heading": ("world", "start_heading"),
    "obstacles": ("world", "obstacles"),
    "currents": ("currents",),
    "events": ("events",),
    "battery_wh": ("vehicle", "battery_wh"),
    "camera": ("vehicle", "sensors", "camera"),
    "imaging_sonar": ("vehicle", "sensors", "imaging_sonar"),
    "gamma": ("adapter", "gamma"),
    "max_episode_steps": ("max_steps",),
}
PIPELINE_FIELDS: dict[str, tuple[str, ...]] = {
    **COMMON_FIELDS,
    "pipeline": ("mission", "pipeline"),
    "rewards": ("mission", "rewards"),
}


def build_mission(
    mission: str | Path | Mapping[str, Any] | Mission | None,
    *,
    kind: str,
    default: str,
    env_name: str,
    fields: Mapping[str, tuple[str, ...]],
    overrides: Mapping[str, Any],
) -> Mission:
    """The validated Mission of an environment: a mission (scenario name, path, mapping or
    Mission; `default` when None) with keyword overrides written into its fields.

    A mapping given for a field that holds a mapping (``rewards``, ``camera``, ``whale``)
    updates it; any other value replaces it. Everything is checked by
    :func:`~auvplan.mission.schema.parse_mission`, so a bad value raises MissionError naming
    the mission file's field.
    """
    if mission is None:
        mission = default
    if isinstance(mission, Mission):
        data: dict[str, Any] = mission.spec.model_dump()
        source = mission.source
    elif isinstance(mission, Mapping):
        data = copy.deepcopy(dict(mission))
        source = "mission"
    elif isinstance(mission, str | Path):
        loaded = load_mission(mission)
        data, source = loaded.spec.model_dump(), loaded.source
    else:
        raise MissionError(
            f"{env_name}: mission must be a bundled scenario name, a mission file's path, a "
            f"mapping or a Mission (got {mission!r})"
        )
    declared = (
        data.get("mission", {}).get("type") if isinstance(data.get("mission"), dict) else None
    )
    if declared is not None and declared != kind:
        raise MissionError(
            f"{source}: mission.type: {env_name} needs a {kind} mission (got {declared!r})"
        )
    given = {k: v for k, v in overrides.items() if v is not None}
    for key, value in given.items():
        *parents, leaf = fields[key]
        node = data
        for part in parents:
            if not isinstance(node.get(part), dict):
                node[part] = {}
            node = node[part]
        old = node.get(leaf)
        if isinstance(value, Mapping) and isinstance(old, dict):
            node[leaf] = {**old, **copy.deepcopy(dict(value))}
        else:
            node[leaf] = copy.deepcopy(value)
    if given:
        source = f"{env_name}({source} with {', '.join(given)})"
    spec = parse_mission(data, source)
    if spec.mission.type != kind:
        raise MissionError(
            f"{source}: mission.type: {env_name} needs a {kind} mission (got {spec.mission.type!r})"
        )
    return Mission(spec, source)


# --------------------------------------------------------------------- rendering colours
WATER = (16, 38, 82)
GRID_LINE = (12, 30, 66)
CURRENT = (40, 120, 170)
FLOW = (150, 220, 245)
OBSTACLE = (120, 120, 120)
OBSTACLE_HERE = (190, 190, 190)
PIPELINE = (235, 160, 40)
PIPELINE_DONE = (90, 200, 90)
ENDPOINT = (120, 60, 0)
VEHICLE = (225, 45, 45)
VEHICLE_NOSE = (255, 230, 80)
WHALE = (245, 245, 245)
WHALE_PATH = (70, 70, 130)
AREA = (220, 200, 60)
ARROWS = ("^", ">", "v", "<")


class MissionEnv(gym.Env[Any, np.int64]):
    """What both environments share: the mission, a fresh truth, world model and vehicle
    every episode, the true move and its energy, scripted events and the two renderers."""

    # a class attribute (gymnasium.make reads it from the class), typed as Env types it
    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 8}  # noqa: RUF012
    env_name: ClassVar[str] = "MissionEnv"
    observations: ClassVar[tuple[str, ...]] = ("discrete", "features")

    def __init__(
        self,
        mission: Mission,
        render_mode: str | None,
        observation: str,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            modes = ", ".join(self.metadata["render_modes"])
            raise MissionError(
                f"{self.env_name}: render_mode must be one of {modes} or None (got {render_mode!r})"
            )
        if observation not in self.observations:
            raise MissionError(
                f"{self.env_name}: observation must be one of {', '.join(self.observations)} "
                f"(got {observation!r})"
            )
        self.mission = mission
        self.render_mode = render_mode
        self.observation_mode = observation
        self.grid = mission.grid
        self.energy = mission.energy
        self.max_steps = mission.spec.max_steps
        self.action_space: spaces.Space[Any] = spaces.Discrete(N_ACTIONS)
        self._new_run(mission.spec.world.start, heading_index(mission.spec.world.start_heading))

    # ------------------------------------------------------------------ episode state
    def _new_run(self, start: Cell, heading: int) -> None:
        self.stepper: Stepper = WorldStepper.for_mission(self.mission)
        self.truth: WorldTruth = self.stepper.truth
        self.model: WorldModel = self.mission.new_world_model()
        self.vehicle: VehicleState = self.mission.new_vehicle()
        self.vehicle.cell, self.vehicle.heading = start, heading
        self.vehicle.mode = Mode.RUNNING
        self.t = 0
        self.trajectory: list[Cell] = [start]
        self.last_outcome: MoveOutcome | None = None

    def _start_from(self, options: dict[str, Any] | None) -> tuple[Cell, int]:
        world = self.mission.spec.world
        start: Cell = world.start
        heading = heading_index(world.start_heading)
        opts = options or {}
        unknown = set(opts) - {"start", "heading"}
        if unknown:
            raise MissionError(
                f"{self.env_name}: reset options: unknown {sorted(unknown)} (known: start, heading)"
            )
        if opts.get("start") is not None:
            s = tuple(int(v) for v in opts["start"])
            truth = self.mission.new_truth()
            if len(s) != 3 or not truth.free((s[0], s[1], s[2]), 0):
                raise MissionError(
                    f"{self.env_name}: reset options: start {list(s)} is not a free cell of "
                    f"the world of size {list(self.grid.shape)}"
                )
            start = (s[0], s[1], s[2])
        h = opts.get("heading")
        if h is not None:
            if isinstance(h, str) and h.upper() in HEADING_NAMES:
                heading = heading_index(h)
            elif isinstance(h, int | np.integer) and 0 <= int(h) < N_HEADINGS:
                heading = int(h)
            else:
                raise MissionError(
                    f"{self.env_name}: reset options: heading must be N, E, S, W or 0-3 (got {h!r})"
                )
        return start, heading

    def _move(self, action: int) -> tuple[MoveOutcome, float]:
        """One simple action on the truth and its energy: the simulator's step
        (:class:`~auvplan.sim.stepper.WorldStepper`)."""
        done = self.stepper.move(self.vehicle, action, self.t, self.np_random)
        self.trajectory.append(self.vehicle.cell)
        self.last_outcome = done.move
        return done.move, done.energy_wh

    def _fire_events(self) -> list[str]:
        """The mission's scripted events due now (at_step == t, or on entering a box)."""
        return [e.kind for e in self.stepper.fire_events(self.t, self.vehicle)]

    def _check_action(self, action: Any) -> int:
        if not self.action_space.contains(action):
            raise ValueError(f"{self.env_name}: action {action!r} is not in {self.action_space}")
        return int(action)

    def _battery_fraction(self) -> float:
        v = self.vehicle
        return float(np.clip(v.battery_wh / v.capacity_wh, 0.0, 1.0))

    def _position_features(self) -> NDArray[np.float32]:
        c = np.asarray(self.vehicle.cell, dtype=np.float64)
        size = np.maximum(np.asarray(self.grid.shape, dtype=np.float64) - 1.0, 1.0)
        onehot = np.zeros(N_HEADINGS)
        onehot[self.vehicle.heading] = 1.0
        return np.concatenate([c / size, onehot]).astype(np.float32)

    # ------------------------------------------------------------------ rendering
    def render(self) -> Any:
        """A top-down uint8 image ("rgb_array") or a text top view of the vehicle's depth
        layer ("ansi")."""
        if self.render_mode is None:
            gym.logger.warn(
                f"{self.env_name}: render() was called without a render_mode; make the "
                "environment with render_mode='rgb_array' or 'ansi'"
            )
            return None
        if self.render_mode == "ansi":
            return self._render_ansi()
        return self._render_rgb()

    @property
    def cell_px(self) -> int:
        return max(4, min(24, 480 // max(self.grid.nx, self.grid.ny)))

    def _render_rgb(self) -> NDArray[np.uint8]:
        nx, ny, _ = self.grid.shape
        px = self.cell_px
        canvas = np.empty((ny, nx, 3), dtype=np.float64)  # [row = ny-1-y, col = x]
        canvas[:] = WATER
        self._paint_mission(canvas)
        for cur in self.truth.currents:
            mask = np.zeros((nx, ny), dtype=bool)
            mask[cur.lo[0] : cur.hi[0] + 1, cur.lo[1] : cur.hi[1] + 1] = True
            _blend(canvas, mask, CURRENT, 0.3 + 0.4 * cur.strength)
        if self.truth.blocked:
            occ = self.grid.occupancy(self.truth.blocked)
            _blend(canvas, np.asarray(occ.any(axis=2), dtype=bool), OBSTACLE, 1.0)
            _blend(canvas, occ[:, :, self.vehicle.cell[2]], OBSTACLE_HERE, 1.0)
        img = np.repeat(np.repeat(canvas, px, axis=0), px, axis=1)
        if px >= 8:
            img[::px, :] = GRID_LINE
            img[:, ::px] = GRID_LINE
        self._paint_flow(img)
        self._paint_cells(img)
        self._paint_vehicle(img)
        return np.ascontiguousarray(img.astype(np.uint8))

    def _paint_flow(self, img: NDArray[np.float64]) -> None:
        """A bright edge on the downstream side of every current cell (a dot in the middle
        for a vertical current)."""
        px, ny = self.cell_px, self.grid.ny
        k = max(1, px // 6)
        for cur in self.truth.currents:
            dx, dy, _ = cur.direction
            for x in range(cur.lo[0], cur.hi[0] + 1):
                for y in range(cur.lo[1], cur.hi[1] + 1):
                    r0, c0 = (ny - 1 - y) * px, x * px
                    rows, cols = slice(r0 + 1, r0 + px), slice(c0 + 1, c0 + px)
                    if dx > 0:
                        cols = slice(c0 + px - k, c0 + px)
                    elif dx < 0:
                        cols = slice(c0 + 1, c0 + 1 + k)
                    elif dy > 0:
                        rows = slice(r0 + 1, r0 + 1 + k)
                    elif dy < 0:
                        rows = slice(r0 + px - k, r0 + px)
                    else:
                        mid = px // 2
                        rows = slice(r0 + mid - k // 2, r0 + mid + k - k // 2)
                        cols = slice(c0 + mid - k // 2, c0 + mid + k - k // 2)
                    img[rows, cols] = FLOW

    def _paint_mission(self, canvas: NDArray[np.float64]) -> None:
        """Mission layers on the one-pixel-per-cell canvas (subclasses)."""

    def _paint_cells(self, img: NDArray[np.float64]) -> None:
        """Mission markers drawn as cell squares on the full image (subclasses)."""

    def _square(
        self, img: NDArray[np.float64], cell: Cell, color: tuple[int, int, int], inset: int
    ) -> None:
        px, ny = self.cell_px, self.grid.ny
        r0, c0 = (ny - 1 - cell[1]) * px, cell[0] * px
        img[r0 + inset : r0 + px - inset, c0 + inset : c0 + px - inset] = color

    def _paint_vehicle(self, img: NDArray[np.float64]) -> None:
        v = self.vehicle
        px, ny = self.cell_px, self.grid.ny
        inset = max(1, px // 6)
        self._square(img, v.cell, VEHICLE, inset)
        r0, c0 = (ny - 1 - v.cell[1]) * px, v.cell[0] * px
        k = max(1, px // 4)
        lo, hi = inset, px - inset
        nose = {
            0: (slice(r0 + lo, r0 + lo + k), slice(c0 + lo, c0 + hi)),
            1: (slice(r0 + lo, r0 + hi), slice(c0 + hi - k, c0 + hi)),
            2: (slice(r0 + hi - k, r0 + hi), slice(c0 + lo, c0 + hi)),
            3: (slice(r0 + lo, r0 + hi), slice(c0 + lo, c0 + lo + k)),
        }[v.heading]
        img[nose] = VEHICLE_NOSE

    def _render_ansi(self) -> str:
        nx, ny, _ = self.grid.shape
        z = self.vehicle.cell[2]
        chars = np.full((nx, ny), ".", dtype="<U1")
        for cur in self.truth.currents:
            if cur.lo[2] <= z <= cur.hi[2]:
                chars[cur.lo[0] : cur.hi[0] + 1, cur.lo[1] : cur.hi[1] + 1] = "~"
        self._ansi_mission(chars, z)
        for b in self.truth.blocked:
            if b[2] == z:
                chars[b[0], b[1]] = "#"
        v = self.vehicle
        chars[v.cell[0], v.cell[1]] = ARROWS[v.heading]
        rows = ["".join(chars[:, y]) for y in range(ny - 1, -1, -1)]
        return "\n".join([self._status_line(), *rows, self._legend()]) + "\n"

    def _ansi_mission(self, chars: NDArray[np.str_], z: int) -> None:
        """Mission symbols on the text layer (subclasses)."""

    def _status_line(self) -> str:
        v = self.vehicle
        return (
            f"step {self.t}  cell {list(v.cell)}  heading {v.heading_name}  "
            f"battery {v.battery_wh:.1f}/{v.capacity_wh:.0f} Wh  (depth layer z={v.cell[2]})"
        )

    def _legend(self) -> str:
        return "legend: ^>v< vehicle  # obstacle  ~ current"


def _blend(
    canvas: NDArray[np.float64],
    mask_xy: NDArray[np.bool_],
    color: tuple[int, int, int],
    alpha: float,
) -> None:
    """Paint the (nx, ny) mask onto the (ny, nx, 3) canvas, north up."""
    m = mask_xy.T[::-1]
    canvas[m] = (1.0 - alpha) * canvas[m] + alpha * np.asarray(color, dtype=np.float64)


class PipelineTrackingEnv(MissionEnv):
    """``auvplan/PipelineTracking-v0``; the module docstring is its documentation."""

    env_name: ClassVar[str] = "PipelineTracking-v0"

    def __init__(
        self,
        mission: str | Path | Mapping[str, Any] | Mission | None = None,
        *,
        render_mode: str | None = None,
        observation: str = "discrete",
        size: tuple[int, int, int] | list[int] | None = None,
        start: tuple[int, int, int] | list[int] | None = None,
        start_heading: str | None = None,
        pipeline: list[Any] | None = None,
        currents: list[Any] | None = None,
        obstacles: list[Any] | None = None,
        events: list[Any] | None = None,
        battery_wh: float | None = None,
        camera: Mapping[str, Any] | None = None,
        imaging_sonar: Mapping[str, Any] | None = None,
        rewards: Mapping[str, Any] | None = None,
        gamma: float | None = None,
        max_episode_steps: int | None = None,
    ) -> None:
        overrides = {
            "size": size,
            "start": start,
            "start_heading": start_heading,
            "pipeline": pipeline,
            "currents": currents,
            "obstacles": obstacles,
            "events": events,
            "battery_wh": battery_wh,
            "camera": camera,
            "imaging_sonar": imaging_sonar,
            "rewards": rewards,
            "gamma": gamma,
            "max_episode_steps": max_episode_steps,
        }
        m = build_mission(
            mission,
            kind="pipeline_tracking",
            default="pipeline-nominal",
            env_name=self.env_name,
            fields=PIPELINE_FIELDS,
            overrides=overrides,
        )
        super().__init__(m, render_mode, observation)
        spec = m.spec.mission
        assert isinstance(spec, PipelineMission) and m.pipeline is not None
        self.pipeline = m.pipeline
        self.n_legs = len(self.pipeline.segments)
        self.rewards = PipelineRewardSpec(
            spec.rewards.entrance, spec.rewards.completion, spec.rewards.energy_per_wh
        )
        self.adapter = MissionAdapter(m, seed=m.spec.seed)
        sensor = self.adapter.sensor_levels(self.vehicle)
        if sensor is None:
            raise MissionError(
                f"{m.source}: vehicle.sensors: pipeline tracking needs a camera or an imaging "
                "sonar (got neither)"
            )
        self.initial_sensor: SensorLevels = sensor
        self.sensor: SensorLevels | None = sensor
        self.phase = 0
        self.failure: str | None = None
        self._pmdp: PipelineMDP | None = None
        self.observation_space: spaces.Space[Any]
        if observation == "discrete":
            self.observation_space = spaces.Discrete(self.pipeline_mdp().mdp.n_states)
        else:
            low = np.zeros(13, dtype=np.float32)
            high = np.ones(13, dtype=np.float32)
            low[9:12] = -1.0
            self.observation_space = spaces.Box(low, high, dtype=np.float32)

    # ------------------------------------------------------------------ the MDP bridge
    def pipeline_mdp(self) -> PipelineMDP:
        """The adapter's pipeline MDP of the mission's initial world model, on the whole
        grid (margin=None), from phase 0, with the initial sensor's rewards: its state
        numbering is the discrete observation's."""
        if self._pmdp is None:
            m = self.mission
            self._pmdp = build_pipeline_mdp(
                m.grid,
                m.new_world_model(),
                self.initial_sensor,
                self.rewards,
                m.energy,
                m.spec.adapter.gamma,
                0,
                m.spec.world.start,
                None,
            )
        return self._pmdp

    def tabular_mdp(self, gamma: float | None = None, known_truth: bool = False) -> TabularMDP:
        """The TabularMDP of the environment's world model, numbered as the discrete
        observation, so planners and learners can be compared on it.

        By default the model of the mission's initial world model (charted obstacles, no
        currents: what the vehicle knows before it starts). ``known_truth=True`` builds it
        on the truth as it is now instead: its obstacles, and its currents with their true
        strengths. ``gamma`` defaults to the mission's ``adapter.gamma``.
        """
        if not known_truth:
            mdp = self.pipeline_mdp().mdp
        else:
            m = self.mission
            model = m.new_world_model()
            model.blocked = set(self.truth.blocked)
            n = 1_000_000
            for cur in self.truth.currents:
                cells = {c for c in cur.cells if self.grid.contains(c)}
                pushes = round(cur.strength * n)
                model.currents.append(
                    BelievedCurrent(
                        cur.direction,
                        cells,
                        dict.fromkeys(cells, pushes),
                        dict.fromkeys(cells, n),
                    )
                )
            mdp = build_pipeline_mdp(
                m.grid,
                model,
                self.initial_sensor,
                self.rewards,
                m.energy,
                m.spec.adapter.gamma,
                0,
                m.spec.world.start,
                None,
            ).mdp
        return mdp if gamma is None else mdp.with_gamma(gamma)

    # ------------------------------------------------------------------ Gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        super().reset(seed=seed)
        start, heading = self._start_from(options)
        self._new_run(start, heading)
        self.phase = 0
        self.failure = None
        fired = self._fire_events()
        self.sensor = self.adapter.sensor_levels(self.vehicle)
        self._check_failure()
        return self._obs(), self._info(0.0, fired)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        a = self._check_action(action)
        if self._terminated():
            return self._obs(), 0.0, True, False, self._info(0.0, [])
        sensor = self.sensor
        assert sensor is not None
        before = self.vehicle.cell
        outcome, energy = self._move(a)
        reward, self.phase = step_reward(
            self.pipeline, sensor, self.rewards, self.phase, (before, outcome.cell), energy
        )
        self.t += 1
        fired = self._fire_events()
        self.sensor = self.adapter.sensor_levels(self.vehicle)
        self._check_failure()
        terminated = self._terminated()
        truncated = not terminated and self.t >= self.max_steps
        return self._obs(), float(reward), terminated, truncated, self._info(energy, fired)

    def transition_reward(
        self, phase: int, before: Cell, after: Cell, sensor: SensorLevels
    ) -> float:
        """r(p, s, s') of the adapter's pipeline MDP for one realised transition, energy
        aside: :func:`auvplan.adapter.pipeline.transition_reward`, the function the MDP's
        rows are built from (the step's reward is :func:`auvplan.adapter.pipeline_reward.
        step_reward` of it, minus the energy)."""
        return cells_reward(self.pipeline, sensor, self.rewards, phase, (before, after))[0]

    @property
    def pipeline_done(self) -> bool:
        return self.phase > self.n_legs

    def _check_failure(self) -> None:
        if self.failure is not None:
            return
        if not self.vehicle.has("thrusters"):
            self.failure = "the thrusters failed"
        elif self.sensor is None:
            self.failure = "no working sensor to inspect the pipeline (camera and sonar failed)"

    def _terminated(self) -> bool:
        return self.pipeline_done or self.vehicle.battery_wh <= 0.0 or self.failure is not None

    def _obs(self) -> Any:
        v = self.vehicle
        if self.observation_mode == "discrete":
            pm = self.pipeline_mdp()
            if self.pipeline_done:
                return pm.done
            return pm.encode(self.phase, v.cell, v.heading)
        return self._features()

    def _features(self) -> NDArray[np.float32]:
        v = self.vehicle
        size = np.maximum(np.asarray(self.grid.shape, dtype=np.float64) - 1.0, 1.0)
        cell = np.asarray(v.cell, dtype=np.float64)
        if self.pipeline_done:
            target, drift = cell, 0.0
        elif self.phase == 0:
            target = np.asarray(self.pipeline.entrance, dtype=np.float64)
            drift = float(chebyshev(v.cell, self.pipeline.entrance))
        else:
            seg = self.pipeline.segments[self.phase - 1]
            target = np.asarray(seg.end, dtype=np.float64)
            drift = float(seg.offset(np.asarray([v.cell]))[0])
        extra = [
            self.phase / (self.n_legs + 1),
            *np.clip((target - cell) / size, -1.0, 1.0),
            min(1.0, drift / float(size.max())),
            self._battery_fraction(),
        ]
        return np.concatenate([self._position_features(), np.asarray(extra)]).astype(np.float32)

    def _info(self, energy: float, fired: list[str]) -> dict[str, Any]:
        v = self.vehicle
        out = self.last_outcome
        return {
            "step": self.t,
            "cell": v.cell,
            "heading": v.heading_name,
            "phase": self.phase,
            "pipeline_done": self.pipeline_done,
            "battery_wh": v.battery_wh,
            "energy_wh": energy,
            "pushed": out is not None and out.pushed is not None,
            "sensor": None if self.sensor is None else self.sensor.name,
            "events": fired,
            "failure": self.failure,
        }

    # ------------------------------------------------------------------ rendering
    def _paint_mission(self, canvas: NDArray[np.float64]) -> None:
        nx, ny, _ = self.grid.shape
        done_mask = np.zeros((nx, ny), dtype=bool)
        todo = np.zeros((nx, ny), dtype=bool)
        arc_done = (
            self.pipeline.length + 1
            if self.pipeline_done
            else (0 if self.phase == 0 else self.pipeline.segments[self.phase - 1].arc_start)
        )
        for i, c in enumerate(self.pipeline.cells):
            (done_mask if i < arc_done else todo)[c[0], c[1]] = True
        _blend(canvas, todo, PIPELINE, 1.0)
        _blend(canvas, done_mask, PIPELINE_DONE, 1.0)

    def _paint_cells(self, img: NDArray[np.float64]) -> None:
        inset = max(1, self.cell_px // 3)
        self._square(img, self.pipeline.entrance, ENDPOINT, inset)
        self._square(img, self.pipeline.end, ENDPOINT, inset)

    def _ansi_mission(self, chars: NDArray[np.str_], z: int) -> None:
        for c in self.pipeline.cells:
            if c[2] == z:
                chars[c[0], c[1]] = "="
            elif chars[c[0], c[1]] == ".":
                chars[c[0], c[1]] = ":"
        e = self.pipeline.entrance
        if e[2] == z:
            chars[e[0], e[1]] = "E"

    def _status_line(self) -> str:
        phase = "done" if self.pipeline_done else f"{self.phase}/{self.n_legs}"
        return f"{super()._status_line()}  phase {phase}"

    def _legend(self) -> str:
        return f"{super()._legend()}  = pipeline here  : pipeline at another depth  E entrance"
