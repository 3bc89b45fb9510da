"""JSON payloads of the ROS mission adapter node, in pure Python (no ROS needed).

The node (auvplan.ros.node) speaks std_msgs/String with JSON on every topic but the pose.
This module turns those strings into checked Python objects and back, so that the rules are
testable without ROS and a client can build valid messages with the same code:

- inputs: :func:`parse_perception` (~perception), :func:`parse_fault` (~faults) and
  :func:`pose_to_state` (~pose, ~odom, once the ROS message is unpacked into numbers);
- outputs: :class:`PlanMessage` (~plan), :func:`primitive_detail` (~next_primitive and each
  entry of a plan's primitives_detail) and :class:`StatusMessage` (~status).

Every malformed input raises :class:`MessageError` with a message that names the field and
the offending value (shown shortened: a hostile value never makes a long warning); the node
counts it, logs it with a rate-limited rospy.logwarn and ignores the message. The reference
for every topic, with examples, is docs/ros.md.

The schema of each input topic, checked before anything is applied (a message is used whole
or not at all):

- every JSON topic: a string of at most MAX_TEXT_CHARS characters, valid UTF-8 (rospy puts
  U+FFFD where the bytes were not), JSON (nesting bounded by Python's recursion limit, integers
  by its 4300 digits), one object; fields the schema does not name are ignored;
- ~perception: `type` one of PERCEPTION_TYPES. In the ``grid`` frame cells are 3 integers
  inside the grid, an obstacle has 1..MAX_CELLS `cells`, a drift's `direction` is a unit
  axis vector or null; in a metric frame (config.PoseFrame) points are 3 finite metres on
  the map, each taken as the map cell that contains it (an obstacle's `points`, a drift's
  `origin` and `position`, a whale's `position`), and a drift carries `current_mps`, the
  water velocity felt over the step (3 finite numbers of at most MAX_CURRENT_MPS), which
  becomes the push felt and its strength by the continuous simulator's rule
  (sim/continuous.py ``felt_push``). A drift ends within 2 cells of its origin (one move
  and one push; in metres, plus the cells the current felt carries the vehicle in a step),
  and a whale's `step` is an integer in 0..MAX_STEP;
- ~faults: `capability` one of the vehicle's, `ok` a boolean, `battery_wh` a finite number in
  0..the battery's capacity, `speed_factor` a finite number in 0..1;
- ~pose, ~odom: finite numbers, the cell inside the grid, a non-zero quaternion, the node's
  frame (or none), and a stamp not far ahead of the node's clock (:func:`check_stamp`).
"""

from __future__ import annotations

import json
import math
import reprlib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

from auvplan.errors import AuvplanError
from auvplan.mission.primitives import Plan, Primitive, make_primitive
from auvplan.ros.config import PoseFrame
from auvplan.world.frames import FrameError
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
MAX_TEXT_CHARS = 2_000_000  # one JSON message (100,000 cells written with spaces: 1.4 MB)
MAX_STEP = 10_000_000  # a whale sighting's step (115 days at one step a second)
MAX_FUTURE_S = 10.0  # how far a pose's stamp may be ahead of the node's clock
MAX_DRIFT_CELLS = 2  # a drift's end from its origin: one move and one push (Manhattan)
MAX_CURRENT_MPS = 20.0  # a drift's felt current, per axis (ten times a strong tidal race)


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
    the push felt (a unit axis vector), or None when the vehicle arrived where it meant to;
    `strength` how much of a push per step it is (WorldModel.feel_current's amount: 1 on
    the grid; from a metric drift's current, min(1, |c_a| · Δt / s))."""

    origin: Cell
    cell: Cell
    direction: Cell | None
    strength: float = 1.0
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
    (False), the battery's charge, and/or the speed factor f (VehicleState.speed_factor:
    the share of the cruise speed the thrusters left give after a thruster loss,
    min(1, v_surge / v_cruise))."""

    capabilities: tuple[tuple[str, bool], ...] = ()
    battery_wh: float | None = None
    speed_factor: float | None = None


def _load_object(text: str, topic: str) -> dict[str, Any]:
    """One JSON object, within the size limit and valid UTF-8."""
    if not isinstance(text, str):
        raise MessageError(f"{topic}: expected a JSON string, got {type(text).__name__}")
    if len(text) > MAX_TEXT_CHARS:
        raise MessageError(f"{topic}: {len(text)} characters, more than {MAX_TEXT_CHARS}")
    if "\ufffd" in text:
        raise MessageError(
            f"{topic}: not valid UTF-8 (rospy replaced bytes with U+FFFD): {show(text)}"
        )
    try:
        data = json.loads(text)
    except (ValueError, RecursionError) as exc:  # JSONDecodeError, too many digits, nesting
        raise MessageError(f"{topic}: not JSON ({_clip(str(exc))}): {show(text)}") from None
    if not isinstance(data, dict):
        raise MessageError(f"{topic}: expected a JSON object, got {_json_type(data)}: {show(text)}")
    return data


def _clip(text: str, n: int = 80) -> str:
    return text if len(text) <= n else text[: n - 3] + "..."


_SHORT = reprlib.Repr()
_SHORT.maxlevel, _SHORT.maxlist, _SHORT.maxdict = 3, 6, 4
_SHORT.maxstring, _SHORT.maxlong, _SHORT.maxother = 60, 30, 60


def show(value: object, n: int = 100) -> str:
    """A value's repr for an error message, at most `n` characters whatever the value (a 10 MB
    string, a 100,000-cell array, JSON nested 900 deep)."""
    return _clip(_SHORT.repr(value), n)


def _number(value: Any) -> float | None:
    """A JSON number as a finite float; None for anything else (booleans, NaN, infinities,
    integers too large for a float)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    try:
        x = float(value)
    except OverflowError:
        return None
    return x if math.isfinite(x) else None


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
        raise MessageError(f"{where}: expected a cell [x, y, z] of 3 integers, got {show(value)}")
    cell = (int(value[0]), int(value[1]), int(value[2]))
    if grid is not None and not grid.contains(cell):
        raise MessageError(
            f"{where}: cell {show(list(cell))} is outside the world "
            f"(x 0..{grid.nx - 1}, y 0..{grid.ny - 1}, z 0..{grid.nz - 1})"
        )
    return cell


def parse_perception(
    text: str,
    grid: Grid | None = None,
    frame: PoseFrame | None = None,
    step_seconds: float = 10.0,
) -> Perception:
    """The JSON of one ~perception message, checked: in map cells (inside `grid` if given),
    or, when `frame` is metric, in metres of that frame (module docstring); a metric
    drift's current becomes its push over a step of `step_seconds`."""
    data = _load_object(text, "perception")
    kind = _require(data, "type", "perception")
    if not isinstance(kind, str) or kind not in PERCEPTION_TYPES:
        raise MessageError(
            f"perception: unknown type {show(kind)} (expected one of {', '.join(PERCEPTION_TYPES)})"
        )
    where = f"perception {kind}"
    if frame is not None and frame.metric:
        if kind == "obstacle":
            return _obstacle_m(data, frame, where)
        if kind == "drift":
            return _drift_m(data, frame, step_seconds, where)
        return _whale_m(data, frame, where)
    if kind == "obstacle":
        return _obstacle(data, grid, where)
    return _drift(data, grid, where) if kind == "drift" else _whale(data, grid, where)


def _metric_field(data: Mapping[str, Any], key: str, frame: PoseFrame, where: str) -> Any:
    """A field of a metric perception; a message in cells is told the node's frame."""
    if key not in data:
        raise MessageError(
            f"{where}: missing field '{key}' (the node's frame {frame.frame_id!r} is metric: "
            "perceptions are in metres, see docs/ros.md)"
        )
    return data[key]


def parse_point(value: Any, frame: PoseFrame, where: str) -> Cell:
    """An [x, y, z] point in metres of a metric `frame`: the map cell that contains it."""
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise MessageError(f"{where}: expected a point [x, y, z] in metres, got {show(value)}")
    return _metric_cell(frame, _finite(value, 3, where), where)


def _obstacle_m(data: dict[str, Any], frame: PoseFrame, where: str) -> ObstaclePerception:
    points = _metric_field(data, "points", frame, where)
    if not isinstance(points, list) or not points:
        raise MessageError(
            f"{where}: 'points' must be a non-empty array of [x, y, z] metres, got {show(points)}"
        )
    if len(points) > MAX_CELLS:
        raise MessageError(f"{where}: {len(points)} points, more than {MAX_CELLS}")
    parsed = (parse_point(p, frame, f"{where}: points[{i}]") for i, p in enumerate(points))
    return ObstaclePerception(tuple(dict.fromkeys(parsed)))


def _drift_m(
    data: dict[str, Any], frame: PoseFrame, step_seconds: float, where: str
) -> DriftPerception:
    from auvplan.sim.continuous import felt_push  # the continuous simulator's rule

    origin = parse_point(_metric_field(data, "origin", frame, where), frame, f"{where}: origin")
    cell = parse_point(_metric_field(data, "position", frame, where), frame, f"{where}: position")
    raw = _metric_field(data, "current_mps", frame, where)
    if not isinstance(raw, list | tuple) or len(raw) != 3:
        raise MessageError(f"{where}: 'current_mps' must be [vx, vy, vz] in m/s, got {show(raw)}")
    v = _finite(raw, 3, f"{where}: current_mps")
    if max(abs(c) for c in v) > MAX_CURRENT_MPS:
        raise MessageError(
            f"{where}: current_mps {show(v)} is faster than {MAX_CURRENT_MPS:g} m/s on an axis"
        )
    pushed_cells = math.ceil(sum(abs(c) for c in v) * step_seconds / frame.cell_size_m - 1e-9)
    _check_drift_reach(origin, cell, where, MAX_DRIFT_CELLS + pushed_cells)
    lx, ly, lz = frame.local_point(v)
    direction, strength = felt_push((lx, ly, lz), frame.cell_size_m, step_seconds)
    return DriftPerception(origin, cell, direction, strength)


def _whale_m(data: dict[str, Any], frame: PoseFrame, where: str) -> WhalePerception:
    cell = parse_point(_metric_field(data, "position", frame, where), frame, f"{where}: position")
    return WhalePerception(cell, _whale_step(data, where))


def _obstacle(data: dict[str, Any], grid: Grid | None, where: str) -> ObstaclePerception:
    cells = _require(data, "cells", where)
    if not isinstance(cells, list) or not cells:
        raise MessageError(
            f"{where}: 'cells' must be a non-empty array of [x, y, z], got {show(cells)}"
        )
    if len(cells) > MAX_CELLS:
        raise MessageError(f"{where}: {len(cells)} cells, more than {MAX_CELLS}")
    parsed = tuple(parse_cell(c, grid, f"{where}: cells[{i}]") for i, c in enumerate(cells))
    return ObstaclePerception(tuple(dict.fromkeys(parsed)))


def _drift(data: dict[str, Any], grid: Grid | None, where: str) -> DriftPerception:
    origin = parse_cell(_require(data, "origin", where), grid, f"{where}: origin")
    cell = parse_cell(_require(data, "cell", where), grid, f"{where}: cell")
    raw = _require(data, "direction", where)
    direction = None if raw is None else parse_cell(raw, None, f"{where}: direction")
    if direction is not None and direction not in UNIT_DIRECTIONS:
        raise MessageError(
            f"{where}: direction {list(direction)} is not a unit axis vector "
            "([1,0,0], [-1,0,0], [0,1,0], [0,-1,0], [0,0,1], [0,0,-1]) or null"
        )
    _check_drift_reach(origin, cell, where)
    return DriftPerception(origin, cell, direction)


def _check_drift_reach(origin: Cell, cell: Cell, where: str, reach: int = MAX_DRIFT_CELLS) -> None:
    """A drift ends within `reach` cells (Manhattan) of its origin: one move and one push
    on the grid; in metres one move, one cell of rounding and the cells the current felt
    carries the vehicle in a step, ceil(|c|_1 · Δt / s)."""
    if sum(abs(a - b) for a, b in zip(origin, cell, strict=True)) > reach:
        raise MessageError(
            f"{where}: cell {list(cell)} is more than {reach} cells from origin "
            f"{list(origin)} (one step moves one cell, a push one more"
            + (", the current felt the rest)" if reach > MAX_DRIFT_CELLS else ")")
        )


def _whale(data: dict[str, Any], grid: Grid | None, where: str) -> WhalePerception:
    cell = parse_cell(_require(data, "cell", where), grid, f"{where}: cell")
    return WhalePerception(cell, _whale_step(data, where))


def _whale_step(data: dict[str, Any], where: str) -> int | None:
    step = data.get("step")
    if step is not None and (not isinstance(step, int) or isinstance(step, bool) or step < 0):
        raise MessageError(f"{where}: 'step' must be an integer >= 0, got {show(step)}")
    if step is not None and step > MAX_STEP:
        raise MessageError(f"{where}: 'step' {show(step)} is more than {MAX_STEP}")
    return step


def perception_to_json(
    p: Perception, frame: PoseFrame | None = None, step_seconds: float = 10.0
) -> str:
    """The ~perception JSON of a perception (parse_perception's inverse): in cells, or in
    metres of a metric `frame` (cell centres; a drift's current is the mean drift of its
    push, direction · strength · s / Δt, which reads back as the same push and strength)."""
    if frame is not None and frame.metric:
        return _perception_m(p, frame, step_seconds)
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


def _perception_m(p: Perception, frame: PoseFrame, step_seconds: float) -> str:
    if isinstance(p, ObstaclePerception):
        return json.dumps({"type": "obstacle", "points": [frame.position_m(c) for c in p.cells]})
    if isinstance(p, DriftPerception):
        speed = p.strength * frame.cell_size_m / step_seconds
        local = [0.0, 0.0, 0.0] if p.direction is None else [d * speed for d in p.direction]
        return json.dumps(
            {
                "type": "drift",
                "origin": frame.position_m(p.origin),
                "position": frame.position_m(p.cell),
                "current_mps": frame.point_m(local, None),
            }
        )
    out: dict[str, Any] = {"type": "whale", "position": frame.position_m(p.cell)}
    if p.step is not None:
        out["step"] = p.step
    return json.dumps(out)


def parse_fault(
    text: str, known: Iterable[str] | None = None, capacity_wh: float | None = None
) -> FaultUpdate:
    """The JSON of one ~faults message: {"capability": NAME, "ok": BOOL} and/or
    {"battery_wh": NUMBER} and/or {"speed_factor": NUMBER}; capability names are checked
    against `known` and the charge against `capacity_wh` if given."""
    data = _load_object(text, "faults")
    caps: tuple[tuple[str, bool], ...] = ()
    if "capability" in data or "ok" in data:
        caps = (_capability(data, known),)
    battery = _battery(data["battery_wh"], capacity_wh) if "battery_wh" in data else None
    factor = _speed_factor(data["speed_factor"]) if "speed_factor" in data else None
    if not caps and battery is None and factor is None:
        raise MessageError(
            'faults: expected {"capability": NAME, "ok": BOOL}, {"battery_wh": NUMBER} '
            f'and/or {{"speed_factor": NUMBER}}, got {show(text)}'
        )
    return FaultUpdate(caps, battery, factor)


def _speed_factor(value: Any) -> float:
    f = _number(value)
    if f is None or not 0.0 <= f <= 1.0:
        raise MessageError(
            f"faults: 'speed_factor' must be a number from 0 to 1 (the share of the cruise "
            f"speed the thrusters give), got {show(value)}"
        )
    return f


def _capability(data: dict[str, Any], known: Iterable[str] | None) -> tuple[str, bool]:
    name = _require(data, "capability", "faults")
    ok = _require(data, "ok", "faults")
    if not isinstance(name, str) or not name:
        raise MessageError(f"faults: 'capability' must be a non-empty string, got {show(name)}")
    if not isinstance(ok, bool):
        raise MessageError(f"faults: 'ok' must be true or false, got {show(ok)}")
    names = sorted(known) if known is not None else None
    if names is not None and name not in names:
        raise MessageError(
            f"faults: unknown capability {show(name)} (the vehicle has {', '.join(names)})"
        )
    return name, ok


def _battery(value: Any, capacity_wh: float | None) -> float:
    b = _number(value)
    if b is None or b < 0:
        raise MessageError(f"faults: 'battery_wh' must be a number >= 0, got {show(value)}")
    if capacity_wh is not None and b > capacity_wh:
        raise MessageError(
            f"faults: 'battery_wh' {show(value)} exceeds the battery capacity {capacity_wh} Wh"
        )
    return b


def fault_to_json(f: FaultUpdate) -> str:
    """The ~faults JSON of an update (parse_fault's inverse); one capability at most."""
    if len(f.capabilities) > 1:
        raise ValueError("a ~faults message carries one capability; send one message each")
    out: dict[str, Any] = {}
    for name, ok in f.capabilities:
        out["capability"], out["ok"] = name, ok
    if f.battery_wh is not None:
        out["battery_wh"] = f.battery_wh
    if f.speed_factor is not None:
        out["speed_factor"] = f.speed_factor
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
    frame: PoseFrame | None = None,
) -> tuple[Cell, int]:
    """(cell, heading) of a pose; orientation a quaternion (x, y, z, w), its yaw to the
    nearest compass heading. Without `frame` (or in its ``grid`` frame) the position (x, y, z)
    is in grid cells, z the depth cell, rounded to the nearest cell; in a metric `frame` (ENU
    or NED, config.PoseFrame) it is in metres, mapped to the map cell that contains it and
    the yaw read in that frame. A frame other than `expected_frame` (an empty frame is
    accepted) is an error."""
    if frame_id and expected_frame and frame_id != expected_frame:
        raise MessageError(
            f"{where}: frame_id {show(frame_id)} is not the node's frame {expected_frame!r}"
        )
    pos = _finite(position, 3, f"{where}: position")
    quat = _finite(orientation, 4, f"{where}: orientation")
    norm = math.hypot(*quat)  # no overflow, unlike a sum of squares of 1e300
    if norm < 1e-6:  # as good as zero: no heading to read
        raise MessageError(f"{where}: orientation is the zero quaternion (no heading)")
    x, y, z, w = (v / norm for v in quat)
    yaw = yaw_from_quaternion(x, y, z, w)
    if frame is not None and frame.metric:
        return _metric_cell(frame, pos, where), frame.heading_of(yaw)
    cell = (round(pos[0]), round(pos[1]), round(pos[2]))
    if grid is not None and not grid.contains(cell):
        raise MessageError(
            f"{where}: position {show(pos)} is cell {show(list(cell))}, outside "
            f"the world (x 0..{grid.nx - 1}, y 0..{grid.ny - 1}, z 0..{grid.nz - 1})"
        )
    return cell, heading_from_yaw(yaw)


def _metric_cell(frame: PoseFrame, pos: list[float], where: str) -> Cell:
    """The map cell of a metric position, or a MessageError naming the map's bounds."""
    try:
        return frame.cell_of(pos, where)
    except FrameError:
        m = frame.map
        last = (m.shape[0] - 1, m.shape[1] - 1, m.shape[2] - 1)
        lo, hi = frame.position_m((0, 0, 0)), frame.position_m(last)
        raise MessageError(
            f"{where}: position {show(pos)} m in {frame.frame_id!r} is outside the world "
            f"(cell centres from {lo} to {hi} m, cells of {m.cell_size_m:g} m)"
        ) from None


def _finite(values: Sequence[float], n: int, where: str) -> list[float]:
    out = [_number(v) for v in values]
    if len(out) != n or any(v is None for v in out):
        raise MessageError(f"{where} must be {n} finite numbers, got {show(list(values))}")
    return [float(v) for v in out if v is not None]


def check_stamp(stamp: float, now: float, where: str = "pose") -> float:
    """A pose's header stamp (seconds), checked against the node's clock `now`: not more than
    MAX_FUTURE_S ahead of it. 0 (no stamp) passes, and so does any stamp while the clock
    reads 0 (simulated time before the first /clock)."""
    if not math.isfinite(stamp) or stamp < 0:
        raise MessageError(f"{where}: stamp {show(stamp)} is not a time")
    if stamp > 0 and now > 0 and stamp > now + MAX_FUTURE_S:
        raise MessageError(
            f"{where}: stamp {stamp:.3f} is {stamp - now:.1f} s ahead of the node's clock "
            f"(at most {MAX_FUTURE_S} s)"
        )
    return stamp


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


EMERGENCY_PRIMITIVE = make_primitive("emergencySurface")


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
    waypoints: list[dict[str, Any]] = field(default_factory=list)
    waypoints_frame: str = ""
    cell_size_m: float = 0.0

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
    frame: PoseFrame | None = None,
    **extra: Any,
) -> PlanMessage:
    """The PlanMessage of a plan; `record` is the adapter's ReplanRecord, if it made one;
    with `frame`, the plan's waypoints in metres (:func:`waypoints`)."""
    if frame is not None:
        extra.update(
            waypoints=waypoints(plan, frame) if feasible else [],
            waypoints_frame=frame.output_frame,
            cell_size_m=frame.cell_size_m,
        )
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


def waypoints(plan: Plan, frame: PoseFrame) -> list[dict[str, Any]]:
    """The plan's waypoints in metres, in `frame`'s output frame: one per planned step (the
    centre of the cell it should reach and the yaw of the heading it should face), and one
    for a primitive without planned steps that has a target cell (goto's `to`; yaw null).
    Each names its primitive's index in the plan and its map cell."""
    out: list[dict[str, Any]] = []
    for i, prim in enumerate(plan.primitives):
        if prim.steps:
            out += [
                {
                    "primitive": i,
                    "cell": list(s.cell),
                    "position": frame.position_m(s.cell),
                    "yaw": frame.yaw_of(s.heading),
                }
                for s in prim.steps
            ]
        elif prim.target is not None:
            t = prim.target
            out.append(
                {"primitive": i, "cell": list(t), "position": frame.position_m(t), "yaw": None}
            )
    return out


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
    blocked_cells: the cells the world model believes blocked. inputs: per input topic, the
    messages accepted and rejected since the node started and the last rejection's reason.
    position_m: the centre of the vehicle's cell in metres, in `output_frame` (the metric
    frame of the node's outputs: ~frame_id when it is metric, else map).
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
    blocked_cells: int = 0
    inputs: dict[str, dict[str, Any]] = field(default_factory=dict)
    position_m: list[float] = field(default_factory=list)
    output_frame: str = ""

    def to_json(self) -> str:
        return json.dumps(asdict(self), separators=(",", ":"))

    @classmethod
    def from_json(cls, text: str) -> StatusMessage:
        data = _load_object(text, "status")
        missing = sorted(set(cls.__dataclass_fields__) - set(data))
        if missing:
            raise MessageError(f"status: missing field(s) {', '.join(missing)}")
        return cls(**{k: data[k] for k in cls.__dataclass_fields__})
