"""JSON payloads of the ROS mission adapter node, in pure Python (no ROS needed).

The node (auvplan.ros.node) speaks std_msgs/String with JSON on every topic but the pose.
This module turns those strings into checked Python objects and back, so that the rules are
testable without ROS and a client can build valid messages with the same code:

- inputs: :func:`parse_perception` (~perception), :func:`parse_fault` (~faults) and
  :func:`pose_to_state` (~pose, ~odom, once the ROS message is unpacked into numbers);
- outputs: :class:`PlanMessage` (~plan), :func:`primitive_detail` (~next_primitive and each
  entry of a plan's primitives_detail) and :class:`StatusMessage` (~status).

Every malformed input raises :class:`MessageError` with a message that names the field and
the offending value; the node logs it with rospy.logwarn and ignores the message. The
reference for every topic, with examples, is docs/ros.md.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

from auvplan.errors import AuvplanError
from auvplan.mission.primitives import Plan, Primitive
from auvplan.world.grid import ACTION_NAMES, HEADING_NAMES, Cell, Grid

PERCEPTION_TYPES = ("obstacle", "drift", "whale")
UNIT_DIRECTIONS: tuple[Cell, ...] = (
    (1, 0, 0),
    (-1, 0, 0),
    (0, 1, 0),
    (0, -1, 0),
    (0, 0, 1),
    (0, 0, -1),
)
MAX_CELLS = 100_000  # one obstacle message; far more than a 30 x 30 x 30 world needs


class MessageError(AuvplanError):
    """A message on one of the node's input topics that cannot be used, and why."""


# ---------------------------------------------------------------------- inputs
@dataclass(frozen=True)
class ObstaclePerception:
    """Cells the vehicle's sonar (or any other sensor) found blocked."""

    cells: tuple[Cell, ...]
    type: str = field(default="obstacle", init=False)


@dataclass(frozen=True)
class DriftPerception:
    """The outcome of one step: it started in `origin` and ended in `cell`; `direction` is
    the push felt (a unit axis vector), or None when the vehicle arrived where it meant to."""

    origin: Cell
    cell: Cell
    direction: Cell | None
    type: str = field(default="drift", init=False)


@dataclass(frozen=True)
class WhalePerception:
    """The whale seen at `cell` at mission step `step` (None: the node's current step)."""

    cell: Cell
    step: int | None = None
    type: str = field(default="whale", init=False)


Perception = ObstaclePerception | DriftPerception | WhalePerception


@dataclass(frozen=True)
class FaultUpdate:
    """A change of the vehicle's health: capabilities that now work (True) or failed
    (False), and/or the battery's charge."""

    capabilities: tuple[tuple[str, bool], ...] = ()
    battery_wh: float | None = None


def _load_object(text: str, topic: str) -> dict[str, Any]:
    if not isinstance(text, str):
        raise MessageError(f"{topic}: expected a JSON string, got {type(text).__name__}")
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise MessageError(f"{topic}: not JSON ({exc}): {_clip(text)!r}") from None
    if not isinstance(data, dict):
        raise MessageError(
            f"{topic}: expected a JSON object, got {_json_type(data)}: {_clip(text)!r}"
        )
    return data


def _clip(text: str, n: int = 80) -> str:
    return text if len(text) <= n else text[: n - 3] + "..."


def _json_type(value: object) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int | float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "an array"
    return "an object"


def _require(data: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in data:
        raise MessageError(f"{where}: missing field '{key}'")
    return data[key]


def parse_cell(value: Any, grid: Grid | None, where: str) -> Cell:
    """An [x, y, z] array of integers, inside `grid` when one is given."""
    if (
        not isinstance(value, list | tuple)
        or len(value) != 3
        or not all(isinstance(v, int) and not isinstance(v, bool) for v in value)
    ):
        raise MessageError(f"{where}: expected a cell [x, y, z] of 3 integers, got {value!r}")
    cell = (int(value[0]), int(value[1]), int(value[2]))
    if grid is not None and not grid.contains(cell):
        raise MessageError(
            f"{where}: cell {list(cell)} is outside the world "
            f"(x 0..{grid.nx - 1}, y 0..{grid.ny - 1}, z 0..{grid.nz - 1})"
        )
    return cell


def parse_perception(text: str, grid: Grid | None = None) -> Perception:
    """The JSON of one ~perception message, checked (cells inside `grid` if given)."""
    data = _load_object(text, "perception")
    kind = _require(data, "type", "perception")
    if kind not in PERCEPTION_TYPES:
        raise MessageError(
            f"perception: unknown type {kind!r} (expected one of {', '.join(PERCEPTION_TYPES)})"
        )
    where = f"perception {kind}"
    if kind == "obstacle":
        cells = _require(data, "cells", where)
        if not isinstance(cells, list) or not cells:
            raise MessageError(
                f"{where}: 'cells' must be a non-empty array of [x, y, z], got {cells!r}"
            )
        if len(cells) > MAX_CELLS:
            raise MessageError(f"{where}: {len(cells)} cells, more than {MAX_CELLS}")
        parsed = tuple(parse_cell(c, grid, f"{where}: cells[{i}]") for i, c in enumerate(cells))
        return ObstaclePerception(tuple(dict.fromkeys(parsed)))
    if kind == "drift":
        origin = parse_cell(_require(data, "origin", where), grid, f"{where}: origin")
        cell = parse_cell(_require(data, "cell", where), grid, f"{where}: cell")
        raw = _require(data, "direction", where)
        direction = None if raw is None else parse_cell(raw, None, f"{where}: direction")
        if direction is not None and direction not in UNIT_DIRECTIONS:
            raise MessageError(
                f"{where}: direction {list(direction)} is not a unit axis vector "
                "([1,0,0], [-1,0,0], [0,1,0], [0,-1,0], [0,0,1], [0,0,-1]) or null"
            )
        return DriftPerception(origin, cell, direction)
    cell = parse_cell(_require(data, "cell", where), grid, f"{where}: cell")
    step = data.get("step")
    if step is not None and (not isinstance(step, int) or isinstance(step, bool) or step < 0):
        raise MessageError(f"{where}: 'step' must be an integer >= 0, got {step!r}")
    return WhalePerception(cell, step)


def perception_to_json(p: Perception) -> str:
    """The ~perception JSON of a perception (parse_perception's inverse)."""
    if isinstance(p, ObstaclePerception):
        return json.dumps({"type": "obstacle", "cells": [list(c) for c in p.cells]})
    if isinstance(p, DriftPerception):
        return json.dumps(
            {
                "type": "drift",
                "origin": list(p.origin),
                "cell": list(p.cell),
                "direction": None if p.direction is None else list(p.direction),
            }
        )
    out: dict[str, Any] = {"type": "whale", "cell": list(p.cell)}
    if p.step is not None:
        out["step"] = p.step
    return json.dumps(out)


def parse_fault(text: str, known: Iterable[str] | None = None) -> FaultUpdate:
    """The JSON of one ~faults message: {"capability": NAME, "ok": BOOL} and/or
    {"battery_wh": NUMBER}; capability names are checked against `known` if given."""
    data = _load_object(text, "faults")
    caps: tuple[tuple[str, bool], ...] = ()
    if "capability" in data or "ok" in data:
        name = _require(data, "capability", "faults")
        ok = _require(data, "ok", "faults")
        if not isinstance(name, str) or not name:
            raise MessageError(f"faults: 'capability' must be a non-empty string, got {name!r}")
        if not isinstance(ok, bool):
            raise MessageError(f"faults: 'ok' must be true or false, got {ok!r}")
        names = sorted(known) if known is not None else None
        if names is not None and name not in names:
            raise MessageError(
                f"faults: unknown capability {name!r} (the vehicle has {', '.join(names)})"
            )
        caps = ((name, ok),)
    battery: float | None = None
    if "battery_wh" in data:
        b = data["battery_wh"]
        if not isinstance(b, int | float) or isinstance(b, bool) or not math.isfinite(b) or b < 0:
            raise MessageError(f"faults: 'battery_wh' must be a number >= 0, got {b!r}")
        battery = float(b)
    if not caps and battery is None:
        raise MessageError(
            'faults: expected {"capability": NAME, "ok": BOOL} and/or '
            f'{{"battery_wh": NUMBER}}, got {_clip(text)!r}'
        )
    return FaultUpdate(caps, battery)


def fault_to_json(f: FaultUpdate) -> str:
    """The ~faults JSON of an update (parse_fault's inverse); one capability at most."""
    if len(f.capabilities) > 1:
        raise ValueError("a ~faults message carries one capability; send one message each")
    out: dict[str, Any] = {}
    for name, ok in f.capabilities:
        out["capability"], out["ok"] = name, ok
    if f.battery_wh is not None:
        out["battery_wh"] = f.battery_wh
    return json.dumps(out)


# ---------------------------------------------------------------------- pose
def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw (rotation about +z, radians, counter-clockwise from +x) of a quaternion."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def heading_from_yaw(yaw: float) -> int:
    """The nearest compass heading index (N=0, E=1, S=2, W=3) of a yaw (REP 103: 0 faces +x,
    east; pi/2 faces +y, north)."""
    quarter = round(yaw / (math.pi / 2)) % 4  # 0: +x, 1: +y, 2: -x, 3: -y
    return (1 - quarter) % 4


def yaw_of_heading(heading: int) -> float:
    """The yaw a compass heading index faces (heading_from_yaw's inverse)."""
    return ((1 - heading) % 4) * math.pi / 2


def pose_to_state(
    position: Sequence[float],
    orientation: Sequence[float],
    grid: Grid | None,
    frame_id: str = "",
    expected_frame: str = "",
    where: str = "pose",
) -> tuple[Cell, int]:
    """(cell, heading) of a pose: position (x, y, z) in grid cells, z the depth cell, rounded
    to the nearest cell; orientation a quaternion (x, y, z, w), its yaw to the nearest compass
    heading. A frame other than `expected_frame` (an empty frame is accepted) is an error."""
    if frame_id and expected_frame and frame_id != expected_frame:
        raise MessageError(
            f"{where}: frame_id {frame_id!r} is not the node's frame {expected_frame!r}"
        )
    if len(position) != 3 or not all(math.isfinite(float(v)) for v in position):
        raise MessageError(f"{where}: position must be 3 finite numbers, got {list(position)}")
    if len(orientation) != 4 or not all(math.isfinite(float(v)) for v in orientation):
        raise MessageError(
            f"{where}: orientation must be 4 finite numbers, got {list(orientation)}"
        )
    if math.fsum(float(v) ** 2 for v in orientation) < 1e-12:
        raise MessageError(f"{where}: orientation is the zero quaternion (no heading)")
    cell = (round(float(position[0])), round(float(position[1])), round(float(position[2])))
    if grid is not None and not grid.contains(cell):
        raise MessageError(
            f"{where}: position {[float(v) for v in position]} is cell {list(cell)}, outside "
            f"the world (x 0..{grid.nx - 1}, y 0..{grid.ny - 1}, z 0..{grid.nz - 1})"
        )
    x, y, z, w = (float(v) for v in orientation)
    return cell, heading_from_yaw(yaw_from_quaternion(x, y, z, w))


# ---------------------------------------------------------------------- outputs
def _jsonable(value: Any) -> Any:
    if isinstance(value, tuple | list):
        return [_jsonable(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if hasattr(value, "item") and callable(value.item):  # numpy scalars
        return value.item()
    return value


def primitive_detail(prim: Primitive) -> dict[str, Any]:
    """One primitive as JSON-ready data: its name, text, parameters, sensor, the
    capabilities it needs and, for a primitive the adapter expanded, its planned steps
    (simple action, the cell and heading it should reach)."""
    steps = prim.steps or []
    return {
        "name": prim.name,
        "text": prim.describe(),
        "params": _jsonable(prim.params),
        "sensor": prim.sensor,
        "needs": list(prim.needs),
        "closed_loop": prim.closed_loop,
        "steps": [
            {
                "action": ACTION_NAMES[s.action],
                "cell": list(s.cell),
                "heading": HEADING_NAMES[s.heading],
            }
            for s in steps
        ],
    }


EMERGENCY_PRIMITIVE = Primitive("emergencySurface")


@dataclass
class PlanMessage:
    """The ~plan payload: one plan the node published, or the emergency surface it orders
    when no plan is feasible (feasible false, primitives ["emergencySurface()"], reason)."""

    seq: int
    cause: str
    step: int
    primitives: list[str]
    primitives_detail: list[dict[str, Any]]
    feasible: bool
    reason: str = ""
    seconds: float = 0.0
    n_states: int = 0
    algorithm: str = ""
    iterations: int = 0
    sensor: str | None = None
    source: str = "adapter"
    phase: int = 0
    latency_s: float = 0.0
    within_budget: bool = True
    mission: str = ""
    frame_id: str = ""

    def to_json(self) -> str:
        return json.dumps(asdict(self), separators=(",", ":"))

    @classmethod
    def from_json(cls, text: str) -> PlanMessage:
        """A ~plan message read back (checks the fields a client relies on)."""
        data = _load_object(text, "plan")
        names = set(cls.__dataclass_fields__)
        unknown = sorted(set(data) - names)
        if unknown:
            raise MessageError(f"plan: unknown field(s) {', '.join(unknown)}")
        for key, kind in (
            ("seq", int),
            ("cause", str),
            ("step", int),
            ("primitives", list),
            ("primitives_detail", list),
            ("feasible", bool),
        ):
            v = _require(data, key, "plan")
            if not isinstance(v, kind) or (kind is int and isinstance(v, bool)):
                raise MessageError(f"plan: '{key}' must be {kind.__name__}, got {v!r}")
        if not all(isinstance(p, str) for p in data["primitives"]):
            raise MessageError("plan: 'primitives' must be an array of strings")
        return cls(**data)

    @property
    def first(self) -> dict[str, Any] | None:
        return self.primitives_detail[0] if self.primitives_detail else None

    def summary(self) -> str:
        """One line for logs and the ~replan service's answer."""
        head = f"plan {self.seq} ({self.cause})"
        if not self.feasible:
            return f"{head}: emergencySurface(): {self.reason}"
        return f"{head}: {' -> '.join(self.primitives)}"


def plan_message(
    plan: Plan,
    seq: int,
    cause: str,
    step: int,
    *,
    feasible: bool = True,
    reason: str = "",
    record: Any = None,
    sensor: str | None = None,
    **extra: Any,
) -> PlanMessage:
    """The PlanMessage of a plan; `record` is the adapter's ReplanRecord, if it made one."""
    return PlanMessage(
        seq=seq,
        cause=cause,
        step=step,
        primitives=plan.describe(),
        primitives_detail=[primitive_detail(p) for p in plan.primitives],
        feasible=feasible,
        reason=reason,
        seconds=round(float(record.seconds), 6) if record is not None else 0.0,
        n_states=int(record.n_states) if record is not None else 0,
        algorithm=str(record.algorithm) if record is not None else "",
        iterations=int(record.iterations) if record is not None else 0,
        sensor=sensor,
        source=plan.source,
        **extra,
    )


def emergency_message(
    seq: int, cause: str, step: int, reason: str, record: Any = None, **extra: Any
) -> PlanMessage:
    """The plan published when no plan is feasible: emergencySurface() and why."""
    return plan_message(
        Plan([EMERGENCY_PRIMITIVE], source="executive"),
        seq,
        cause,
        step,
        feasible=False,
        reason=reason,
        record=record,
        **extra,
    )


def next_primitive_message(plan: PlanMessage) -> dict[str, Any]:
    """The ~next_primitive payload: the plan's first primitive with its plan's seq."""
    first = plan.first or primitive_detail(EMERGENCY_PRIMITIVE)
    return {"seq": plan.seq, "feasible": plan.feasible, **first}


@dataclass
class StatusMessage:
    """The ~status payload.

    mode: "starting" (before the initial plan), "planning" (a replan is running), "ready"
    (a feasible plan is current), "done" (the pipeline is inspected: surface), "emergency"
    (no feasible plan: emergency surface; it stays so until the node restarts).
    """

    mission: str
    mode: str
    phase: int
    n_phases: int
    step: int
    cell: list[int]
    heading: str
    battery_wh: float
    failed_capabilities: list[str]
    emergency: bool
    plan_seq: int
    last_replan: dict[str, Any] | None
    world_model_version: int
    latency_budget_s: float
    frame_id: str

    def to_json(self) -> str:
        return json.dumps(asdict(self), separators=(",", ":"))

    @classmethod
    def from_json(cls, text: str) -> StatusMessage:
        data = _load_object(text, "status")
        missing = sorted(set(cls.__dataclass_fields__) - set(data))
        if missing:
            raise MessageError(f"status: missing field(s) {', '.join(missing)}")
        return cls(**{k: data[k] for k in cls.__dataclass_fields__})
