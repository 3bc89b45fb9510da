"""The run log: everything a mission run produced, in plain data.

Reports, the CLI's JSON and the tests read this object, never the simulator's insides.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Literal

from auvplan.adapter.record import ReplanRecord

__all__ = ["EventRecord", "ReplanRecord", "RunLog", "SceneInfo", "StepRecord"]

Outcome = Literal["completed", "aborted", "failed"]
Cell = tuple[int, int, int]


@dataclass
class StepRecord:
    """One simulation step: what the vehicle did and where it ended up."""

    step: int
    primitive: str
    action: str
    cell: Cell
    heading: str
    battery_wh: float
    energy_wh: float
    pushed: bool = False
    whale_cell: Cell | None = None
    whale_perceived: bool = False


@dataclass
class EventRecord:
    """A scripted fault or a perception that changed the world model."""

    step: int
    kind: str
    detail: str


@dataclass
class SceneInfo:
    """Static geometry for figures: grid size, pipeline, regions, start point."""

    size: Cell
    start: Cell
    pipeline: list[Cell] = field(default_factory=list)
    currents: list[dict[str, Any]] = field(default_factory=list)
    obstacles: list[Cell] = field(default_factory=list)
    area: tuple[Cell, Cell] | None = None


@dataclass
class RunLog:
    """The complete record of one mission run."""

    scenario: str
    mission_type: str
    seed: int
    replanner: bool
    outcome: Outcome = "failed"
    reason: str = ""
    steps: int = 0
    energy_used_wh: float = 0.0
    battery_start_wh: float = 0.0
    trajectory: list[Cell] = field(default_factory=list)
    step_records: list[StepRecord] = field(default_factory=list)
    replans: list[ReplanRecord] = field(default_factory=list)
    events: list[EventRecord] = field(default_factory=list)
    plan: list[str] = field(default_factory=list)
    final_plan: list[str] = field(default_factory=list)
    scene: SceneInfo | None = None
    whale: dict[str, Any] | None = None
    pipeline: dict[str, Any] | None = None

    def world_size(self) -> Cell:
        """The world's size, or the trajectory's extent when the log has no scene."""
        if self.scene is not None:
            return self.scene.size
        pts = list(self.trajectory) or [(0, 0, 0)]
        return (
            max(p[0] for p in pts) + 1,
            max(p[1] for p in pts) + 1,
            max(p[2] for p in pts) + 1,
        )

    def cell_at(self, step: int) -> Cell | None:
        """Where the vehicle was at the start of `step`."""
        if not self.trajectory:
            return None
        return self.trajectory[max(0, min(step, len(self.trajectory) - 1))]

    def emergency_step(self) -> int | None:
        """The step the emergency surface began, if there was one."""
        for r in self.step_records:
            if r.primitive.startswith("emergencySurface"):
                return r.step
        return None

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of `auvplan run --json`."""
        out: dict[str, Any] = {
            "scenario": self.scenario,
            "mission_type": self.mission_type,
            "seed": self.seed,
            "replanner": self.replanner,
            "outcome": self.outcome,
            "reason": self.reason,
            "steps": self.steps,
            "energy_used": round(self.energy_used_wh, 6),
            "energy_unit": "Wh",
            "battery_start": round(self.battery_start_wh, 6),
            "replans": [asdict(r) for r in self.replans],
            "trajectory": [list(c) for c in self.trajectory],
            "events": [asdict(e) for e in self.events],
            "plan": list(self.plan),
            "final_plan": list(self.final_plan),
            "step_records": [asdict(s) for s in self.step_records],
            "scene": asdict(self.scene) if self.scene else None,
        }
        if self.whale is not None:
            out.update(self.whale)
        if self.pipeline is not None:
            out["pipeline"] = self.pipeline
        return out
