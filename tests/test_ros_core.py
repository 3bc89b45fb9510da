"""The ROS node's frames, metric outputs and core, without ROS (auvplan.ros.config and
auvplan.ros.core): poses in metres (ENU and NED, REP-103/105), the plan's waypoints, the
rviz markers of the world model, and the executive's capability check shared by the core.
The same over a real roscore is tests/test_ros.py."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from auvplan.errors import AuvplanError
from auvplan.mission.mission import Mission, load_mission
from auvplan.mission.primitives import Plan, make_primitive
from auvplan.ros.config import (
    PoseFrame,
    cell_size_of,
    check_config,
    convention_of,
    quaternion_of_yaw,
)
from auvplan.ros.core import AdapterCore, check_plan, world_markers
from auvplan.ros.messages import (
    DriftPerception,
    FaultUpdate,
    MessageError,
    ObstaclePerception,
    PlanMessage,
    StatusMessage,
    WhalePerception,
    parse_perception,
    perception_to_json,
    pose_to_state,
)
from auvplan.ros.node import NodeConfig
from auvplan.vehicle import Mode
from auvplan.world.frames import DEFAULT_CELL_SIZE_M, MapFrame
from auvplan.world.grid import HEADING_NAMES

S = DEFAULT_CELL_SIZE_M
MISSION = "pipeline-nominal"


def _frame(frame_id: str, cell_size_m: float = S) -> PoseFrame:
    return PoseFrame(frame_id, MapFrame(cell_size_m, (30, 30, 30)))


def _pose(frame: PoseFrame, position: Any, yaw: float) -> tuple[Any, int]:
    return pose_to_state(position, quaternion_of_yaw(yaw), None, frame.frame_id, frame.frame_id,
                         "pose", frame)  # fmt: skip


# ---------------------------------------------------------------------- import hygiene
def test_the_core_imports_no_ros() -> None:
    """auvplan.ros.core needs neither rospy nor the ROS 1 wiring (ready for a ROS 2 one)."""
    code = (
        "import sys; import auvplan.ros.core, auvplan.ros.config; "
        "bad = [m for m in sys.modules if m.split('.')[0] in ('rospy', 'rosgraph', "
        "'std_msgs', 'geometry_msgs', 'nav_msgs', 'std_srvs', 'visualization_msgs') "
        "or m in ('auvplan.ros.wiring', 'auvplan.ros.lifecycle')]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr


# ---------------------------------------------------------------------- frames
@pytest.mark.parametrize(
    ("frame_id", "convention"),
    [("grid", "grid"), ("map", "enu"), ("odom", "enu"), ("map_ned", "ned"), ("odom_ned", "ned")],
)
def test_frame_conventions(frame_id: str, convention: str) -> None:
    assert convention_of(frame_id) == convention


def test_enu_pose_in_metres_is_the_cell_that_contains_it() -> None:
    enu = _frame("map")
    # x east 12.4 m, y north 7.6 m, 135 m deep (ENU z up); yaw pi/2 faces north
    assert _pose(enu, (12.4, 7.6, -135.0), math.pi / 2) == ((2, 2, 27), 0)
    assert _pose(enu, (-2.4, 0.0, 2.4), 0.0) == ((0, 0, 0), 1)  # the surface cell: air above
    assert _pose(enu, (147.4, 147.4, -147.4), math.pi) == ((29, 29, 29), 3)


def test_ned_pose_in_metres_is_the_same_cell() -> None:
    ned = _frame("map_ned")
    # x north 7.6 m, y east 12.4 m, z down 135 m; NED yaw from north, clockwise
    assert _pose(ned, (7.6, 12.4, 135.0), 0.0) == ((2, 2, 27), 0)  # north
    assert _pose(ned, (7.6, 12.4, 135.0), math.pi / 2)[1] == 1  # east
    assert _pose(ned, (7.6, 12.4, 135.0), math.pi)[1] == 2  # south
    assert _pose(ned, (7.6, 12.4, 135.0), -math.pi / 2)[1] == 3  # west


@pytest.mark.parametrize(
    ("frame_id", "position"),
    [
        ("map", (0.0, 0.0, 10.0)),  # 10 m above the sea
        ("map", (-2.6, 0.0, 0.0)),
        ("map", (147.6, 0.0, 0.0)),
        ("map", (0.0, 0.0, -147.6)),  # below the map's deepest cell
        ("map_ned", (0.0, 0.0, -2.6)),
        ("map", (1e308, 0.0, 0.0)),
    ],
)
def test_metric_pose_off_the_map_is_rejected(frame_id: str, position: Any) -> None:
    with pytest.raises(MessageError, match=f"outside the world.*cells of {S:g} m"):
        _pose(_frame(frame_id), position, 0.0)


def test_a_metric_frame_rejects_poses_of_another_frame() -> None:
    with pytest.raises(MessageError, match="frame_id 'grid' is not the node's frame 'map'"):
        pose_to_state((0, 0, 0), (0, 0, 0, 1), None, "grid", "map", "pose", _frame("map"))


@settings(max_examples=200, deadline=None)
@given(
    st.sampled_from(["map", "odom_ned", "grid"]),
    st.tuples(*(st.integers(0, 29),) * 3),
    st.integers(0, 3),
    st.floats(0.5, 20.0),
)
def test_outputs_read_back_as_the_same_cell_and_heading(
    frame_id: str, cell: tuple[int, int, int], heading: int, size: float
) -> None:
    """A cell centre and heading yaw that the node publishes, sent back as a pose in the
    same frame, is the same cell and heading."""
    frame = _frame(frame_id, size)
    out = PoseFrame(frame.output_frame, frame.map)  # the frame the metres are written in
    assert _pose(out, out.position_m(cell), out.yaw_of(heading)) == (cell, heading)


@settings(max_examples=300, deadline=None)
@given(
    st.sampled_from(["map", "map_ned"]),
    st.lists(st.floats(), min_size=3, max_size=3),
    st.lists(st.floats(), min_size=4, max_size=4),
)
def test_any_metric_pose_is_a_cell_on_the_map_or_rejected(
    frame_id: str, position: list[float], orientation: list[float]
) -> None:
    frame = _frame(frame_id)
    try:
        cell, heading = pose_to_state(position, orientation, None, "", frame_id, "pose", frame)
    except MessageError as exc:
        assert len(str(exc)) < 400
        return
    assert frame.map.contains_cell(cell) and heading in range(4)


def test_a_grid_node_writes_its_metres_in_map_enu() -> None:
    grid = _frame("grid")
    assert (grid.output_frame, grid.output_convention) == ("map", "enu")
    assert grid.position_m((2, 3, 4)) == [10.0, 15.0, -20.0]
    ned = _frame("odom_ned", 2.0)
    assert ned.output_frame == "odom_ned" and ned.position_m((2, 3, 4)) == [6.0, 4.0, 8.0]
    assert ned.yaw_of(1) == pytest.approx(math.pi / 2)  # east in NED


def test_the_map_is_the_missions_at_its_cell_size() -> None:
    spec = load_mission(MISSION).spec
    world = spec.world.model_copy(update={"cell_size_m": 2.0})
    mission = Mission(spec.model_copy(update={"world": world}), "test")
    core = AdapterCore(mission, NodeConfig(MISSION, frame_id="map"))
    assert cell_size_of(mission) == core.frame.cell_size_m == 2.0
    assert core.frame.map == mission.frame
    msg = core.initial_plan()
    assert msg.cell_size_m == 2.0
    for wp in msg.waypoints:
        x, y, z = wp["cell"]
        assert wp["position"] == [2.0 * x, 2.0 * y, -2.0 * z + 0.0]
    assert _pose(core.frame, (10.9, 11.1, -54.0), 0.0) == ((5, 6, 27), 1)
    assert cell_size_of(load_mission(MISSION)) == DEFAULT_CELL_SIZE_M  # the schema's default


@pytest.mark.parametrize("frame", ["", " map", "map "])
def test_config_rejects_a_blank_frame(frame: str) -> None:
    with pytest.raises(AuvplanError, match="~frame_id must be a frame name"):
        check_config({"mission": MISSION, "frame_id": frame})


# ---------------------------------------------------------------------- the core in metres
@pytest.fixture(scope="module")
def mission() -> Mission:
    return load_mission(MISSION)


def _core(mission: Mission, frame_id: str = "map") -> AdapterCore:
    return AdapterCore(mission, NodeConfig(MISSION, latency_budget_s=30.0, frame_id=frame_id))


@pytest.mark.parametrize("frame_id", ["map", "map_ned", "grid"])
def test_plan_waypoints_are_the_planned_cells_in_metres(mission: Mission, frame_id: str) -> None:
    core = _core(mission, frame_id)
    msg = PlanMessage.from_json(core.initial_plan().to_json())
    steps = [
        (i, s) for i, d in enumerate(msg.primitives_detail) for s in d["steps"]
    ]  # fmt: skip
    assert steps and len(msg.waypoints) == len(steps)
    frame = core.frame
    assert msg.waypoints_frame == frame.output_frame and msg.cell_size_m == frame.cell_size_m
    for wp, (i, step) in zip(msg.waypoints, steps, strict=True):
        assert wp["primitive"] == i and wp["cell"] == step["cell"]
        assert wp["position"] == frame.position_m(tuple(step["cell"]))
        assert wp["yaw"] == frame.yaw_of(HEADING_NAMES.index(step["heading"]))
    z = msg.waypoints[-1]["position"][2]  # the track ends on the pipeline, 27 cells deep
    depth = z if frame.output_convention == "ned" else -z
    assert depth == 27 * frame.cell_size_m


def test_an_infeasible_plan_has_no_waypoints(mission: Mission) -> None:
    core = _core(mission)
    core.initial_plan()
    for cap in ("camera", "imaging_sonar"):
        core.apply_fault(FaultUpdate(((cap, False),)))
    msg = core.replan("imaging_sonar failed")
    assert msg is not None and not msg.feasible and msg.waypoints == []


def test_metric_poses_move_the_core(mission: Mission) -> None:
    core = _core(mission, "map_ned")
    core.initial_plan()
    frame = core.frame
    entrance = (5, 5, 27)
    cell, heading = _pose(frame, frame.position_m(entrance), frame.yaw_of(1))
    assert core.apply_pose(cell, heading) is True and core.phase == 1  # the entrance
    status = StatusMessage.from_json(core.status().to_json())
    assert status.cell == [5, 5, 27] and status.heading == "E"
    assert status.position_m == [25.0, 25.0, 135.0] and status.output_frame == "map_ned"


def test_markers_show_the_believed_world(mission: Mission) -> None:
    core = _core(mission)
    core.initial_plan()
    version, before = core.markers()
    assert [m.ns for m in before] == ["", "pipeline"]  # nothing believed yet but the chart
    core.apply_perception(ObstaclePerception(((29, 29, 29), (28, 29, 29))))
    core.apply_perception(DriftPerception((10, 5, 27), (9, 5, 27), (-1, 0, 0)))
    version2, specs = core.markers()
    assert version2 > version
    by_ns = {(m.ns, m.id): m for m in specs}
    assert specs[0].kind == "delete_all"
    frame = core.frame
    obstacles = by_ns["obstacles", 0]
    assert obstacles.kind == "cube_list" and obstacles.scale == (S, S, S)
    assert {tuple(p) for p in obstacles.points} == {
        tuple(frame.position_m(c)) for c in core.model.blocked
    }
    (believed,) = core.model.currents
    cubes = by_ns["currents", 0]
    assert {tuple(p) for p in cubes.points} == {tuple(frame.position_m(c)) for c in believed.cells}
    assert "current [-1, 0, 0]" in cubes.text
    start, end = by_ns["current_arrows", 0].points
    assert end[0] < start[0] and end[1:] == start[1:]  # along -x: west, in ENU
    n = len(believed.cells)
    centre = [sum(c[k] for c in believed.cells) / n for k in range(3)]
    assert start == tuple(frame.position_m(centre))  # type: ignore[arg-type]  # the centroid
    pipeline = by_ns["pipeline", 0]
    assert mission.pipeline is not None
    assert list(pipeline.points) == [tuple(frame.position_m(c)) for c in mission.pipeline.waypoints]


def test_markers_draw_at_most_max_cells(mission: Mission, monkeypatch: pytest.MonkeyPatch) -> None:
    import auvplan.ros.core as core_module

    monkeypatch.setattr(core_module, "MAX_MARKER_CELLS", 100)
    model = mission.new_world_model()
    model.add_blocked((x, y, z) for x in range(30) for y in range(30) for z in range(30))
    (obstacles,) = [m for m in world_markers(model, _frame("map")) if m.ns == "obstacles"]
    assert len(obstacles.points) == 100
    assert obstacles.text == "26900 of 27000 blocked cells not drawn"


# ---------------------------------------------------------------------- the executive's check
def test_check_plan_is_each_primitives_own_check(mission: Mission) -> None:
    core = _core(mission)
    plan = core.initial_plan()
    assert core.plan is not None
    vehicle = mission.new_vehicle()
    assert vehicle.mode == Mode.OFF  # the check takes it as initialized, as the executive does
    model = mission.new_world_model()
    assert check_plan(core.plan, vehicle, model, 0, mission, core.task) is None
    vehicle.capabilities["imu"] = False
    problem = check_plan(core.plan, vehicle, model, 0, mission, core.task)
    assert problem == f"capability check failed for {plan.primitives[0]}: imu failed"
    vehicle.capabilities["imu"] = True
    vehicle.battery_wh = mission.reserve_wh  # nothing above the reserve
    problem = check_plan(core.plan, vehicle, model, 0, mission, core.task)
    assert problem is not None and "Wh with surfacing and reserve" in problem
    surface = Plan([make_primitive("emergencySurface")], "executive")
    assert check_plan(surface, vehicle, model, 0, mission, core.task) is None  # never checked


def test_core_replans_with_the_task_and_publishes_its_check(mission: Mission) -> None:
    core = _core(mission)
    core.initial_plan()
    core.apply_fault(FaultUpdate((("pressure_sensor", False),)))
    msg = core.replan("pressure_sensor failed")
    assert msg is not None and not msg.feasible and msg.source == "executive"
    assert msg.reason.startswith("capability check failed for ")
    assert msg.reason.endswith("pressure_sensor failed")


def test_a_task_without_replans_keeps_its_plan() -> None:
    """Whale tracking makes no plan after its initial one: a new battery charge or a
    replan request keeps the plan in force; a new course of the whale gives a new follow
    policy with it; a lost camera fails the capability check of the plan."""
    core = AdapterCore(load_mission("whale-p100"), NodeConfig("whale-p100"))
    first = core.initial_plan()
    core.apply_fault(FaultUpdate(battery_wh=1000.0))
    again = core.replan("battery at 1000.0 Wh")
    assert again is not None and again.feasible and again.primitives == first.primitives
    assert again.n_states == 0  # no adapter call: nothing to follow yet
    assert core.apply_perception(ObstaclePerception(((1, 1, 1),))) is None  # no replan
    cause = core.apply_perception(WhalePerception((12, 12, 10), 3))
    assert cause is not None
    follow = core.replan(cause)
    assert follow is not None and follow.primitives == first.primitives and follow.n_states > 0
    core.apply_fault(FaultUpdate((("camera", False),)))
    lost = core.replan("camera failed")
    assert lost is not None and not lost.feasible
    assert lost.reason.startswith("capability check failed for waitForTarget")


# ---------------------------------------------------------------------- perceptions in metres
# (frame, a local point's coordinates in that frame): the conventions written out here
TO_FRAME = {
    "map": lambda x, y, z: [x, y, -z],  # ENU: z up
    "map_ned": lambda x, y, z: [y, x, z],  # NED: x north, y east, z down
}


@pytest.mark.parametrize("frame_id", sorted(TO_FRAME))
def test_metric_obstacle_points_are_the_cells_that_contain_them(frame_id: str) -> None:
    frame = _frame(frame_id)
    to = TO_FRAME[frame_id]
    # 2.4 m off a 5 m cell's centre is still inside it; 2.6 m is in the next cell
    points = [to(19 * S + 2.4, 11 * S, 26 * S - 2.4), to(19 * S, 12 * S + 2.6, 26 * S)]
    msg = json.dumps({"type": "obstacle", "points": points})
    p = parse_perception(msg, frame=frame)
    assert p == ObstaclePerception(((19, 11, 26), (19, 13, 26)))


@pytest.mark.parametrize(
    ("frame_id", "current", "direction", "strength"),
    [
        ("map", [-1.2, 0.0, 0.0], (-1, 0, 0), 1.0),  # 1.2 m/s west: a full push a step
        ("map", [0.0, 0.3, 0.0], (0, 1, 0), 0.6),  # 0.3 m/s · 10 s / 5 m north
        ("map", [0.0, 0.0, 0.25], (0, 0, -1), 0.5),  # up in ENU is toward the surface
        ("map_ned", [0.3, 0.0, 0.0], (0, 1, 0), 0.6),  # NED x is north
        ("map_ned", [0.0, -0.4, 0.0], (-1, 0, 0), 0.8),  # NED -y is west
        ("map", [0.05, 0.0, 0.0], None, 0.0),  # 0.1 of a push: below FELT_STRENGTH, still
    ],
)
def test_metric_drift_current_is_the_push_felt(
    frame_id: str, current: list[float], direction: Any, strength: float
) -> None:
    frame = _frame(frame_id)
    to = TO_FRAME[frame_id]
    msg = {
        "type": "drift",
        "origin": to(10 * S, 5 * S, 27 * S),
        "position": to(9 * S + 1.0, 5 * S, 27 * S),
        "current_mps": current,
    }
    p = parse_perception(json.dumps(msg), frame=frame, step_seconds=10.0)
    assert isinstance(p, DriftPerception)
    assert (p.origin, p.cell, p.direction) == ((10, 5, 27), (9, 5, 27), direction)
    assert p.strength == pytest.approx(strength, abs=1e-12)


@given(
    cell=st.tuples(*[st.integers(0, 29)] * 3),
    step=st.sampled_from([(1, 0, 0), (0, -1, 0), (0, 0, 1), (0, 0, 0)]),
    direction=st.sampled_from([None, (1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, 0, -1)]),
    strength=st.floats(0.2, 1.0),
    frame_id=st.sampled_from(sorted(TO_FRAME)),
)
@settings(max_examples=60)
def test_metric_perceptions_read_back_as_written(
    cell: Any, step: Any, direction: Any, strength: float, frame_id: str
) -> None:
    frame = _frame(frame_id)
    end = tuple(min(29, max(0, c + d)) for c, d in zip(cell, step, strict=True))
    drift = DriftPerception(cell, end, direction, strength if direction else 0.0)  # type: ignore[arg-type]
    for p in (drift, ObstaclePerception((cell, end)), WhalePerception(cell, 7)):
        text = perception_to_json(p, frame, 10.0)  # type: ignore[arg-type]
        back = parse_perception(text, frame=frame, step_seconds=10.0)
        if isinstance(p, DriftPerception):
            assert isinstance(back, DriftPerception)
            assert (back.origin, back.cell, back.direction) == (p.origin, p.cell, p.direction)
            assert back.strength == pytest.approx(p.strength, rel=1e-9)
        else:
            assert back == (ObstaclePerception(tuple(dict.fromkeys(p.cells))) if isinstance(
                p, ObstaclePerception) else p)  # fmt: skip


D0 = {"type": "drift", "origin": [0, 0, -5], "position": [0, 0, -5]}
WRONG = [
    ({"type": "obstacle", "cells": [[1, 1, 1]]}, "missing field 'points' (the node's frame 'map'"),
    ({"type": "drift", "origin": [0, 0, 0], "cell": [1, 0, 0]}, "missing field 'position'"),
    ({"type": "whale", "cell": [1, 1, 1]}, "missing field 'position'"),
    ({"type": "obstacle", "points": [[0.0, 0.0, 10.0]]}, "[0.0, 0.0, 10.0] m in 'map' is outside"),
    ({"type": "obstacle", "points": [[0, float("nan"), -5]]}, "points[0] must be 3 finite"),
    ({"type": "obstacle", "points": [[1, 2]]}, "expected a point [x, y, z] in metres"),
    ({**D0, "current_mps": [25, 0, 0]}, "faster than 20 m/s"),
    ({**D0, "current_mps": "fast"}, "'current_mps' must be [vx, vy, vz]"),
    ({**D0, "position": [20, 0, -5], "current_mps": [0, 0, 0]}, "more than 2 cells from origin"),
]


@pytest.mark.parametrize(("data", "words"), WRONG)
def test_metric_perceptions_name_what_is_wrong(data: dict[str, Any], words: str) -> None:
    with pytest.raises(MessageError) as info:
        parse_perception(json.dumps(data), frame=_frame("map"))
    assert words in str(info.value)


def test_a_metric_drift_updates_the_core_with_its_strength(mission: Mission) -> None:
    """The node's world model takes a metric drift as the status monitor does a continuous
    step's: feel_current with the push and the strength felt."""
    core = _core(mission, "map")
    core.initial_plan()
    frame = core.frame
    msg = {
        "type": "drift",
        "origin": frame.position_m((10, 5, 27)),
        "position": frame.position_m((10, 5, 27)),
        "current_mps": [-0.3, 0.0, 0.0],
    }
    p = parse_perception(json.dumps(msg), frame=frame, step_seconds=mission.energy.step_seconds)
    cause = core.apply_perception(p)
    assert cause is not None and cause.startswith("deviation: drift [-1, 0, 0] felt")
    reference = mission.new_world_model()
    reference.feel_current((10, 5, 27), (10, 5, 27), (-1, 0, 0), 0.6)
    (cur,) = core.model.currents
    (ref,) = reference.currents
    assert cur.cells == ref.cells and cur.pushes == ref.pushes == {(10, 5, 27): pytest.approx(0.6)}


# ---------------------------------------------------------------------- a thruster loss
def test_a_speed_factor_fault_slows_the_nodes_plans(mission: Mission) -> None:
    """{"speed_factor": f} sets the vehicle's speed factor (a thruster loss) and replans;
    the adapter then plans forward moves at Δt / f, as in process."""
    from auvplan.ros.messages import fault_to_json, parse_fault

    update = parse_fault('{"speed_factor": 0.5}')
    assert update == FaultUpdate((), None, 0.5)
    assert parse_fault(fault_to_json(update)) == update
    for bad in ("1.5", "-0.1", '"slow"', "true", "NaN"):
        with pytest.raises(MessageError, match="'speed_factor' must be a number from 0 to 1"):
            parse_fault(f'{{"speed_factor": {bad}}}')
    core = _core(mission)
    core.initial_plan()
    cause = core.apply_fault(update)
    assert cause == "the thrusters left give 50% of the cruise speed"
    assert core.vehicle.speed_factor == 0.5 and core.apply_fault(update) is None
    msg = core.replan(cause)
    assert msg is not None and msg.feasible
    # the same replan in process, from a vehicle with the same speed factor
    from auvplan.adapter.adapter import MissionAdapter

    vehicle = mission.new_vehicle()
    vehicle.speed_factor = 0.5
    ref = MissionAdapter(mission, seed=mission.spec.seed).replan_pipeline(
        mission.new_world_model(), vehicle, 0, cause, 0
    )
    assert ref.plan is not None and msg.primitives == ref.plan.describe()
