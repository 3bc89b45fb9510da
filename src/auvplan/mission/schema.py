"""The mission file schema (YAML), validated with pydantic.

Every model forbids unknown keys, and every number has a finite range that makes physical
sense (no float is NaN or infinite, no boolean passes as a number); each range is in the
field's description, so `auvplan schema` shows it. `load_mission_file` reads a file within
bounds (its size, its nesting depth, the values its aliases expand to) and turns any problem
(an unreadable or non-UTF-8 file, a YAML syntax error, an unknown key, a wrong type, a value
out of range, a point outside the world, an impossible combination) into one
:class:`MissionError` whose message names the field path (or the line) and the value; the
value is cut short and the list of problems capped. The reference is docs/missions.md.
"""

from __future__ import annotations

import importlib
import itertools
import math
import reprlib
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal, Union

import yaml
from pydantic import (
    BeforeValidator,
    Field,
    Strict,
    ValidationError,
    ValidationInfo,
    field_validator,
)

from auvplan.errors import AuvplanError
from auvplan.mission.events.base import EventSpec
from auvplan.mission.events.registry import EVENT_SPECS
from auvplan.mission.fields import (
    MAX_STEPS,
    Box,
    CapabilityName,
    Coordinate,
    CurrentSpec,
    Int,
    Point,
    Probability,
    Real,
    _Strict,
)
from auvplan.mission.primitives.registry import PRIMITIVES

if TYPE_CHECKING:
    from auvplan.control.spec import ControllersSpec
    from auvplan.dynamics.params import DynamicsSpec
    from auvplan.ocean.spec import OceanSpec

# ------------------------------------------------------------------ limits
MAX_FILE_BYTES = 1 << 20  # 1 MiB: a mission file is a few kB of YAML
MAX_DEPTH = 64  # mappings and lists nested in each other (the schema needs 6)
MAX_VALUES = 100_000  # values in a file, an alias counted as all the values it stands for
MAX_INT_CHARS = 100  # characters of one integer in a file
MAX_POINTS = 10_000  # waypoints of a pipeline or a whale path; primitives of a plan
MAX_ITEMS = 1_000  # obstacles, currents, events
MAX_PATH_CELLS = 100_000  # cells along a pipeline, or along a whale's path
MAX_OBSTACLE_CELLS = 200_000  # cells blocked by all obstacles, charted and appearing
MAX_REWARD = 1e6  # |value| of one reward term
SHOW_PROBLEMS = 20  # problems listed in one message; the rest are counted
SHOW_CHARS = 100  # characters of a value quoted in a message

Heading = Literal["N", "E", "S", "W"]
Reward = Annotated[float, Strict(), Field(ge=-MAX_REWARD, le=MAX_REWARD)]
Steps = Annotated[int, Strict(), Field(ge=1, le=MAX_STEPS)]
Band = Annotated[int, Strict(), Field(ge=0, le=12)]  # the window check says the rest


class MissionError(AuvplanError):
    """A mission file is invalid; the message names the field path and the value."""


def _lazy_spec(module: str, name: str) -> Callable[[Any], Any]:
    """A validator of a nested spec defined in another package (auvplan.dynamics,
    auvplan.control, auvplan.ocean), imported only when a mission file gives the key, so
    that importing the schema stays light (`auvplan schema` answers at once). The nested
    model's own errors become one message naming each sub-field and its value."""

    def validate(value: Any) -> Any:
        if value is None:
            return None
        cls = getattr(importlib.import_module(module), name)
        if isinstance(value, cls):
            return value
        try:
            return cls.model_validate(value)
        except ValidationError as exc:
            parts = []
            for e in exc.errors(include_url=False)[:SHOW_PROBLEMS]:
                loc = _path(tuple(e["loc"]))
                value_of = e.get("input")
                shown = "" if isinstance(value_of, dict) else f" (got {_show(value_of)})"
                parts.append(f"{loc}: {_message(e)}{shown}")
            raise ValueError("; ".join(parts)) from None

    return validate


if TYPE_CHECKING:
    DynamicsField = DynamicsSpec | None
    ControllersField = ControllersSpec | None
    OceanField = OceanSpec | None
else:  # validated by the packages' own pydantic models, imported on first use
    DynamicsField = Annotated[
        Any, BeforeValidator(_lazy_spec("auvplan.dynamics.params", "DynamicsSpec"))
    ]
    ControllersField = Annotated[
        Any, BeforeValidator(_lazy_spec("auvplan.control.spec", "ControllersSpec"))
    ]
    OceanField = Annotated[Any, BeforeValidator(_lazy_spec("auvplan.ocean.spec", "OceanSpec"))]

CellSize = Annotated[float, Strict(), Field(gt=0.0, le=1000.0)]


_REWARD_RANGE = "; in [-1e6, 1e6]"
_STEPS_RANGE = f"; an int in [1, {MAX_STEPS:,}]"
_CELL = "a cell coordinate; in [0, the world's size on its axis)"


class World(_Strict):
    size: Point = Field(
        default=(30, 30, 30), description="cells along x, y, z; each side in [2, 500]"
    )
    start: Point = Field(
        default=(2, 2, 0), description="the vehicle's start cell, inside the world"
    )
    start_heading: Heading = "E"
    obstacles: list[Box] = Field(
        default_factory=list,
        max_length=MAX_ITEMS,
        description=f"charted obstacles, known; at most {MAX_ITEMS:,}, and all obstacles "
        f"together block at most {MAX_OBSTACLE_CELLS:,} cells",
    )
    cell_size_m: CellSize = Field(
        default=5.0,
        description="m, the side of a map cell: the planner's resolution (cell c is centred "
        "at c * cell_size_m); the default is the cruise speed 0.5 m/s times the 10 s step; "
        "in (0, 1000]",
    )
    units: Literal["cells", "m"] = Field(
        default="cells",
        description="the units of the file's points: cells, or m (metres, each point mapped "
        "to the map cell that contains it; world.size stays in cells)",
    )
    ocean: OceanField = Field(
        default=None,
        description="continuous mode: further current fields (box, uniform, gridded file; "
        "shear and tide), added to the currents (docs/ocean.md); null: none",
    )


class CameraSpec(_Strict):
    range: Real = Field(
        default=6.0, gt=0.0, le=1000.0, description="cells, Euclidean; in (0, 1000]"
    )
    fov_deg: Real = Field(default=120.0, gt=0.0, le=360.0, description="degrees; in (0, 360]")
    detection_prob: Probability = Field(default=1.0, description="per step in view; in [0, 1]")


class SonarSpec(_Strict):
    range: Int = Field(default=4, ge=1, le=50, description="cells, Chebyshev; an int in [1, 50]")


class Sensors(_Strict):
    camera: CameraSpec | None = Field(default_factory=CameraSpec)
    imaging_sonar: SonarSpec | None = Field(default_factory=SonarSpec)


class EnergySpec(_Strict):
    thruster_power_w: Real = Field(default=1000.0, gt=0.0, le=1e5, description="W; in (0, 1e5]")
    hotel_power_w: Real = Field(default=200.0, ge=0.0, le=1e5, description="W; in [0, 1e5]")
    step_seconds: Real = Field(default=10.0, gt=0.0, le=3600.0, description="s; in (0, 3600]")


class NavigationSpec(_Strict):
    """Continuous mode: the noise of the navigation fixes the executive, the adapter and the
    current observer see (docs/missions.md, "Navigation"); the truth stays exact."""

    position_noise_m: Real = Field(
        default=0.0, ge=0.0, le=100.0, description="σ of the east and north fixes, m; in [0, 100]"
    )
    depth_noise_m: Real = Field(
        default=0.0, ge=0.0, le=100.0, description="σ of the depth fix, m; in [0, 100]"
    )
    heading_noise_deg: Real = Field(
        default=0.0, ge=0.0, le=180.0, description="σ of the heading fix, degrees; in [0, 180]"
    )
    seed: Int | None = Field(
        default=None,
        ge=0,
        le=2**32 - 1,
        description="seed of the noise, an int in [0, 2**32 - 1]; null: the mission's seed + 7919",
    )


class VehicleSpec(_Strict):
    battery_wh: Real = Field(
        default=1500.0, gt=0.0, le=1e6, description="capacity, Wh; in (0, 1e6]"
    )
    reserve_fraction: Real = Field(
        default=0.1, ge=0.0, lt=1.0, description="part of the capacity kept in reserve; in [0, 1)"
    )
    energy: EnergySpec = Field(default_factory=EnergySpec)
    sensors: Sensors = Field(default_factory=Sensors)
    extra_capabilities: list[CapabilityName] = Field(
        default_factory=list,
        max_length=100,
        description="further named capabilities; at most 100 names of 1 to 100 characters",
    )
    dynamics: DynamicsField = Field(
        default=None,
        description="continuous mode: the 4-DOF model's parameters (DynamicsSpec, "
        "docs/dynamics.md); null: the documented LUMA-sized defaults",
    )
    controllers: ControllersField = Field(
        default=None,
        description="continuous mode: the controllers' gains (ControllersSpec, "
        "docs/dynamics.md); null: the tuned defaults",
    )
    navigation: NavigationSpec = Field(
        default_factory=NavigationSpec,
        description="continuous mode: Gaussian noise of the navigation fixes; none by default",
    )


class PipelineRewards(_Strict):
    """Thesis 5.2 values; see docs/missions.md for how they enter the MDP."""

    entrance: Reward = Field(
        default=10.0, description="on reaching the entrance point" + _REWARD_RANGE
    )
    tracking: Reward = Field(
        default=1.0, description="per cell inspected on the pipeline" + _REWARD_RANGE
    )
    drift_1: Reward = Field(
        default=0.5, description="per cell inspected 1 cell off" + _REWARD_RANGE
    )
    drift_2: Reward = Field(
        default=0.25, description="per cell inspected 2 cells off" + _REWARD_RANGE
    )
    lost: Reward = Field(
        default=-2.0, description="per step the sensor cannot see the pipeline" + _REWARD_RANGE
    )
    completion: Reward = Field(
        default=100.0, description="on completing the last leg" + _REWARD_RANGE
    )
    energy_per_wh: Real = Field(default=0.03, ge=0.0, le=MAX_REWARD, description="in [0, 1e6]")


class SonarRewards(_Strict):
    """What tracking with the imaging sonar earns per cell: a coarser image, lower value."""

    tracking: Reward = Field(default=0.5, description="on the pipeline" + _REWARD_RANGE)
    drift_1: Reward = Field(default=0.4, description="1 cell off" + _REWARD_RANGE)
    drift_2: Reward = Field(default=0.25, description="2 cells off" + _REWARD_RANGE)
    drift_3: Reward = Field(default=0.1, description="3 cells off" + _REWARD_RANGE)


class PipelineMission(_Strict):
    type: Literal["pipeline_tracking"]
    pipeline: list[Point] = Field(
        min_length=2,
        max_length=MAX_POINTS,
        description=f"waypoints, 2 to {MAX_POINTS:,}; at most {MAX_PATH_CELLS:,} cells long",
    )
    rewards: PipelineRewards = Field(default_factory=PipelineRewards)
    sonar_rewards: SonarRewards = Field(default_factory=SonarRewards)


class WhaleSpec(_Strict):
    path: list[Point] = Field(
        min_length=2,
        max_length=MAX_POINTS,
        description=f"waypoints, 2 to {MAX_POINTS:,}; at most {MAX_PATH_CELLS:,} cells long",
    )
    speed: Real = Field(default=0.5, gt=0.0, le=1.0, description="cells per step; in (0, 1]")
    loop: bool = True
    start_step: Int = Field(
        default=0, ge=0, le=MAX_STEPS, description=f"an int in [0, {MAX_STEPS:,}]"
    )


class WhaleRewards(_Strict):
    standoff: Reward = Field(
        default=1.0, description="per step in the band, the whale in view" + _REWARD_RANGE
    )
    too_close: Reward = Field(
        default=-2.0, description="per step closer than the band" + _REWARD_RANGE
    )
    collision: Reward = Field(
        default=-20.0, description="a step into the whale's cell" + _REWARD_RANGE
    )
    far: Reward = Field(
        default=-0.5, description="per step and cell beyond the band" + _REWARD_RANGE
    )
    out_of_view: Reward = Field(
        default=-0.5, description="per step in the band, the whale out of view" + _REWARD_RANGE
    )
    energy_per_wh: Real = Field(default=0.03, ge=0.0, le=MAX_REWARD, description="in [0, 1e6]")


class BeliefTrackerSpec(_Strict):
    """The belief tracker's settings (docs/missions.md, "Whale tracking on a belief")."""

    particles: Int = Field(
        default=600, ge=50, le=20_000, description="particles of the filter; in [50, 20,000]"
    )
    spread_limit: Real = Field(
        default=8.0,
        ge=0.5,
        le=100.0,
        description="cells; the vehicle gives up and returns to the start when the belief's "
        "RMS spread exceeds it; in [0.5, 100]",
    )
    turn_prob: Probability = Field(
        default=0.08,
        description="the motion model's chance of a turn per step (a corner, or a bend of "
        "up to turn_deg); in [0, 1]",
    )
    velocity_noise: Real = Field(
        default=0.005,
        ge=0.0,
        le=1.0,
        description="cells/step per step: the wobble of the velocity between turns; in [0, 1]",
    )
    turn_deg: Real = Field(
        default=90.0,
        ge=0.0,
        le=180.0,
        description="degrees; a turn of the motion model bends the course by at most this "
        "much; in [0, 180]",
    )
    corner_share: Probability = Field(
        default=0.0,
        description="the share of the motion model's turns that are corners: a right angle, "
        "to either side (the rest bend the course by up to turn_deg); in [0, 1]",
    )
    memory: Int = Field(
        default=12,
        ge=0,
        le=200,
        description="steps; the looks before the first sighting that weigh its particles "
        "(a whale that has just come into view was not in view before, unseen); in [0, 200]",
    )
    miss_trust: Probability = Field(
        default=1.0,
        description="how much the filter trusts a non-detection: it weighs a particle in view "
        "by 1 - miss_trust * detection_prob; below 1 for a camera that misses for other "
        "reasons (occlusion, turbidity); in [0, 1]",
    )
    look_bonus: Real = Field(
        default=4.0,
        ge=0.0,
        le=1e6,
        description="reward units per unit of detection probability: QMDP's information "
        "bonus, the pull to look where the belief says the whale is; 0: plain QMDP; "
        "in [0, 1e6]",
    )
    look_horizon: Int = Field(
        default=3,
        ge=1,
        le=4,
        description="steps; the information bonus is the chance of a detection within this "
        "many steps (the first action, then the best continuation); in [1, 4]",
    )
    energy_slack: Real = Field(
        default=8.0,
        ge=0.0,
        le=1e6,
        description="reward units: QMDP takes the action of least energy among those whose "
        "value is within this times the chance that holding station keeps the whale "
        "detected over look_horizon steps of the best; 0: the best; in [0, 1e6]",
    )
    search_bonus: Real = Field(
        default=10_000.0,
        ge=0.0,
        le=1e6,
        description="reward units per unit of detection probability: the pull of the "
        "long look-ahead, the chance of a detection within search_horizon steps over "
        "trips (macro-actions), times the share of the belief that holding station would "
        "lose from view within look_horizon steps; 0: no search; in [0, 1e6]",
    )
    search_horizon: Int = Field(
        default=10,
        ge=1,
        le=30,
        description="steps; the horizon of the search over trips; in [1, 30]",
    )
    search_reach: Int = Field(
        default=5,
        ge=0,
        le=15,
        description="cells; the longest move of a trip of the search; in [0, 15]",
    )
    collision_risk: Probability = Field(
        default=1.0,
        description="the highest chance, by the belief, that the whale is within the safety "
        "radius of the cell an action moves to, one step on; riskier actions are not "
        "taken (while a safer one exists); 1: no limit; in [0, 1]",
    )
    hold_until_course: bool = Field(
        default=True,
        description="until a second sighting gives the whale's course, followTarget holds "
        "the pose it saw the whale from (hovers, the camera facing as it was) rather than "
        "planning on a belief whose course is still the prior's",
    )
    planner: Literal["qmdp", "pomcp"] = Field(
        default="qmdp", description="QMDP over the relative whale MDP, or POMCP online"
    )
    simulations: Int = Field(
        default=120, ge=1, le=100_000, description="POMCP simulations a step; in [1, 100,000]"
    )
    depth: Int = Field(default=8, ge=1, le=100, description="POMCP search depth; in [1, 100]")


class WhaleMission(_Strict):
    type: Literal["whale_tracking"]
    tracker: Literal["thesis", "belief"] = Field(
        default="thesis",
        description="thesis: the last sighting, lost after track_timeout unseen steps; "
        "belief: a particle filter, and planning on it",
    )
    belief: BeliefTrackerSpec = Field(default_factory=BeliefTrackerSpec)
    whale: WhaleSpec
    area: Box
    window: Int = Field(default=6, ge=3, le=12, description="cells; an int in [3, 12]")
    standoff: tuple[Band, Band] = Field(
        default=(2, 3), description="[min, max] cells, 1 <= min <= max < window"
    )
    track_timeout: Steps = Field(
        default=8, description="steps unseen before the track is lost" + _STEPS_RANGE
    )
    wait_timeout: Steps = Field(
        default=80, description="steps waitForTarget waits at most" + _STEPS_RANGE
    )
    min_tracking_steps: Steps = Field(
        default=30, description="steps of following that complete the mission" + _STEPS_RANGE
    )
    follow_steps: Steps = Field(
        default=120, description="steps followTarget follows" + _STEPS_RANGE
    )
    rewards: WhaleRewards = Field(default_factory=WhaleRewards)

    @field_validator("standoff")
    @classmethod
    def _standoff(cls, band: tuple[int, int], info: ValidationInfo) -> tuple[int, int]:
        window = info.data.get("window", 6)
        lo, hi = band
        if not 1 <= lo <= hi < window:
            raise ValueError(f"the band must satisfy 1 <= min <= max < window ({window})")
        return band


if TYPE_CHECKING:
    Event = EventSpec
else:  # one spec a kind, from the events' registry: a new kind needs no line here
    Event = Annotated[Union[EVENT_SPECS], Field(discriminator="kind")]  # noqa: UP007


if TYPE_CHECKING:
    PrimitiveName = str
else:  # the registry's names, so a new primitive needs no line here
    PrimitiveName = Literal[tuple(PRIMITIVES)]


class PrimitiveSpec(_Strict):
    """One primitive of an operator-written plan (see docs/missions.md for each one).

    The fields are every primitive's parameters, as a mission file writes them; each
    primitive's class (mission/primitives/, by name in PRIMITIVES) says which it takes and
    which it requires, and builds itself from this entry (`primitive_from_spec`)."""

    primitive: PrimitiveName
    x: Coordinate | None = Field(default=None, description=_CELL)
    y: Coordinate | None = Field(default=None, description=_CELL)
    z: Coordinate | None = Field(default=None, description=_CELL)
    heading: Heading | None = None
    to_index: Int | None = Field(
        default=None,
        ge=0,
        le=MAX_PATH_CELLS,
        description="a pipeline cell index, from 0; in [0, the pipeline's length in cells]",
    )
    sensor: Literal["camera", "imaging_sonar"] | None = None
    steps: Steps | None = Field(default=None, description=f"an int in [1, {MAX_STEPS:,}]")


Algorithm = Literal[
    "value_iteration",
    "gauss_seidel",
    "policy_iteration",
    "prioritized_sweeping",
    "q_learning",
    "dyna_q",
    "lrtdp",
    "lao_star",
]


class AdapterSpec(_Strict):
    algorithm: Algorithm = "value_iteration"
    gamma: Real = Field(default=0.98, gt=0.0, le=0.9999, description="discount; in (0, 0.9999]")
    epsilon: Real = Field(default=1e-3, ge=1e-9, le=1e3, description="tolerance; in [1e-9, 1e3]")
    max_iter: Int = Field(
        default=10_000, ge=1, le=1_000_000, description="an int in [1, 1,000,000]"
    )
    learning_steps: Int = Field(
        default=2_000_000, ge=1, le=1_000_000_000, description="an int in [1, 1,000,000,000]"
    )
    planning_steps: Int = Field(default=10, ge=1, le=1000, description="an int in [1, 1000]")
    max_plan_steps: Steps = Field(default=400, description="longest plan, steps" + _STEPS_RANGE)
    replan: bool = True
    patience: Steps = Field(
        default=6, description="steps steering back without the replanner" + _STEPS_RANGE
    )
    current_spread: Int = Field(default=3, ge=0, le=10, description="cells; an int in [0, 10]")
    planning_margin: Int | None = Field(
        default=6, ge=1, le=500, description="cells; an int in [1, 500], or null: the whole grid"
    )
    horizon: Annotated[Int, Field(ge=8, le=100_000)] | Literal["auto"] | None = Field(
        default="auto",
        description="cells of the route planned in full at a time (the receding horizon: "
        "a longer route is planned one stretch at a time along the coarse search's path, "
        "each plan ending with planAhead); an int in [8, 100,000], null: the whole route, "
        "or auto: 32 on a map of 250,000 cells or more, else the whole route",
    )
    time_budget_s: Real = Field(
        default=10.0,
        gt=0.0,
        le=3600.0,
        description="wall-clock seconds one adapter call may take; when it runs out the "
        "adapter uses the best plan found so far, or reports that it has none; in (0, 3600]",
    )
    memory_limit_mb: Real = Field(
        default=4096.0,
        ge=16.0,
        le=65536.0,
        description="the most memory (MB) one planning model may take; a larger model is "
        "planned in a smaller region, or refused with a message naming this setting; "
        "in [16, 65536]",
    )


class MissionFile(_Strict):
    name: str = Field(min_length=1, max_length=200, description="1 to 200 characters")
    description: str = Field(default="", max_length=10_000, description="at most 10,000 characters")
    dynamics: Literal["grid", "continuous"] = Field(
        default="grid",
        description="grid: the thesis's cell-by-cell world; continuous: a 4-DOF vehicle in "
        "metres and seconds, the grid as the planner's map (docs/missions.md)",
    )
    seed: Int = Field(default=0, ge=0, le=2**32 - 1, description="an int in [0, 2**32 - 1]")
    max_steps: Steps = Field(
        default=600, description="the run stops after this many steps" + _STEPS_RANGE
    )
    world: World = Field(default_factory=World)
    vehicle: VehicleSpec = Field(default_factory=VehicleSpec)
    mission: PipelineMission | WhaleMission = Field(discriminator="type")
    currents: list[CurrentSpec] = Field(
        default_factory=list, max_length=MAX_ITEMS, description=f"at most {MAX_ITEMS:,}"
    )
    plan: Literal["auto"] | Annotated[list[PrimitiveSpec], Field(max_length=MAX_POINTS)] = Field(
        default="auto", description=f"'auto', or at most {MAX_POINTS:,} primitives"
    )
    events: list[Event] = Field(
        default_factory=list, max_length=MAX_ITEMS, description=f"at most {MAX_ITEMS:,}"
    )
    adapter: AdapterSpec = Field(default_factory=AdapterSpec)


# --------------------------------------------------------------------- messages
_SHOW = reprlib.Repr()
_SHOW.maxstring = _SHOW.maxother = _SHOW.maxlong = SHOW_CHARS
_SHOW.maxlist = _SHOW.maxtuple = _SHOW.maxdict = _SHOW.maxset = 6
_SHOW.maxlevel = 3
_SHOW.fillvalue = "…"


def _show(value: Any) -> str:
    """A value as a message quotes it: its repr, bounded (nesting, items, characters)."""
    return _cut(_SHOW.repr(value))


def _cut(text: str, limit: int = SHOW_CHARS) -> str:
    return text if len(text) <= limit else text[: limit - 1] + "…"


def _join(source: str, problems: list[str]) -> str:
    """One line per problem, each starting with the source; past SHOW_PROBLEMS, a count."""
    lines = [f"{source}: {p}" for p in problems[:SHOW_PROBLEMS]]
    if len(problems) > SHOW_PROBLEMS:
        lines.append(f"{source}: ... and {len(problems) - SHOW_PROBLEMS} more problems")
    return "\n".join(lines)


def _path(loc: tuple[Any, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + _cut(str(part), 60)
    return out or "(top level)"


def _format_validation(err: ValidationError, source: str) -> str:
    problems = []
    for e in _relevant(err.errors(include_url=False)):
        loc = e["loc"]
        last_is_key = e.get("type") == "extra_forbidden"  # an unknown key named like a tag
        loc = tuple(
            p
            for i, p in enumerate(loc)
            if not (p in _UNION_TAGS and not (last_is_key and i == len(loc) - 1))
        )
        value = e.get("input")
        shown = "" if isinstance(value, dict) else f" (got {_show(value)})"
        msg = _cut(_message(e), 300)
        problems.append(f"{_path(loc)}: {msg}{shown}")
    return _join(source, problems)


def _message(e: Any) -> str:
    ctx = e.get("ctx") or {}
    if e.get("type") == "union_tag_invalid":  # pydantic's message quotes the whole tag
        return (
            f"Input tag {_show(ctx.get('tag'))} found using {ctx.get('discriminator')} does "
            f"not match any of the expected tags: {ctx.get('expected_tags')}"
        )
    return str(e["msg"]).removeprefix("Value error, ")


def _relevant(errors: list[Any]) -> list[Any]:
    """Drop the errors of the branch of `plan` (a list or 'auto') the input did not take."""
    other = {
        True: "literal['auto']",  # the input is a list: the 'auto' branch is irrelevant
        False: "list[PrimitiveSpec]",
    }
    out = []
    for e in errors:
        loc = e["loc"]
        if loc == ("plan", "list[PrimitiveSpec]") and not isinstance(e.get("input"), list):
            msg = "must be 'auto' or a list of primitives"
            out.append({"loc": ("plan",), "msg": msg, "input": e.get("input")})
            continue
        if loc == ("plan", "literal['auto']") and not isinstance(e.get("input"), list):
            continue
        if len(loc) > 1 and loc[0] == "plan":
            is_list = loc[1] == "list[PrimitiveSpec]" or (
                loc[1] == "literal['auto']" and isinstance(e.get("input"), list)
            )
            if loc[1] == other[is_list]:
                continue
        out.append(e)
    return out


_UNION_TAGS = {
    "pipeline_tracking",
    "whale_tracking",
    "current_appears",
    "obstacle_appears",
    "camera_fails",
    "sonar_fails",
    "capability_fails",
    "battery_drops",
    "list[PrimitiveSpec]",
    "literal['auto']",
    "function-after[_ordered(), Box]",
}


def require_mapping(data: Any, source: str, what: str, error: type[AuvplanError]) -> None:
    """A YAML document must be a mapping of fields: raise `error` naming `what` (e.g.
    "mission file") when it is empty or a list or a single value."""
    if data is None:
        raise error(f"{source}: the {what} is empty")
    if not isinstance(data, dict):
        kind = "a list" if isinstance(data, list) else f"a single value ({_show(data)})"
        raise error(f"{source}: a {what} must be a mapping of fields, got {kind}")


def parse_mission(data: Any, source: str = "mission") -> MissionFile:
    """Validate a mission given as plain data (a dict from YAML). With ``world.units: m``
    every point is first mapped from metres to the map cell containing it
    (:func:`metres_to_cells`)."""
    require_mapping(data, source, "mission file", MissionError)
    data = metres_to_cells(data)
    try:
        mission = MissionFile.model_validate(data)
    except ValidationError as err:
        raise MissionError(_format_validation(err, source)) from None
    _check_geometry(mission, source)
    return mission


def _cell_of_metres(value: Any, size: float) -> Any:
    """A coordinate in metres as the index of the map cell containing it,
    floor(value / size + 1/2) (world/frames.py's rule: cell c covers [(c - 1/2) s, (c + 1/2) s));
    anything but a finite number is left for the schema to refuse."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        return value
    return math.floor(value / size + 0.5)


def _point_of_metres(value: Any, size: float) -> Any:
    if isinstance(value, list | tuple):
        return [_cell_of_metres(v, size) for v in value]
    return value


def _box_of_metres(box: Any, size: float) -> Any:
    if not isinstance(box, dict):
        return box
    out = dict(box)
    for key in ("lo", "hi"):
        if key in out:
            out[key] = _point_of_metres(out[key], size)
    return out


def metres_to_cells(data: Any) -> Any:
    """The file's data with every point in cells, for ``world.units: m`` (a copy; other
    files are returned as they are). The points mapped: world.start, world.obstacles'
    lo/hi, mission.pipeline, mission.whale.path, mission.area, currents' lo/hi, the events'
    on_enter, current and obstacle boxes, and the plan's x, y, z. world.size, the sensors'
    ranges and the whale's speed stay in cells; world.ocean takes metres itself."""
    world = data.get("world") if isinstance(data, dict) else None
    if not isinstance(world, dict) or world.get("units") != "m":
        return data
    size = world.get("cell_size_m", 5.0)
    if isinstance(size, bool) or not isinstance(size, int | float) or not 0 < size <= 1000:
        return data  # the schema names the bad cell size
    out = dict(data)
    w = dict(world)
    if "start" in w:
        w["start"] = _point_of_metres(w["start"], size)
    if isinstance(w.get("obstacles"), list):
        w["obstacles"] = [_box_of_metres(b, size) for b in w["obstacles"]]
    out["world"] = w
    mission = out.get("mission")
    if isinstance(mission, dict):
        m = dict(mission)
        if isinstance(m.get("pipeline"), list):
            m["pipeline"] = [_point_of_metres(p, size) for p in m["pipeline"]]
        if isinstance(m.get("whale"), dict) and isinstance(m["whale"].get("path"), list):
            m["whale"] = {
                **m["whale"],
                "path": [_point_of_metres(p, size) for p in m["whale"]["path"]],
            }
        if "area" in m:
            m["area"] = _box_of_metres(m["area"], size)
        out["mission"] = m
    if isinstance(out.get("currents"), list):
        out["currents"] = [_box_of_metres(c, size) for c in out["currents"]]
    if isinstance(out.get("events"), list):
        events = []
        for ev in out["events"]:
            if isinstance(ev, dict):
                ev = dict(ev)
                for key in ("on_enter", "current", "obstacle"):
                    if key in ev:
                        ev[key] = _box_of_metres(ev[key], size)
            events.append(ev)
        out["events"] = events
    if isinstance(out.get("plan"), list):
        plan = []
        for prim in out["plan"]:
            if isinstance(prim, dict):
                prim = {
                    k: (_cell_of_metres(v, size) if k in ("x", "y", "z") else v)
                    for k, v in prim.items()
                }
            plan.append(prim)
        out["plan"] = plan
    return out


# --------------------------------------------------------------------- reading YAML
class _Refused(yaml.MarkedYAMLError):
    """Valid YAML that a mission file may not hold; problem_mark says where."""

    def __init__(self, problem: str, mark: Any) -> None:
        super().__init__(problem=problem, problem_mark=mark)


_MERGE = "tag:yaml.org,2002:merge"
_SafeLoader: Any = yaml.SafeLoader
if yaml.__with_libyaml__:  # libyaml's scanner and parser, PyYAML's composer: 7x faster
    from yaml._yaml import CParser

    class _SafeLoader(  # type: ignore[no-redef]
        yaml.composer.Composer,
        CParser,
        yaml.constructor.SafeConstructor,
        yaml.resolver.Resolver,
    ):
        def __init__(self, stream: str) -> None:
            CParser.__init__(self, stream)
            yaml.composer.Composer.__init__(self)
            yaml.constructor.SafeConstructor.__init__(self)
            yaml.resolver.Resolver.__init__(self)


class _MissionLoader(_SafeLoader):
    """YAML's safe loader, bounded: nesting at most MAX_DEPTH deep, at most MAX_VALUES
    values (an alias counts as all it stands for, so an alias bomb is refused before it
    grows), no alias inside its own anchor, keys that are names and given once, no tags
    but YAML's own, no integer beyond MAX_INT_CHARS characters, no scalar Python cannot
    read (a date like 2024-02-30). Each refusal is a YAML error with the line."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0
        self._values = 0
        self._sizes: dict[yaml.Node, tuple[int, int]] = {}  # collection -> (values, height)

    def compose_node(self, parent: Any, index: Any) -> Any:
        mark = self.peek_event().start_mark
        node: Any
        if self.check_event(yaml.AliasEvent):
            node = super().compose_node(parent, index)
            self._expand(node, mark)
            return node
        self._depth += 1
        if self._depth > MAX_DEPTH:
            raise _Refused(f"the file nests deeper than {MAX_DEPTH} levels", mark)
        node = super().compose_node(parent, index)
        self._depth -= 1
        self._count(1, mark)
        if not isinstance(node, yaml.ScalarNode):
            self._sizes[node] = self._measure(node)
        return node

    def _measure(self, node: Any) -> tuple[int, int]:
        if isinstance(node, yaml.MappingNode):
            children = [n for pair in node.value for n in pair]
        else:
            children = node.value
        sizes = [self._sizes.get(c, (1, 1)) for c in children]
        return 1 + sum(s[0] for s in sizes), 1 + max((s[1] for s in sizes), default=0)

    def _expand(self, node: Any, mark: Any) -> None:
        if isinstance(node, yaml.ScalarNode):
            values, height = 1, 1
        elif node in self._sizes:
            values, height = self._sizes[node]
        else:
            raise _Refused("the alias refers to the anchor it is inside of", mark)
        if self._depth + height > MAX_DEPTH:
            raise _Refused(f"the alias nests the file deeper than {MAX_DEPTH} levels", mark)
        self._count(values, mark, alias=True)

    def _count(self, n: int, mark: Any, alias: bool = False) -> None:
        self._values += n
        if self._values > MAX_VALUES:
            what = "aliases expand the file to" if alias else "the file holds"
            raise _Refused(f"{what} more than {MAX_VALUES:,} values", mark)

    def construct_object(self, node: Any, deep: bool = False) -> Any:
        try:
            return super().construct_object(node, deep=deep)
        except yaml.YAMLError:
            raise
        except (ValueError, TypeError, KeyError, AttributeError, OverflowError):
            raise _Refused(
                f"cannot read {_show(node.value)} as {_tag(node.tag)}", node.start_mark
            ) from None

    def construct_mapping(self, node: Any, deep: bool = False) -> dict[Any, Any]:
        seen: set[str] = set()
        for key_node, _ in node.value:
            if key_node.tag != _MERGE:
                key = self._key(key_node, deep)
                if key in seen:
                    raise _Refused(f"key {_show(key)} is given twice", key_node.start_mark)
                seen.add(key)
        self.flatten_mapping(node)  # merge keys (<<) first, then the keys of what they merged
        for key_node, _ in node.value:
            self._key(key_node, deep)
        return super().construct_mapping(node, deep=deep)

    def _key(self, key_node: Any, deep: bool) -> str:
        if not isinstance(key_node, yaml.ScalarNode):
            raise _Refused("a key must be a name, not a list or a mapping", key_node.start_mark)
        key = self.construct_object(key_node, deep=deep)
        if not isinstance(key, str):
            raise _Refused(
                f"key {_show(key_node.value)} reads as {type(key).__name__} {_show(key)}, not "
                "as a name; quote it",
                key_node.start_mark,
            )
        return key


def _tag(tag: str) -> str:
    return _cut(tag.replace("tag:yaml.org,2002:", "!!"), 60)


def _refuse_tag(loader: yaml.SafeLoader, node: Any) -> Any:
    raise _Refused(
        f"the tag {_tag(node.tag)} is not allowed: a mission file holds plain data "
        "(mappings, lists, strings, numbers, booleans)",
        node.start_mark,
    )


def _construct_int(loader: yaml.SafeLoader, node: Any) -> Any:
    if len(node.value) > MAX_INT_CHARS:
        raise _Refused(
            f"an integer of {len(node.value):,} characters (at most {MAX_INT_CHARS})",
            node.start_mark,
        )
    return loader.construct_yaml_int(node)


_MissionLoader.add_constructor(None, _refuse_tag)
_MissionLoader.add_constructor("tag:yaml.org,2002:int", _construct_int)


def _read_text(p: Path) -> str:
    """The file's text: at most MAX_FILE_BYTES bytes of UTF-8."""
    try:
        with p.open("rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise MissionError(f"{p}: cannot read mission file ({exc.strerror or exc})") from None
    if len(raw) > MAX_FILE_BYTES:
        raise MissionError(
            f"{p}: the file is larger than {MAX_FILE_BYTES:,} bytes (1 MiB), the most a "
            "mission file may be"
        )
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        column = exc.start - raw.rfind(b"\n", 0, exc.start)
        raise MissionError(
            f"{p}: line {line}, column {column}: the file is not UTF-8 text (byte "
            f"0x{raw[exc.start]:02x} cannot be decoded)"
        ) from None


def _yaml_message(exc: yaml.YAMLError, text: str) -> str:
    if isinstance(exc, yaml.reader.ReaderError):
        line = text.count("\n", 0, exc.position) + 1
        column = exc.position - text.rfind("\n", 0, exc.position)
        return (
            f"invalid YAML at line {line}, column {column}: unacceptable character "
            f"#x{exc.character:04x} ({exc.reason})"
        )
    mark = getattr(exc, "problem_mark", None)
    where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else ""
    problem = _cut(str(getattr(exc, "problem", None) or exc), 300)
    if isinstance(exc, _Refused):
        return f"{where}: {problem}"
    return f"invalid YAML{' at ' + where if where else ''}: {problem}"


def load_mission_file(path: str | Path) -> MissionFile:
    """Read and validate a YAML mission file."""
    p = Path(path)
    text = _read_text(p)
    try:
        data = yaml.load(text, Loader=_MissionLoader)
    except yaml.YAMLError as exc:
        raise MissionError(f"{p}: {_yaml_message(exc, text)}") from None
    return parse_mission(data, str(p))


# --------------------------------------------------------------------- cross-field checks
def _check_geometry(m: MissionFile, source: str) -> None:
    """Cross-field checks pydantic cannot express per field: points inside the world, etc."""
    size = m.world.size
    problems: list[str] = []

    def inside(point: Point, where: str) -> None:
        if not all(0 <= point[i] < size[i] for i in range(3)):
            problems.append(
                f"{where}: point {list(point)} is outside the world of size {list(size)}"
            )

    if any(s < 2 or s > 500 for s in size):
        problems.append(f"world.size: each side must be in [2, 500] (got {list(size)})")
    inside(m.world.start, "world.start")
    for i, ob in enumerate(m.world.obstacles):
        inside(ob.lo, f"world.obstacles[{i}].lo")
        inside(ob.hi, f"world.obstacles[{i}].hi")
    _check_obstacles(m, problems)
    if isinstance(m.mission, PipelineMission):
        _check_pipeline(m.mission, inside, problems)
    else:
        _check_whale(m, inside, problems)
    for i, cur in enumerate(m.currents):
        inside(cur.lo, f"currents[{i}].lo")
        inside(cur.hi, f"currents[{i}].hi")
    for i, ev in enumerate(m.events):
        _check_event(ev, i, m, inside, problems)
    if isinstance(m.plan, list):
        cells = _pipeline_cells(m.mission) if isinstance(m.mission, PipelineMission) else 0
        for i, prim in enumerate(m.plan):
            _check_primitive(prim, f"plan[{i}]", m, cells, problems)
    if problems:
        raise MissionError(_join(source, problems))


def _check_obstacles(m: MissionFile, problems: list[str]) -> None:
    """All obstacles together block at most MAX_OBSTACLE_CELLS cells (the world model lists
    each); no key point (the start, a pipeline waypoint) lies inside a charted obstacle."""
    charted = sum(ob.volume for ob in m.world.obstacles)
    appearing = sum(ev.blocked_cells() for ev in m.events)
    if charted > MAX_OBSTACLE_CELLS:
        problems.append(
            f"world.obstacles: they cover {charted:,} cells; at most {MAX_OBSTACLE_CELLS:,}"
        )
    elif charted + appearing > MAX_OBSTACLE_CELLS:
        problems.append(
            f"events: the obstacles that appear cover {appearing:,} cells, with the charted "
            f"ones {charted + appearing:,}; at most {MAX_OBSTACLE_CELLS:,}"
        )
    if not m.world.obstacles:
        return
    import numpy as np  # here, so that importing the schema stays light

    named = [("world.start", m.world.start), *_key_points(m)]
    points = np.array([p for _, p in named])
    first = np.full(len(named), -1)
    for i in range(len(m.world.obstacles) - 1, -1, -1):  # the first obstacle wins
        ob = m.world.obstacles[i]
        first[np.all((points >= ob.lo) & (points <= ob.hi), axis=1)] = i
    for (name, point), i in zip(named, first.tolist(), strict=True):
        if i >= 0:
            problems.append(f"{name}: point {list(point)} lies inside world.obstacles[{i}]")


def _check_pipeline(mission: PipelineMission, inside: Any, problems: list[str]) -> None:
    pts = mission.pipeline
    for i, p in enumerate(pts):
        inside(p, f"mission.pipeline[{i}]")
    for i in range(1, len(pts)):
        changed = sum(pts[i][a] != pts[i - 1][a] for a in range(3))
        if changed != 1:
            problems.append(
                f"mission.pipeline[{i}]: leg {list(pts[i - 1])} -> {list(pts[i])} must change "
                "exactly one coordinate (pipeline legs are axis-aligned)"
            )
    cells = _pipeline_cells(mission)
    if cells > MAX_PATH_CELLS:
        problems.append(f"mission.pipeline: {cells:,} cells long; at most {MAX_PATH_CELLS:,}")


def _pipeline_cells(mission: PipelineMission) -> int:
    """The pipeline's length in cells (its last cell index)."""
    pts = mission.pipeline
    return sum(max(abs(b[a] - c[a]) for a in range(3)) for c, b in itertools.pairwise(pts))


def _check_whale(m: MissionFile, inside: Any, problems: list[str]) -> None:
    assert isinstance(m.mission, WhaleMission)
    whale = m.mission.whale
    for i, p in enumerate(whale.path):
        inside(p, f"mission.whale.path[{i}]")
    inside(m.mission.area.lo, "mission.area.lo")
    inside(m.mission.area.hi, "mission.area.hi")
    if m.vehicle.sensors.camera is None:
        problems.append("vehicle.sensors.camera: whale tracking needs a camera (got null)")
    legs = list(itertools.pairwise(whale.path))
    if whale.loop:
        legs.append((whale.path[-1], whale.path[0]))
    cells = sum(sum(abs(b[a] - c[a]) for a in range(3)) for c, b in legs)
    if cells > MAX_PATH_CELLS:
        problems.append(
            f"mission.whale.path: {cells:,} cells long (with the way back when it loops); "
            f"at most {MAX_PATH_CELLS:,}"
        )


def _check_event(ev: Any, i: int, m: MissionFile, inside: Any, problems: list[str]) -> None:
    """The trigger's checks, then the kind's own (its module in mission/events/)."""
    where = f"events[{i}]"
    if ev.on_enter is not None:
        inside(ev.on_enter.lo, f"{where}.on_enter.lo")
        inside(ev.on_enter.hi, f"{where}.on_enter.hi")
    if ev.at_step is not None and ev.at_step >= m.max_steps:
        problems.append(f"{where}.at_step: {ev.at_step} is not before max_steps ({m.max_steps})")
    ev.check(where, m, inside, problems)


BASE_CAPABILITIES = ("thrusters", "camera", "imaging_sonar", "pressure_sensor", "imu")


def capabilities(m: MissionFile) -> set[str]:
    """Every capability name the mission's vehicle has."""
    return set(BASE_CAPABILITIES) | set(m.vehicle.extra_capabilities)


def _key_points(m: MissionFile) -> list[tuple[str, Point]]:
    if isinstance(m.mission, PipelineMission):
        return [(f"mission.pipeline[{i}]", p) for i, p in enumerate(m.mission.pipeline)]
    return []


_PRIMITIVE_PARAMS = tuple(n for n in PrimitiveSpec.model_fields if n not in ("primitive", "sensor"))


def _check_primitive(
    prim: PrimitiveSpec, where: str, m: MissionFile, cells: int, problems: list[str]
) -> None:
    size = m.world.size
    kind = PRIMITIVES[prim.primitive]
    for name in kind.required:
        if getattr(prim, name) is None:
            problems.append(f"{where}: {prim.primitive} needs the parameter '{name}'")
    takes = [n for n in kind.param_names() if n in _PRIMITIVE_PARAMS]
    for name in _PRIMITIVE_PARAMS:
        if getattr(prim, name) is not None and name not in takes:
            problems.append(
                f"{where}.{name}: {prim.primitive} takes no parameter '{name}' "
                f"(it takes {', '.join(takes) or 'no parameters'})"
            )
    for axis, name in enumerate("xyz"):
        v = getattr(prim, name)
        if v is not None and not 0 <= v < size[axis]:
            problems.append(f"{where}.{name}: {v} is outside the world (size {size[axis]})")
    pipeline = isinstance(m.mission, PipelineMission)
    if kind.missions and m.mission.type not in kind.missions:
        problems.append(f"{where}: {prim.primitive} does not belong in a {m.mission.type} mission")
    if prim.to_index is not None and pipeline and not 0 <= prim.to_index <= cells:
        problems.append(
            f"{where}.to_index: {prim.to_index} is not a pipeline cell index in [0, {cells}]"
        )
