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
    """One simulation step: what the vehicle did and where it ended up.

    Facts, not text: `pushed` is the displacement a sea current added after the move (a
    unit vector, None when there was none), `contact` is True when the move ran into an
    obstacle and was refused, `phase` is the mission progress after the step (pipeline:
    0 approach, j + 1 leg j, n_legs + 1 done; None for other missions). The heading before
    the step is the previous record's (the scene's start heading for the first), so every
    move can be replayed from the log alone.
    """

    step: int
    primitive: str
    action: str
    cell: Cell
    heading: str
    battery_wh: float
    energy_wh: float
    pushed: Cell | None = None
    whale_cell: Cell | None = None
    whale_perceived: bool = False
    contact: bool = False
    phase: int | None = None


@dataclass
class EventRecord:
    """A scripted fault, a perception that changed the world model, or a change of the
    vehicle's capabilities. `detail` is the sentence for people; `data` holds the same
    facts as fields (see docs/reports.md: an appeared obstacle's box, a current's spec, the
    capability that failed, a battery level, the cells the sonar detected)."""

    step: int
    kind: str
    detail: str
    data: dict[str, Any] = field(default_factory=dict)


@dataclass
class SceneInfo:
    """The geometry of the run: grid size, start pose, pipeline, regions.

    `currents` are dicts {lo, hi, direction (unit vector), strength, name, step}, with
    `step` None for a current there from the start and the step it appeared otherwise;
    `obstacle_boxes` are {lo, hi, step, except}, the cells of the inclusive box lo..hi
    blocked from `step` on (None: charted), but for the cells in `except` (where the
    vehicle stood when it appeared). `obstacles` lists the blocked cells for figures.
    """

    size: Cell
    start: Cell
    pipeline: list[Cell] = field(default_factory=list)
    currents: list[dict[str, Any]] = field(default_factory=list)
    obstacles: list[Cell] = field(default_factory=list)
    area: tuple[Cell, Cell] | None = None
    start_heading: str = "E"
    obstacle_boxes: list[dict[str, Any]] = field(default_factory=list)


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
    max_steps: int = 0
    surfaced: bool = False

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
            "max_steps": self.max_steps,
            "surfaced": self.surfaced,
        }
        if self.whale is not None:
            out.update(self.whale)
        if self.pipeline is not None:
            out["pipeline"] = self.pipeline
        return out
