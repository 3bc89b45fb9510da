"""The run log: everything a mission run produced, in plain data.

Reports, the CLI's JSON and the tests read this object, never the simulator's insides.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any, Literal, TypeVar

from auvplan.adapter.record import ReplanRecord
from auvplan.errors import AuvplanError

__all__ = ["EventRecord", "ReplanRecord", "RunLog", "SceneInfo", "StepRecord"]

Outcome = Literal["completed", "aborted", "failed"]
Cell = tuple[int, int, int]
_T = TypeVar("_T")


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

    `currents` are dicts {lo, hi, direction (unit vector), strength, name, step}, and
    `speed_mps` where the mission file gives the flow's speed, with `step` None for a
    current there from the start and the step it appeared otherwise;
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
    """The complete record of one mission run.

    `adapter_calls` lists every call of the mission adapter in order, each with its `kind`:
    "initial" for the call that made the first plan (pipeline: the initial plan; whale: the
    first follow policy), "replan" for every later one. `replans` are the latter only.

    `dynamics` is "grid" or "continuous". A continuous run also has `duration_s` (the
    simulated time, s) and `samples`, the trajectory in metres: one object a second
    {t, x, y, z, yaw, u, v, w, r} (s, m, rad, m/s, rad/s; the local frame, world/frames.py),
    and, from the continuous stepper, `xte` (the cross-track error from the step's planned
    leg, m) and `power_w` (each thruster's electrical power, W); `camera` the camera's
    view in metres, {range_m, fov_deg} (None: no camera fitted).
    Its JSON writes `samples` as "trajectory" and the cells as "cell_trajectory"; a grid
    log's JSON is as it always was (no dynamics, duration_s, cell_trajectory or camera
    keys).
    """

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
    adapter_calls: list[ReplanRecord] = field(default_factory=list)
    events: list[EventRecord] = field(default_factory=list)
    plan: list[str] = field(default_factory=list)
    final_plan: list[str] = field(default_factory=list)
    scene: SceneInfo | None = None
    whale: dict[str, Any] | None = None
    pipeline: dict[str, Any] | None = None
    max_steps: int = 0
    surfaced: bool = False
    dynamics: str = "grid"
    duration_s: float = 0.0
    samples: list[dict[str, Any]] = field(default_factory=list)
    camera: dict[str, float] | None = None

    @property
    def replans(self) -> list[ReplanRecord]:
        """The adapter calls after the initial plan (kind "replan")."""
        return [r for r in self.adapter_calls if r.kind == "replan"]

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
            "adapter_calls": [asdict(r) for r in self.adapter_calls],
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
        if self.dynamics == "continuous":
            out["dynamics"] = "continuous"
            out["duration_s"] = round(self.duration_s, 6)
            out["cell_trajectory"] = out["trajectory"]
            out["trajectory"] = [dict(p) for p in self.samples]
            if self.camera is not None:
                out["camera"] = dict(self.camera)
        if self.whale is not None:
            out.update(self.whale)
        if self.pipeline is not None:
            out["pipeline"] = self.pipeline
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RunLog:
        """The run log of a `to_dict()` object (a saved `auvplan run --json`): the exact
        inverse, ``RunLog.from_dict(log.to_dict()).to_dict() == log.to_dict()``. The keys
        that `to_dict` merges in from the whale summary come back into `whale`. A missing
        or malformed field raises AuvplanError naming it."""
        if not isinstance(data, Mapping):
            raise AuvplanError(f"run log: expected a JSON object, got {type(data).__name__}")
        unknown = {k: v for k, v in data.items() if k not in _RUNLOG_KEYS}
        unit = data.get("energy_unit", "Wh")
        if unit != "Wh":
            raise AuvplanError(f"run log: field 'energy_unit': expected 'Wh' (got {unit!r})")
        dynamics = data.get("dynamics", "grid")
        if dynamics not in ("grid", "continuous"):
            raise AuvplanError(
                f"run log: field 'dynamics': expected grid or continuous (got {dynamics!r:.60})"
            )
        continuous = dynamics == "continuous"
        cells_key = "cell_trajectory" if continuous else "trajectory"
        return cls(
            scenario=_field(data, "scenario", str),
            mission_type=_field(data, "mission_type", str),
            seed=_field(data, "seed", int),
            replanner=_field(data, "replanner", bool),
            outcome=_field(data, "outcome", _outcome),
            reason=_field(data, "reason", str),
            steps=_field(data, "steps", int),
            energy_used_wh=_field(data, "energy_used", float),
            battery_start_wh=_field(data, "battery_start", float),
            trajectory=_field(data, cells_key, lambda v: [_cell(c) for c in v]),
            step_records=_field(data, "step_records", lambda v: [_step_record(r) for r in v]),
            adapter_calls=_adapter_calls(data),
            events=_field(data, "events", lambda v: [_record(EventRecord, e) for e in v]),
            plan=_field(data, "plan", lambda v: [str(p) for p in v]),
            final_plan=_field(data, "final_plan", lambda v: [str(p) for p in v]),
            scene=_field(data, "scene", lambda v: None if v is None else _scene(v)),
            whale=unknown or None,
            pipeline=_field(data, "pipeline", lambda v: v, default=None),
            max_steps=_field(data, "max_steps", int),
            surfaced=_field(data, "surfaced", bool),
            dynamics=dynamics,
            duration_s=_field(data, "duration_s", float) if continuous else 0.0,
            samples=_field(data, "trajectory", _samples) if continuous else [],
            camera=_field(data, "camera", _camera, default=None) if continuous else None,
        )


_RUNLOG_KEYS = frozenset(
    (
        "scenario mission_type seed replanner outcome reason steps energy_used energy_unit "
        "battery_start adapter_calls replans trajectory events plan final_plan step_records scene "
        "max_steps surfaced pipeline dynamics duration_s cell_trajectory camera"
    ).split()
)
_MISSING = object()


def _field(
    data: Mapping[str, Any], key: str, convert: Callable[[Any], _T], default: Any = _MISSING
) -> _T:
    """data[key] through `convert`; a missing or malformed value names the field."""
    if key not in data:
        if default is not _MISSING:
            return default
        raise AuvplanError(f"run log: field '{key}' is missing")
    value = data[key]
    if convert in (int, float, str, bool) and not _is(value, convert):
        name = getattr(convert, "__name__", "")
        raise AuvplanError(f"run log: field '{key}': expected {name} (got {value!r:.60})")
    try:
        return convert(value)
    except AuvplanError as exc:
        raise AuvplanError(f"run log: field '{key}': {exc}") from None
    except (TypeError, ValueError, KeyError, IndexError, AttributeError) as exc:
        raise AuvplanError(f"run log: field '{key}': malformed ({exc})") from None


def _adapter_calls(data: Mapping[str, Any]) -> list[ReplanRecord]:
    """`adapter_calls`, each kind "initial" or "replan"; `replans` must be the latter. A log
    written before `adapter_calls` existed lists every call in `replans`, the initial plan
    as the call whose cause is "initial plan"."""
    records = _field(data, "replans", lambda v: [_record(ReplanRecord, r) for r in v])
    if "adapter_calls" not in data:
        return [
            replace(r, kind="initial" if r.cause == "initial plan" else "replan") for r in records
        ]
    calls = _field(data, "adapter_calls", lambda v: [_record(ReplanRecord, r) for r in v])
    bad = [r.kind for r in calls if r.kind not in ("initial", "replan")]
    if bad:
        raise AuvplanError(
            f"run log: field 'adapter_calls': kind must be initial or replan (got {bad[0]!r:.60})"
        )
    if records != [r for r in calls if r.kind == "replan"]:
        raise AuvplanError(
            "run log: field 'replans': must be the adapter_calls of kind replan, in order"
        )
    return calls


SAMPLE_KEYS = ("t", "x", "y", "z", "yaw", "u", "v", "w", "r")
#: Keys a sample may have besides SAMPLE_KEYS: a number and a list of numbers.
OPTIONAL_SAMPLE_KEYS = ("xte", "power_w")


def _samples(value: Any) -> list[dict[str, Any]]:
    """A continuous log's trajectory: objects with SAMPLE_KEYS, numbers, and maybe `xte`
    (a number) and `power_w` (a list of numbers)."""
    out = []
    for p in value:
        if (
            not isinstance(p, Mapping)
            or not set(SAMPLE_KEYS) <= set(p)
            or not set(p) <= set(SAMPLE_KEYS + OPTIONAL_SAMPLE_KEYS)
        ):
            raise AuvplanError(
                f"expected a sample with keys {list(SAMPLE_KEYS)}, and maybe "
                f"{list(OPTIONAL_SAMPLE_KEYS)} (got {p!r:.60})"
            )
        power = p.get("power_w", [])
        if (
            not all(_is(p[k], float) for k in SAMPLE_KEYS)
            or not _is(p.get("xte", 0.0), float)
            or not isinstance(power, list)
            or not all(_is(v, float) for v in power)
        ):
            raise AuvplanError(f"sample values must be numbers (got {p!r:.60})")
        sample: dict[str, Any] = {k: p[k] for k in SAMPLE_KEYS}
        if "xte" in p:
            sample["xte"] = p["xte"]
        if "power_w" in p:
            sample["power_w"] = list(power)
        out.append(sample)
    return out


def _camera(value: Any) -> dict[str, float] | None:
    """A continuous log's camera: {range_m, fov_deg}, numbers, or null."""
    if value is None:
        return None
    if not isinstance(value, Mapping) or set(value) != {"range_m", "fov_deg"}:
        raise AuvplanError(f"expected {{range_m, fov_deg}} (got {value!r:.60})")
    if not all(_is(v, float) for v in value.values()):
        raise AuvplanError(f"range_m and fov_deg must be numbers (got {value!r:.60})")
    return {"range_m": float(value["range_m"]), "fov_deg": float(value["fov_deg"])}


def _is(value: Any, kind: type) -> bool:
    if kind is bool:
        return isinstance(value, bool)
    if kind is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if kind is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    return isinstance(value, kind)


def _outcome(value: Any) -> Outcome:
    if value not in ("completed", "aborted", "failed"):
        raise AuvplanError(f"expected completed, aborted or failed (got {value!r:.60})")
    return value


def _cell(value: Any) -> Cell:
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise AuvplanError(f"expected a cell [x, y, z] (got {value!r:.60})")
    x, y, z = (int(v) for v in value)
    return (x, y, z)


def _maybe_cell(value: Any) -> Cell | None:
    return None if value is None else _cell(value)


def _record(kind: Any, value: Any) -> Any:
    if not isinstance(value, Mapping):
        raise AuvplanError(f"expected an object (got {value!r:.60})")
    names = {f.name for f in fields(kind)}
    extra = sorted(set(value) - names)
    if extra:
        raise AuvplanError(f"unknown keys {extra}")
    return kind(**value)


def _step_record(value: Any) -> StepRecord:
    r: StepRecord = _record(StepRecord, value)
    r.cell = _cell(r.cell)
    r.pushed = _maybe_cell(r.pushed)
    r.whale_cell = _maybe_cell(r.whale_cell)
    return r


def _scene(value: Any) -> SceneInfo:
    s: SceneInfo = _record(SceneInfo, value)
    s.size = _cell(s.size)
    s.start = _cell(s.start)
    s.pipeline = [_cell(c) for c in s.pipeline]
    s.obstacles = [_cell(c) for c in s.obstacles]
    if s.area is not None:
        lo, hi = s.area
        s.area = (_cell(lo), _cell(hi))
    s.currents = [dict(c) for c in s.currents]
    s.obstacle_boxes = [dict(b) for b in s.obstacle_boxes]
    return s
