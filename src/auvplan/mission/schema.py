"""The mission file schema (YAML), validated with pydantic.

Every model forbids unknown keys. `load_mission` turns any problem (a YAML syntax error, an
unknown key, a wrong type, a point outside the world, an impossible combination) into one
:class:`MissionError` whose message names the field path and the value. The reference is
docs/missions.md; `auvplan schema` prints the JSON Schema generated from these models.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    Strict,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from auvplan.errors import AuvplanError

Coordinate = Annotated[int, Strict()]  # no booleans, no strings
Point = tuple[Coordinate, Coordinate, Coordinate]
Heading = Literal["N", "E", "S", "W"]
Direction = Literal["+x", "-x", "+y", "-y", "up", "down"]
Probability = Annotated[float, Field(ge=0.0, le=1.0)]
Positive = Annotated[float, Field(gt=0.0)]


class MissionError(AuvplanError):
    """A mission file is invalid; the message names the field path and the value."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Box(_Strict):
    """An inclusive box of cells, lo..hi on each axis."""

    lo: Point
    hi: Point

    @model_validator(mode="after")
    def _ordered(self) -> Box:
        for axis in range(3):
            if self.lo[axis] > self.hi[axis]:
                raise ValueError(f"lo {list(self.lo)} must not exceed hi {list(self.hi)}")
        return self


class World(_Strict):
    size: Point = (30, 30, 30)
    start: Point = (2, 2, 0)
    start_heading: Heading = "E"
    obstacles: list[Box] = Field(default_factory=list, description="charted obstacles, known")


class CameraSpec(_Strict):
    range: Positive = 6.0
    fov_deg: Annotated[float, Field(gt=0.0, le=360.0)] = 120.0
    detection_prob: Probability = 1.0


class SonarSpec(_Strict):
    range: Annotated[int, Field(ge=1, le=50)] = 4


class Sensors(_Strict):
    camera: CameraSpec | None = Field(default_factory=CameraSpec)
    imaging_sonar: SonarSpec | None = Field(default_factory=SonarSpec)


class EnergySpec(_Strict):
    thruster_power_w: Positive = 1000.0
    hotel_power_w: Annotated[float, Field(ge=0.0)] = 200.0
    step_seconds: Positive = 10.0


class VehicleSpec(_Strict):
    battery_wh: Positive = 1500.0
    reserve_fraction: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.1
    energy: EnergySpec = Field(default_factory=EnergySpec)
    sensors: Sensors = Field(default_factory=Sensors)
    extra_capabilities: list[str] = Field(default_factory=list)


class PipelineRewards(_Strict):
    """Thesis 5.2 values; see docs/missions.md for how they enter the MDP."""

    entrance: float = 10.0
    tracking: float = 1.0
    drift_1: float = 0.5
    drift_2: float = 0.25
    lost: float = -2.0
    completion: float = 100.0
    energy_per_wh: Annotated[float, Field(ge=0.0)] = 0.03


class SonarRewards(_Strict):
    """What tracking with the imaging sonar earns per cell: a coarser image, lower value."""

    tracking: float = 0.5
    drift_1: float = 0.4
    drift_2: float = 0.25
    drift_3: float = 0.1


class PipelineMission(_Strict):
    type: Literal["pipeline_tracking"]
    pipeline: list[Point] = Field(min_length=2)
    rewards: PipelineRewards = Field(default_factory=PipelineRewards)
    sonar_rewards: SonarRewards = Field(default_factory=SonarRewards)


class WhaleSpec(_Strict):
    path: list[Point] = Field(min_length=2)
    speed: Annotated[float, Field(gt=0.0, le=1.0)] = 0.5
    loop: bool = True
    start_step: Annotated[int, Field(ge=0)] = 0


class WhaleRewards(_Strict):
    standoff: float = 1.0
    too_close: float = -2.0
    collision: float = -20.0
    far: float = -0.5
    out_of_view: float = -0.5
    energy_per_wh: Annotated[float, Field(ge=0.0)] = 0.03


class WhaleMission(_Strict):
    type: Literal["whale_tracking"]
    whale: WhaleSpec
    area: Box
    window: Annotated[int, Field(ge=3, le=12)] = 6
    standoff: tuple[int, int] = (2, 3)
    track_timeout: Annotated[int, Field(ge=1)] = 8
    wait_timeout: Annotated[int, Field(ge=1)] = 80
    min_tracking_steps: Annotated[int, Field(ge=1)] = 30
    follow_steps: Annotated[int, Field(ge=1)] = 120
    rewards: WhaleRewards = Field(default_factory=WhaleRewards)

    @field_validator("standoff")
    @classmethod
    def _standoff(cls, band: tuple[int, int], info: ValidationInfo) -> tuple[int, int]:
        window = info.data.get("window", 6)
        lo, hi = band
        if not 1 <= lo <= hi < window:
            raise ValueError(f"the band must satisfy 1 <= min <= max < window ({window})")
        return band


class CurrentSpec(Box):
    direction: Direction
    strength: Probability
    name: str = "current"


class _EventBase(_Strict):
    at_step: Annotated[int, Field(ge=0)] | None = None
    on_enter: Box | None = None

    @model_validator(mode="after")
    def _trigger(self) -> _EventBase:
        if (self.at_step is None) == (self.on_enter is None):
            raise ValueError("an event needs exactly one trigger: at_step or on_enter")
        return self


class CurrentAppears(_EventBase):
    kind: Literal["current_appears"]
    current: CurrentSpec


class ObstacleAppears(_EventBase):
    kind: Literal["obstacle_appears"]
    obstacle: Box


class SensorFails(_EventBase):
    kind: Literal["camera_fails", "sonar_fails", "capability_fails"]
    capability: str | None = None


class BatteryDrops(_EventBase):
    kind: Literal["battery_drops"]
    to_wh: Annotated[float, Field(ge=0.0)]


Event = Annotated[
    CurrentAppears | ObstacleAppears | SensorFails | BatteryDrops, Field(discriminator="kind")
]


class PrimitiveSpec(_Strict):
    """One primitive of an operator-written plan (see docs/missions.md for each one)."""

    primitive: Literal[
        "initializeVehicle",
        "heading",
        "depth",
        "goto",
        "trackPipeline",
        "waitForTarget",
        "followTarget",
        "hover",
        "surface",
        "emergencySurface",
        "stopVehicle",
        "alarm",
    ]
    x: int | None = None
    y: int | None = None
    z: int | None = None
    heading: Heading | None = None
    to_index: int | None = None
    sensor: Literal["camera", "imaging_sonar"] | None = None
    steps: Annotated[int, Field(ge=1)] | None = None


Algorithm = Literal[
    "value_iteration",
    "gauss_seidel",
    "policy_iteration",
    "prioritized_sweeping",
    "q_learning",
    "dyna_q",
]


class AdapterSpec(_Strict):
    algorithm: Algorithm = "value_iteration"
    gamma: Annotated[float, Field(gt=0.0, lt=1.0)] = 0.98
    epsilon: Positive = 1e-3
    max_iter: Annotated[int, Field(ge=1)] = 10_000
    learning_steps: Annotated[int, Field(ge=1)] = 2_000_000
    planning_steps: Annotated[int, Field(ge=1)] = 10
    max_plan_steps: Annotated[int, Field(ge=1)] = 400
    replan: bool = True
    patience: Annotated[int, Field(ge=1)] = 6
    current_spread: Annotated[int, Field(ge=0, le=10)] = 3
    planning_margin: Annotated[int, Field(ge=1)] | None = 6
    time_budget_s: Annotated[float, Field(gt=0.0, le=3600.0)] = Field(
        10.0,
        description="wall-clock seconds one adapter call may take; when it runs out the "
        "adapter uses the best plan found so far, or reports that it has none",
    )
    memory_limit_mb: Annotated[float, Field(ge=16.0, le=65536.0)] = Field(
        4096.0,
        description="the most memory (MB) one planning model may take; a larger model is "
        "planned in a smaller region, or refused with a message naming this setting",
    )


class MissionFile(_Strict):
    name: str
    description: str = ""
    seed: Annotated[int, Field(ge=0)] = 0
    max_steps: Annotated[int, Field(ge=1)] = 600
    world: World = Field(default_factory=World)
    vehicle: VehicleSpec = Field(default_factory=VehicleSpec)
    mission: PipelineMission | WhaleMission = Field(discriminator="type")
    currents: list[CurrentSpec] = Field(default_factory=list)
    plan: Literal["auto"] | list[PrimitiveSpec] = "auto"
    events: list[Event] = Field(default_factory=list)
    adapter: AdapterSpec = Field(default_factory=AdapterSpec)


# --------------------------------------------------------------------- loading
def _path(loc: tuple[Any, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


def _format_validation(err: ValidationError, source: str) -> str:
    lines = []
    for e in _relevant(err.errors()):
        loc = e["loc"]
        last_is_key = e.get("type") == "extra_forbidden"  # an unknown key named like a tag
        loc = tuple(
            p
            for i, p in enumerate(loc)
            if not (p in _UNION_TAGS and not (last_is_key and i == len(loc) - 1))
        )
        value = e.get("input")
        shown = "" if isinstance(value, dict) else f" (got {value!r})"
        msg = e["msg"].removeprefix("Value error, ")
        lines.append(f"{source}: {_path(loc)}: {msg}{shown}")
    return "\n".join(lines)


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


def parse_mission(data: Any, source: str = "mission") -> MissionFile:
    """Validate a mission given as plain data (a dict from YAML)."""
    if data is None:
        raise MissionError(f"{source}: the mission file is empty")
    if not isinstance(data, dict):
        kind = "a list" if isinstance(data, list) else f"a single value ({data!r})"
        raise MissionError(f"{source}: a mission file must be a mapping of fields, got {kind}")
    try:
        mission = MissionFile.model_validate(data)
    except ValidationError as err:
        raise MissionError(_format_validation(err, source)) from None
    _check_geometry(mission, source)
    return mission


class _UniqueKeyLoader(yaml.SafeLoader):
    """YAML's safe loader, refusing a key given twice in one mapping."""

    def construct_mapping(self, node: Any, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key {key!r} is given twice", key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def load_mission_file(path: str | Path) -> MissionFile:
    """Read and validate a YAML mission file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise MissionError(f"{p}: cannot read mission file ({exc.strerror})") from None
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise MissionError(f"{p}: invalid YAML{where}: {getattr(exc, 'problem', exc)}") from None
    return parse_mission(data, str(p))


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
        for name, point in [("world.start", m.world.start), *_key_points(m)]:
            if all(ob.lo[a] <= point[a] <= ob.hi[a] for a in range(3)):
                problems.append(f"{name}: point {list(point)} lies inside world.obstacles[{i}]")
    if isinstance(m.mission, PipelineMission):
        _check_pipeline(m.mission, inside, problems)
    else:
        for i, p in enumerate(m.mission.whale.path):
            inside(p, f"mission.whale.path[{i}]")
        inside(m.mission.area.lo, "mission.area.lo")
        inside(m.mission.area.hi, "mission.area.hi")
        if m.vehicle.sensors.camera is None:
            problems.append("vehicle.sensors.camera: whale tracking needs a camera (got null)")
    for i, cur in enumerate(m.currents):
        inside(cur.lo, f"currents[{i}].lo")
        inside(cur.hi, f"currents[{i}].hi")
    for i, ev in enumerate(m.events):
        _check_event(ev, i, m, inside, problems)
    if isinstance(m.plan, list):
        for i, prim in enumerate(m.plan):
            _check_primitive(prim, f"plan[{i}]", m, problems)
    if problems:
        raise MissionError("\n".join(f"{source}: {p}" for p in problems))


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


def _check_event(ev: Any, i: int, m: MissionFile, inside: Any, problems: list[str]) -> None:
    where = f"events[{i}]"
    if ev.on_enter is not None:
        inside(ev.on_enter.lo, f"{where}.on_enter.lo")
        inside(ev.on_enter.hi, f"{where}.on_enter.hi")
    if ev.at_step is not None and ev.at_step >= m.max_steps:
        problems.append(f"{where}.at_step: {ev.at_step} is not before max_steps ({m.max_steps})")
    if isinstance(ev, CurrentAppears):
        inside(ev.current.lo, f"{where}.current.lo")
        inside(ev.current.hi, f"{where}.current.hi")
    elif isinstance(ev, ObstacleAppears):
        inside(ev.obstacle.lo, f"{where}.obstacle.lo")
        inside(ev.obstacle.hi, f"{where}.obstacle.hi")
    elif isinstance(ev, SensorFails):
        if ev.kind == "capability_fails" and not ev.capability:
            problems.append(f"{where}.capability: capability_fails needs the capability's name")
        elif ev.kind == "capability_fails" and ev.capability not in capabilities(m):
            problems.append(
                f"{where}.capability: the vehicle has no capability {ev.capability!r} "
                f"(it has: {', '.join(sorted(capabilities(m)))})"
            )
        if ev.kind == "camera_fails" and m.vehicle.sensors.camera is None:
            problems.append(f"{where}: camera_fails, but vehicle.sensors.camera is not fitted")
        if ev.kind == "sonar_fails" and m.vehicle.sensors.imaging_sonar is None:
            problems.append(
                f"{where}: sonar_fails, but vehicle.sensors.imaging_sonar is not fitted"
            )
    elif isinstance(ev, BatteryDrops) and ev.to_wh > m.vehicle.battery_wh:
        problems.append(
            f"{where}.to_wh: {ev.to_wh} exceeds the battery capacity {m.vehicle.battery_wh}"
        )


_PRIMITIVE_NEEDS = {
    "goto": ("x", "y"),
    "depth": ("z",),
    "heading": ("heading",),
    "hover": ("steps",),
}
_PIPELINE_ONLY = ("trackPipeline",)
_WHALE_ONLY = ("waitForTarget", "followTarget")
BASE_CAPABILITIES = ("thrusters", "camera", "imaging_sonar", "pressure_sensor", "imu")


def capabilities(m: MissionFile) -> set[str]:
    """Every capability name the mission's vehicle has."""
    return set(BASE_CAPABILITIES) | set(m.vehicle.extra_capabilities)


def _key_points(m: MissionFile) -> list[tuple[str, Point]]:
    if isinstance(m.mission, PipelineMission):
        return [(f"mission.pipeline[{i}]", p) for i, p in enumerate(m.mission.pipeline)]
    return []


def _check_primitive(prim: PrimitiveSpec, where: str, m: MissionFile, problems: list[str]) -> None:
    size = m.world.size
    for name in _PRIMITIVE_NEEDS.get(prim.primitive, ()):
        if getattr(prim, name) is None:
            problems.append(f"{where}: {prim.primitive} needs the parameter '{name}'")
    for axis, name in enumerate("xyz"):
        v = getattr(prim, name)
        if v is not None and not 0 <= v < size[axis]:
            problems.append(f"{where}.{name}: {v} is outside the world (size {size[axis]})")
    pipeline = isinstance(m.mission, PipelineMission)
    if (prim.primitive in _PIPELINE_ONLY and not pipeline) or (
        prim.primitive in _WHALE_ONLY and pipeline
    ):
        problems.append(f"{where}: {prim.primitive} does not belong in a {m.mission.type} mission")
    if prim.to_index is not None and isinstance(m.mission, PipelineMission):
        n = sum(
            max(abs(b[a] - c[a]) for a in range(3))
            for c, b in zip(m.mission.pipeline, m.mission.pipeline[1:], strict=False)
        )
        if not 0 <= prim.to_index <= n:
            problems.append(
                f"{where}.to_index: {prim.to_index} is not a pipeline cell index in [0, {n}]"
            )
