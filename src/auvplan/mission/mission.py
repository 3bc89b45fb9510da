"""A validated mission: the mission file turned into domain objects.

`Mission` is immutable; every run builds fresh ground truth, world model and vehicle state
from it (`new_truth`, `new_world_model`, `new_vehicle`), so runs never leak into each other.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from auvplan.mission.primitives import Plan, primitive_from_spec
from auvplan.mission.schema import (
    BeliefTrackerSpec,
    CurrentSpec,
    MissionError,
    MissionFile,
    PipelineMission,
    WhaleMission,
    load_mission_file,
)
from auvplan.vehicle import DEFAULT_CAPABILITIES, EnergyModel, VehicleState
from auvplan.world.frames import MapFrame
from auvplan.world.grid import Cell, Grid, heading_index
from auvplan.world.model import WorldModel
from auvplan.world.objects import DIRECTIONS, Current, Obstacle, Pipeline, Whale
from auvplan.world.perception import Camera, ImagingSonar
from auvplan.world.truth import WorldTruth
from auvplan.world.whale_belief import WhaleBelief, WhaleMotionModel


def current_from_spec(spec: CurrentSpec) -> Current:
    return Current(spec.lo, spec.hi, DIRECTIONS[spec.direction], spec.strength, spec.name)


@dataclass(frozen=True)
class Mission:
    spec: MissionFile
    source: str

    # ------------------------------------------------------------------ basics
    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def kind(self) -> str:
        return self.spec.mission.type

    @property
    def grid(self) -> Grid:
        return Grid(*self.spec.world.size)

    @property
    def frame(self) -> MapFrame:
        """The map: the grid's cells of side ``world.cell_size_m`` on the local frame."""
        return MapFrame(self.spec.world.cell_size_m, self.spec.world.size)

    def with_dynamics(self, dynamics: str | None) -> Mission:
        """The same mission run with `dynamics` ("grid" or "continuous"; None: as the file
        says), e.g. for ``auvplan run --dynamics``."""
        if dynamics is None or dynamics == self.spec.dynamics:
            return self
        if dynamics not in ("grid", "continuous"):
            raise MissionError(f"dynamics: must be grid or continuous (got {dynamics!r})")
        return Mission(self.spec.model_copy(update={"dynamics": dynamics}), self.source)

    @property
    def energy(self) -> EnergyModel:
        e = self.spec.vehicle.energy
        return EnergyModel(e.thruster_power_w, e.hotel_power_w, e.step_seconds)

    @property
    def pipeline(self) -> Pipeline | None:
        m = self.spec.mission
        return Pipeline(tuple(m.pipeline)) if isinstance(m, PipelineMission) else None

    @property
    def whale(self) -> Whale | None:
        m = self.spec.mission
        if not isinstance(m, WhaleMission):
            return None
        w = m.whale
        return Whale(tuple(w.path), w.speed, w.loop, w.start_step)

    @property
    def area(self) -> tuple[Cell, Cell] | None:
        """The whale mission's area (lo, hi), inclusive; None for other missions."""
        m = self.spec.mission
        return (m.area.lo, m.area.hi) if isinstance(m, WhaleMission) else None

    @property
    def camera(self) -> Camera | None:
        c = self.spec.vehicle.sensors.camera
        if c is None:
            return None
        return Camera(c.range, c.fov_deg, c.detection_prob)

    @property
    def sonar(self) -> ImagingSonar | None:
        s = self.spec.vehicle.sensors.imaging_sonar
        return None if s is None else ImagingSonar(s.range)

    @property
    def charted_obstacles(self) -> list[Obstacle]:
        return [Obstacle(b.lo, b.hi, "charted") for b in self.spec.world.obstacles]

    # ------------------------------------------------------------------ fresh run state
    def new_truth(self) -> WorldTruth:
        return WorldTruth(
            self.grid,
            pipeline=self.pipeline,
            currents=[current_from_spec(c) for c in self.spec.currents],
            obstacles=list(self.charted_obstacles),
            whale=self.whale,
        )

    def new_world_model(self, seed: int | None = None) -> WorldModel:
        """The vehicle's belief at the start: the grid, the charted pipeline and the charted
        obstacles (filled box by box into the model's occupancy grid); for a whale mission
        with `tracker: belief`, an empty particle filter seeded from `seed` (default: the
        mission's seed)."""
        spread = self.spec.adapter.current_spread
        model = WorldModel(self.grid, pipeline=self.pipeline, current_spread=spread)
        for ob in self.charted_obstacles:
            model.blocked.add_box(ob.lo, ob.hi)
        m = self.spec.mission
        if isinstance(m, WhaleMission) and m.tracker == "belief":
            model.whale_belief = self.new_whale_belief(seed)
        return model

    def new_whale_belief(self, seed: int | None = None) -> WhaleBelief:
        """An empty whale belief with the mission's `belief` settings (the defaults for a
        pipeline mission), bounded by the world, seeded from `seed` (or the mission's)."""
        m = self.spec.mission
        b = m.belief if isinstance(m, WhaleMission) else BeliefTrackerSpec()
        return WhaleBelief(
            b.particles,
            (self.spec.seed if seed is None else seed) + 104_729,
            WhaleMotionModel(
                b.turn_prob,
                b.velocity_noise,
                1.0,
                b.miss_trust,
                b.turn_deg,
                b.memory,
                b.corner_share,
            ),
            bounds=self.spec.world.size,
        )

    def new_vehicle(self) -> VehicleState:
        v = self.spec.vehicle
        caps = dict.fromkeys(DEFAULT_CAPABILITIES, True)
        caps["camera"] = v.sensors.camera is not None
        caps["imaging_sonar"] = v.sensors.imaging_sonar is not None
        caps.update(dict.fromkeys(v.extra_capabilities, True))
        return VehicleState(
            cell=self.spec.world.start,
            heading=heading_index(self.spec.world.start_heading),
            battery_wh=v.battery_wh,
            capacity_wh=v.battery_wh,
            capabilities=caps,
        )

    @property
    def reserve_wh(self) -> float:
        return self.spec.vehicle.reserve_fraction * self.spec.vehicle.battery_wh

    def operator_plan(self) -> Plan | None:
        """The plan written in the mission file, or None when it says `auto`."""
        if self.spec.plan == "auto":
            return None
        return Plan([primitive_from_spec(p) for p in self.spec.plan], source="operator")


# ------------------------------------------------------------------ bundled scenarios
def _scenario_dir() -> Path:
    return Path(str(resources.files("auvplan") / "scenarios"))


def bundled_scenarios() -> dict[str, Path]:
    """The thesis experiments shipped with auvplan, by name."""
    return {p.stem: p for p in sorted(_scenario_dir().glob("*.yaml"), key=lambda p: p.stem)}


def _exists(path: Path) -> bool:
    try:
        return path.exists()
    except (OSError, ValueError):  # a name too long for a path, a NUL byte in it
        return False


def load_mission(name_or_path: str | Path) -> Mission:
    """Load a bundled scenario by name, or a mission file by path."""
    text = str(name_or_path)
    scenarios = bundled_scenarios()
    if text in scenarios:
        path = scenarios[text]
    else:
        path = Path(text)
        if not _exists(path):
            names = ", ".join(scenarios)
            raise MissionError(
                f"'{text}' is neither a bundled scenario ({names}) nor an existing file"
            )
    return Mission(load_mission_file(path), str(path))
