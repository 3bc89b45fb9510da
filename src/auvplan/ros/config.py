"""The node's configuration: its private parameters and the frame its poses come in.

Pure Python (no ROS): :func:`check_config` turns raw parameter values into a
:class:`NodeConfig`, :func:`read_params` reads them through any parameter server's
``has``/``get``/``set`` (rospy's, or a ROS 2 wiring's later), and :class:`PoseFrame` maps
poses between the node's frame and the mission adapter's map.

Frames (REP-103, REP-105; docs/ros.md "Frames"):

* ``grid`` (the default, kept so that today's clients keep working): positions are map
  cells, ``x``, ``y`` the horizontal cells and ``z`` the depth cell, as in mission files;
* any other ``~frame_id`` is metric, in metres, with its origin at the map's cell
  (0, 0, 0) centre on the surface: **ENU** (x east, y north, z up, so z = -depth; yaw from
  east, counter-clockwise), or **NED** (x north, y east, z down; yaw from north,
  clockwise) when the name ends in ``_ned`` (REP-105's suffix for NED frames, e.g.
  ``map_ned``, ``odom_ned``).

The map is the mission's :class:`auvplan.world.frames.MapFrame` (``Mission.frame``: its grid
at ``world.cell_size_m``): cell c is centred at c · cell_size_m, and a point belongs to the
cell that contains it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal, get_args

import numpy as np
from numpy.typing import ArrayLike

from auvplan.errors import AuvplanError
from auvplan.mission.mission import Mission, load_mission
from auvplan.mission.schema import Algorithm
from auvplan.world.frames import (
    FrameError,
    MapFrame,
    heading_of_yaw,
    to_enu,
    to_ned,
    yaw_of_heading,
    yaw_to_ned,
)
from auvplan.world.grid import Cell

ALGORITHMS: tuple[str, ...] = get_args(Algorithm)
DEFAULT_LATENCY_BUDGET_S = 1.0
GRID_FRAME = "grid"  # positions in map cells (the node's first convention)
DEFAULT_FRAME_ID = GRID_FRAME
DEFAULT_METRIC_FRAME = "map"  # where a `grid` node publishes its metric outputs (ENU)
NED_SUFFIX = "_ned"
PARAMS = ("mission", "algorithm", "latency_budget_s", "frame_id")

Convention = Literal["grid", "enu", "ned"]


@dataclass(frozen=True)
class NodeConfig:
    """The node's parameters (private ~ namespace of the parameter server)."""

    mission: str
    algorithm: str | None = None
    latency_budget_s: float = DEFAULT_LATENCY_BUDGET_S
    frame_id: str = DEFAULT_FRAME_ID


def check_config(raw: dict[str, Any]) -> NodeConfig:
    """A NodeConfig from raw parameter values; AuvplanError naming the bad parameter."""
    mission = raw.get("mission")
    if mission is None or (isinstance(mission, str) and not mission.strip()):
        raise AuvplanError(
            "no mission: set the ~mission parameter (_mission:=NAME_OR_FILE) or pass --mission"
        )
    if isinstance(mission, bool) or not isinstance(mission, str | int | float):
        raise AuvplanError(f"~mission must be a scenario name or a file path, got {mission!r}")
    algorithm = raw.get("algorithm")
    if algorithm is not None and algorithm != "" and algorithm not in ALGORITHMS:
        raise AuvplanError(
            f"~algorithm: unknown algorithm {algorithm!r} (expected one of {', '.join(ALGORITHMS)})"
        )
    budget = raw.get("latency_budget_s", DEFAULT_LATENCY_BUDGET_S)
    if isinstance(budget, bool) or not isinstance(budget, int | float) or not budget > 0:
        raise AuvplanError(f"~latency_budget_s must be a number > 0, got {budget!r}")
    frame = raw.get("frame_id", DEFAULT_FRAME_ID)
    if not isinstance(frame, str):
        raise AuvplanError(f"~frame_id must be a string, got {frame!r}")
    if not frame.strip() or frame != frame.strip():
        raise AuvplanError(f"~frame_id must be a frame name without spaces, got {frame!r}")
    return NodeConfig(str(mission), algorithm or None, float(budget), frame)


def read_params(
    has: Callable[[str], bool],
    get: Callable[[str], Any],
    set_: Callable[[str, Any], None],
    mission: str | None,
) -> NodeConfig:
    """The configuration from a parameter server's private parameters (``~name``);
    `mission` (the --mission option) sets ~mission when the server has none."""
    if mission is not None and not has("~mission"):
        set_("~mission", mission)
    return check_config({k: get(f"~{k}") for k in PARAMS if has(f"~{k}")})


def configured_mission(config: NodeConfig) -> Mission:
    """The mission of ~mission, with ~algorithm (if set) as the adapter's algorithm."""
    mission = load_mission(config.mission)
    if config.algorithm and config.algorithm != mission.spec.adapter.algorithm:
        adapter = mission.spec.adapter.model_copy(update={"algorithm": config.algorithm})
        mission = Mission(mission.spec.model_copy(update={"adapter": adapter}), mission.source)
    return mission


def cell_size_of(mission: Mission) -> float:
    """The side of the mission's map cells in metres (``world.cell_size_m``)."""
    return mission.frame.cell_size_m


def convention_of(frame_id: str) -> Convention:
    """`grid` for the cell frame; `ned` for a name ending in ``_ned``; else `enu`."""
    if frame_id == GRID_FRAME:
        return "grid"
    return "ned" if frame_id.endswith(NED_SUFFIX) else "enu"


# ---------------------------------------------------------------------- the pose frame
@dataclass(frozen=True)
class PoseFrame:
    """The node's frame (``frame_id``, its convention) and the adapter's map.

    ``output_frame`` is the metric frame of everything the node publishes in metres (the
    plan's waypoints, ``~path``, ``~markers``): ``frame_id`` itself when it is metric, else
    ``map`` (ENU)."""

    frame_id: str
    map: MapFrame

    @classmethod
    def of(cls, mission: Mission, frame_id: str = DEFAULT_FRAME_ID) -> PoseFrame:
        """The node's frame over the mission's map (``Mission.frame``: its grid at
        ``world.cell_size_m``)."""
        return cls(frame_id, mission.frame)

    @property
    def convention(self) -> Convention:
        return convention_of(self.frame_id)

    @property
    def metric(self) -> bool:
        return self.convention != "grid"

    @property
    def output_frame(self) -> str:
        return self.frame_id if self.metric else DEFAULT_METRIC_FRAME

    @property
    def output_convention(self) -> Literal["enu", "ned"]:
        return "ned" if self.convention == "ned" else "enu"

    @property
    def cell_size_m(self) -> float:
        return self.map.cell_size_m

    # ------------------------------------------------------------------ inputs
    def local_point(self, position: Sequence[float]) -> tuple[float, float, float]:
        """A metric position of the node's frame in the local frame (x east, y north, z
        depth), in metres."""
        x, y, z = (float(v) for v in position)
        if self.convention == "ned":
            return (y, x, z)
        return (x, y, -z)

    def local_yaw(self, yaw: float) -> float:
        """A yaw of the node's frame as the local yaw (from east, counter-clockwise)."""
        return yaw_to_ned(yaw) if self.convention == "ned" else yaw  # π/2 - ψ is an involution

    def cell_of(self, position: Sequence[float], where: str = "pose") -> Cell:
        """The map cell of a position of the node's frame (a metric frame: the cell that
        contains it; ``grid``: the nearest cell). FrameError off the map."""
        if not self.metric:
            return (round(position[0]), round(position[1]), round(position[2]))
        try:
            return self.map.cell_of(self.local_point(position), where)
        except OverflowError as exc:  # a finite point of 1e308 m scaled past a float
            raise FrameError(f"{where}: {list(position)} m is off the map") from exc

    def heading_of(self, yaw: float) -> int:
        """The nearest compass heading of a yaw of the node's frame."""
        return int(heading_of_yaw(self.local_yaw(yaw)))

    # ------------------------------------------------------------------ outputs
    def position_m(self, cell: Cell) -> list[float]:
        """A cell's centre in the output frame, in metres."""
        return self.point_m(self.map.cell_centre(cell))

    def point_m(self, local: ArrayLike, digits: int | None = 6) -> list[float]:
        """A local point or vector (x east, y north, z depth; metres) in the output frame,
        rounded to `digits` (None: not rounded): local_point's inverse (ENU: (x, y, -z);
        NED: (y, x, z)). Vectors map the same way, as the frames share their origin."""
        out = to_ned(local) if self.output_convention == "ned" else to_enu(local)
        values = (float(v) for v in np.asarray(out))
        return [(v if digits is None else round(v, digits)) + 0.0 for v in values]

    def yaw_of(self, heading: int) -> float:
        """The yaw a compass heading faces in the output frame (radians)."""
        yaw = yaw_of_heading(heading)
        return round(yaw_to_ned(yaw) if self.output_convention == "ned" else yaw, 9) + 0.0

    def direction(self, vector: Cell) -> list[float]:
        """A map direction (a unit axis vector, z down) in the output frame."""
        v = np.asarray(vector, dtype=np.float64)
        out = to_ned(v) if self.output_convention == "ned" else to_enu(v)
        return [float(x) + 0.0 for x in out]


def quaternion_of_yaw(yaw: float) -> tuple[float, float, float, float]:
    """The quaternion (x, y, z, w) of a rotation by `yaw` about the frame's z axis."""
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
