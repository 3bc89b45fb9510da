"""The ROS node's JSON payloads and its core logic, without ROS (auvplan.ros.messages and
auvplan.ros.node.AdapterCore); the node over a real roscore is tests/test_ros.py."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from auvplan.errors import AuvplanError
from auvplan.mission.mission import load_mission
from auvplan.mission.primitives import Plan, PlannedStep, make_primitive
from auvplan.ros.config import PoseFrame
from auvplan.ros.messages import (
    MAX_CELLS,
    MAX_TEXT_CHARS,
    DriftPerception,
    FaultUpdate,
    MessageError,
    ObstaclePerception,
    PlanMessage,
    StatusMessage,
    WhalePerception,
    check_stamp,
    emergency_message,
    fault_to_json,
    heading_from_yaw,
    next_primitive_message,
    parse_fault,
    parse_perception,
    perception_to_json,
    plan_message,
    pose_to_state,
    yaw_of_heading,
)
from auvplan.ros.node import REASON_CHARS, AdapterCore, NodeConfig, WarnLimiter
from auvplan.world.frames import MapFrame
from auvplan.world.grid import Grid

GRID = Grid(30, 30, 30)
CAPS = ("camera", "imaging_sonar", "imu", "pressure_sensor", "thrusters")


# ---------------------------------------------------------------------- round trips
@pytest.mark.parametrize(
    "p",
    [
        ObstaclePerception(((19, 11, 26), (19, 12, 26))),
        DriftPerception((10, 5, 27), (9, 5, 27), (-1, 0, 0)),
        DriftPerception((10, 5, 27), (11, 5, 27), None),
        WhalePerception((12, 12, 10), 20),
        WhalePerception((12, 12, 10)),
    ],
)
def test_perception_round_trip(p: object) -> None:
    assert parse_perception(perception_to_json(p), GRID) == p  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "f",
    [
        FaultUpdate((("camera", False),)),
        FaultUpdate((("imaging_sonar", True),)),
        FaultUpdate(battery_wh=120.0),
        FaultUpdate((("camera", False),), 80.5),
    ],
)
def test_fault_round_trip(f: FaultUpdate) -> None:
    assert parse_fault(fault_to_json(f), CAPS) == f


def test_brief_examples_parse() -> None:
    obstacle = parse_perception('{"type": "obstacle", "cells": [[19,11,26],[19,11,26]]}', GRID)
    assert obstacle == ObstaclePerception(((19, 11, 26),))  # duplicates dropped
    drift = parse_perception(
        '{"type": "drift", "origin": [10,5,27], "cell": [10,5,27], "direction": [-1,0,0]}', GRID
    )
    assert drift == DriftPerception((10, 5, 27), (10, 5, 27), (-1, 0, 0))
    assert parse_fault('{"capability": "camera", "ok": false}', CAPS).capabilities == (
        ("camera", False),
    )
    assert parse_fault('{"battery_wh": 120}', CAPS).battery_wh == 120.0


def _plan() -> Plan:
    steps = [PlannedStep(0, (3, 2, 0), 1), PlannedStep(5, (3, 2, 1), 1)]
    return Plan(
        [
            make_primitive("goto", {"x": 3, "y": 2}, steps[:1]),
            make_primitive("trackPipeline", {"to": (8, 22, 27)}, steps[1:], "imaging_sonar"),
            make_primitive("surface"),
        ],
        source="adapter",
    )


def test_plan_message_round_trip_and_content() -> None:
    msg = plan_message(_plan(), 3, "camera failed", 12, sensor="imaging_sonar", phase=1)
    text = msg.to_json()
    back = PlanMessage.from_json(text)
    assert back == msg
    data = json.loads(text)
    assert data["primitives"] == [
        "goto(x=3, y=2)",
        "trackPipeline(to=(8, 22, 27), sensor=imaging_sonar)",
        "surface()",
    ]
    track = data["primitives_detail"][1]
    assert track["sensor"] == "imaging_sonar"
    assert track["params"] == {"to": [8, 22, 27]}
    assert "imaging_sonar" in track["needs"]
    assert track["steps"] == [{"action": "down", "cell": [3, 2, 1], "heading": "E"}]
    for key in ("seq", "cause", "step", "feasible", "reason", "seconds", "n_states", "algorithm"):
        assert key in data
    nxt = next_primitive_message(msg)
    assert nxt["seq"] == 3 and nxt["name"] == "goto" and nxt["params"] == {"x": 3, "y": 2}


def test_emergency_message() -> None:
    msg = emergency_message(4, "imaging_sonar failed", 30, "no working means")
    assert msg.feasible is False
    assert msg.primitives == ["emergencySurface()"]
    assert msg.reason == "no working means"
    assert "emergencySurface()" in msg.summary() and "no working means" in msg.summary()
    assert next_primitive_message(msg)["name"] == "emergencySurface"


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ('{"seq": 1}', "missing field 'cause'"),
        (
            '{"seq": "1", "cause": "", "step": 0, "primitives": [], '
            '"primitives_detail": [], "feasible": true}',
            "'seq' must be int",
        ),
        (
            '{"seq": 1, "cause": "", "step": 0, "primitives": [1], '
            '"primitives_detail": [], "feasible": true}',
            "array of strings",
        ),
        ('{"seq": 1, "bogus": 2}', "unknown field(s) bogus"),
        ("[1, 2]", "expected a JSON object, got an array"),
    ],
)
def test_plan_from_json_rejects(text: str, words: str) -> None:
    with pytest.raises(MessageError, match=_re(words)):
        PlanMessage.from_json(text)


def _re(words: str) -> str:
    import re

    return re.escape(words)


# ---------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("not json", "perception: not JSON"),
        ("", "perception: not JSON"),
        ("[1, 2, 3]", "expected a JSON object, got an array"),
        ('"obstacle"', "expected a JSON object, got a string"),
        ("{}", "missing field 'type'"),
        ('{"type": "kraken"}', "unknown type 'kraken'"),
        ('{"type": 3}', "unknown type 3"),
        ('{"type": "obstacle"}', "perception obstacle: missing field 'cells'"),
        ('{"type": "obstacle", "cells": []}', "'cells' must be a non-empty array"),
        ('{"type": "obstacle", "cells": [19, 11, 26]}', "cells[0]: expected a cell"),
        ('{"type": "obstacle", "cells": [[19, 11]]}', "cells[0]: expected a cell"),
        ('{"type": "obstacle", "cells": [[19, 11, 2.5]]}', "cells[0]: expected a cell"),
        ('{"type": "obstacle", "cells": [[1, 1, true]]}', "cells[0]: expected a cell"),
        (
            '{"type": "obstacle", "cells": [[1,1,1], [30, 0, 0]]}',
            "cells[1]: cell [30, 0, 0] is outside the world",
        ),
        ('{"type": "obstacle", "cells": [[-1, 0, 0]]}', "outside the world"),
        ('{"type": "drift", "cell": [1,1,1], "direction": null}', "missing field 'origin'"),
        ('{"type": "drift", "origin": [1,1,1], "direction": null}', "missing field 'cell'"),
        ('{"type": "drift", "origin": [1,1,1], "cell": [1,1,1]}', "missing field 'direction'"),
        (
            '{"type": "drift", "origin": [1,1,1], "cell": [1,1,1], "direction": [1,1,0]}',
            "not a unit axis vector",
        ),
        (
            '{"type": "drift", "origin": [1,1,1], "cell": [1,1,1], "direction": "west"}',
            "direction: expected a cell",
        ),
        ('{"type": "whale"}', "perception whale: missing field 'cell'"),
        ('{"type": "whale", "cell": [1,1,1], "step": -1}', "'step' must be an integer >= 0"),
        ('{"type": "whale", "cell": [1,1,1], "step": "20"}', "'step' must be an integer >= 0"),
        ('{"type": "whale", "cell": [1,1,99]}', "outside the world"),
    ],
)
def test_perception_rejects(text: str, words: str) -> None:
    with pytest.raises(MessageError, match=_re(words)):
        parse_perception(text, GRID)


def test_perception_without_grid_skips_bounds() -> None:
    assert parse_perception('{"type": "whale", "cell": [99, 0, 0]}') == WhalePerception((99, 0, 0))


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("{{", "faults: not JSON"),
        ("42", "expected a JSON object, got a number"),
        ("null", "expected a JSON object, got null"),
        ("{}", 'expected {"capability": NAME'),
        ('{"battery": 1}', 'expected {"capability": NAME'),
        ('{"capability": "camera"}', "missing field 'ok'"),
        ('{"ok": false}', "missing field 'capability'"),
        ('{"capability": "camera", "ok": "no"}', "'ok' must be true or false"),
        ('{"capability": "camera", "ok": 0}', "'ok' must be true or false"),
        ('{"capability": 7, "ok": false}', "'capability' must be a non-empty string"),
        ('{"capability": "warp_drive", "ok": false}', "unknown capability 'warp_drive'"),
        ('{"battery_wh": -5}', "'battery_wh' must be a number >= 0"),
        ('{"battery_wh": "full"}', "'battery_wh' must be a number >= 0"),
        ('{"battery_wh": true}', "'battery_wh' must be a number >= 0"),
        ('{"battery_wh": NaN}', "'battery_wh' must be a number >= 0"),
        ('{"battery_wh": Infinity}', "'battery_wh' must be a number >= 0"),
    ],
)
def test_fault_rejects(text: str, words: str) -> None:
    with pytest.raises(MessageError, match=_re(words)):
        parse_fault(text, CAPS)


def test_message_error_is_a_user_error() -> None:
    assert issubclass(MessageError, AuvplanError)


# ---------------------------------------------------------------------- pose
@pytest.mark.parametrize(
    ("yaw", "heading"),
    [
        (0.0, 1),
        (math.pi / 2, 0),
        (math.pi, 3),
        (-math.pi, 3),
        (-math.pi / 2, 2),
        (0.7, 1),
        (0.8, 0),
        (2 * math.pi, 1),
        (-0.1, 1),
    ],
)
def test_heading_from_yaw(yaw: float, heading: int) -> None:
    assert heading_from_yaw(yaw) == heading


@pytest.mark.parametrize("heading", range(4))
def test_yaw_of_heading_inverse(heading: int) -> None:
    assert heading_from_yaw(yaw_of_heading(heading)) == heading


def test_pose_to_state() -> None:
    s = math.sqrt(0.5)
    assert pose_to_state((5.2, 4.6, 27.4), (0, 0, s, s), GRID) == ((5, 5, 27), 0)
    assert pose_to_state((1, 2, 3), (0, 0, 0, 1), GRID, "grid", "grid") == ((1, 2, 3), 1)
    assert pose_to_state((1, 2, 3), (0, 0, 0, 1), GRID, "", "grid") == ((1, 2, 3), 1)


@pytest.mark.parametrize(
    ("position", "orientation", "frame", "words"),
    [
        ((30.0, 0, 0), (0, 0, 0, 1), "", "outside the world"),
        ((0, -0.6, 0), (0, 0, 0, 1), "", "outside the world"),
        ((math.nan, 0, 0), (0, 0, 0, 1), "", "position must be 3 finite numbers"),
        ((0, 0, 0), (0, 0, 0, 0), "", "zero quaternion"),
        ((0, 0, 0), (0, 0, math.inf, 1), "", "orientation must be 4 finite numbers"),
        ((0, 0, 0), (0, 0, 0, 1), "map", "frame_id 'map' is not the node's frame 'grid'"),
    ],
)
def test_pose_rejects(
    position: tuple[float, ...], orientation: tuple[float, ...], frame: str, words: str
) -> None:
    with pytest.raises(MessageError, match=_re(words)):
        pose_to_state(position, orientation, GRID, frame, "grid")


# ---------------------------------------------------------------------- the core
@pytest.fixture
def core() -> AdapterCore:
    return AdapterCore(
        load_mission("pipeline-nominal"), NodeConfig("pipeline-nominal", latency_budget_s=30.0)
    )


def _replan(core: AdapterCore, cause: str) -> PlanMessage:
    msg = core.replan(cause)
    assert msg is not None
    return msg


def test_core_initial_plan_and_status(core: AdapterCore) -> None:
    plans: list[PlanMessage] = []
    statuses: list[StatusMessage] = []
    core.on_plan, core.on_status = plans.append, statuses.append
    msg = core.initial_plan()
    assert msg.seq == 1 and msg.feasible and msg.cause == "initial plan"
    assert msg.sensor == "camera" and msg.n_states > 0 and msg.algorithm == "value_iteration"
    assert any(p.startswith("trackPipeline(") for p in msg.primitives)
    assert plans == [msg]
    status = StatusMessage.from_json(statuses[-1].to_json())
    assert status.mode == "ready" and status.plan_seq == 1 and not status.emergency
    assert status.last_replan is not None and status.last_replan["cause"] == "initial plan"


def test_core_camera_then_sonar_loss(core: AdapterCore) -> None:
    core.initial_plan()
    assert core.apply_fault(FaultUpdate((("camera", False),))) == "camera failed"
    assert core.apply_fault(FaultUpdate((("camera", False),))) is None  # no change
    sonar = _replan(core, "camera failed")
    assert sonar.feasible and sonar.sensor == "imaging_sonar"
    track = next(d for d in sonar.primitives_detail if d["name"] == "trackPipeline")
    assert track["sensor"] == "imaging_sonar"
    core.apply_fault(FaultUpdate((("imaging_sonar", False),)))
    final = _replan(core, "imaging_sonar failed")
    assert not final.feasible and final.primitives == ["emergencySurface()"]
    assert "camera" in final.reason and "imaging_sonar" in final.reason
    assert core.status().mode == "emergency" and core.status().emergency
    assert core.replan("replan requested") is None  # the emergency surface stands
    assert core.seq == 3


def test_core_lost_imu_fails_the_capability_check(core: AdapterCore) -> None:
    core.initial_plan()
    core.apply_fault(FaultUpdate((("imu", False),)))
    msg = _replan(core, "imu failed")
    assert not msg.feasible and "imu" in msg.reason


def test_core_battery_too_low(core: AdapterCore) -> None:
    core.initial_plan()
    assert core.apply_fault(FaultUpdate(battery_wh=160.0)) == "battery at 160.0 Wh"
    msg = _replan(core, "battery at 160.0 Wh")
    assert not msg.feasible and "Wh" in msg.reason


def test_core_obstacle_only_replans_when_on_path(core: AdapterCore) -> None:
    first = core.initial_plan()
    path = [tuple(s["cell"]) for d in first.primitives_detail for s in d["steps"]]
    off_path = (29, 29, 29)
    assert off_path not in path
    assert core.apply_perception(ObstaclePerception((off_path,))) is None
    assert off_path in core.model.blocked
    blocked = path[len(path) // 2]
    cause = core.apply_perception(ObstaclePerception((blocked,)))
    assert cause is not None and "obstacle detected on the planned path" in cause
    assert core.apply_perception(ObstaclePerception((blocked,))) is None  # already known
    msg = _replan(core, cause)
    assert msg.feasible
    new_path = [tuple(s["cell"]) for d in msg.primitives_detail for s in d["steps"]]
    assert blocked not in new_path


def test_core_drift_replans_from_where_the_vehicle_is(core: AdapterCore) -> None:
    core.initial_plan()
    assert core.apply_perception(DriftPerception((4, 2, 0), (4, 2, 0), None)) is None
    cause = core.apply_perception(DriftPerception((4, 2, 3), (3, 2, 3), (-1, 0, 0)))
    assert cause is not None and "drift [-1, 0, 0]" in cause
    assert core.vehicle.cell == (3, 2, 3)
    assert core.model.currents and core.model.currents[0].direction == (-1, 0, 0)
    msg = _replan(core, cause)
    assert msg.feasible
    first_step = msg.primitives_detail[0]["steps"][0]["cell"]
    assert max(abs(a - b) for a, b in zip(first_step, (3, 2, 3), strict=True)) <= 1


def test_core_pose_advances_phase_and_finishes(core: AdapterCore) -> None:
    core.initial_plan()
    assert core.apply_pose((5, 5, 27), 1) is True  # the pipeline's entrance
    assert core.phase == 1 and core.step == 1
    assert core.apply_pose((5, 5, 27), 0) is False  # the same cell: no step, no phase
    p = core.mission.pipeline
    assert p is not None
    for leg, seg in enumerate(p.segments, start=2):  # each leg's end reached in turn
        assert core.apply_pose(seg.end, 1) is True and core.phase == leg
    assert core.phase == core.n_phases == core.status().phase  # every leg inspected
    msg = _replan(core, "replan requested")
    assert msg.feasible and msg.primitives == ["surface()"]
    assert core.status().mode == "done"


def test_core_algorithm_override() -> None:
    from auvplan.ros.node import NodeConfig, configured_mission

    m = configured_mission(NodeConfig("pipeline-nominal", algorithm="policy_iteration"))
    assert m.spec.adapter.algorithm == "policy_iteration"
    assert configured_mission(NodeConfig("pipeline-nominal")).spec.adapter.algorithm == (
        "value_iteration"
    )


def test_core_whale_mission() -> None:
    c = AdapterCore(load_mission("whale-p100"), NodeConfig("whale-p100"))
    first = c.initial_plan()
    assert first.feasible and "followTarget()" in first.primitives
    cause = c.apply_perception(WhalePerception((12, 12, 10), 3))
    assert cause is not None and "whale perceived" in cause
    msg = _replan(c, cause)
    assert msg.feasible and msg.n_states > 0  # the follow policy's model
    assert c.apply_perception(WhalePerception((12, 12, 10), 4)) is None  # same course
    assert c.apply_perception(WhalePerception((14, 12, 10), 6)) is not None  # now moving +x
    c.apply_fault(FaultUpdate((("camera", False),)))
    lost = _replan(c, "camera failed")
    assert not lost.feasible and "camera" in lost.reason


@pytest.mark.parametrize(
    ("raw", "words"),
    [
        ({}, "no mission"),
        ({"mission": ""}, "no mission"),
        ({"mission": "x", "algorithm": "magic"}, "~algorithm: unknown algorithm 'magic'"),
        ({"mission": "x", "latency_budget_s": 0}, "~latency_budget_s must be a number > 0"),
        ({"mission": "x", "latency_budget_s": "fast"}, "~latency_budget_s must be"),
        ({"mission": "x", "frame_id": 3}, "~frame_id must be a string"),
        ({"mission": ["x"]}, "~mission must be"),
    ],
)
def test_config_rejects(raw: dict[str, object], words: str) -> None:
    from auvplan.ros.node import check_config

    with pytest.raises(AuvplanError, match=_re(words)):
        check_config(raw)


def test_config_defaults() -> None:
    from auvplan.ros.node import check_config

    c = check_config({"mission": "pipeline-nominal", "latency_budget_s": 5})
    assert (c.mission, c.algorithm, c.latency_budget_s, c.frame_id) == (
        "pipeline-nominal",
        None,
        5.0,
        "grid",
    )


def test_modules_import_without_rospy() -> None:
    """No module of auvplan.ros imports a ROS module: the wiring loads rospy only when the
    node runs."""
    code = (
        "import sys; import auvplan.ros.messages, auvplan.ros.node, auvplan.ros.cli, "
        "auvplan.ros.config, auvplan.ros.core, auvplan.ros.wiring, auvplan.ros.lifecycle; "
        "bad = [m for m in sys.modules if m.split('.')[0] in "
        "('rospy', 'rosgraph', 'std_msgs', 'geometry_msgs', 'nav_msgs', 'std_srvs', "
        "'visualization_msgs')]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr


# ---------------------------------------------------------------------- hostile input
HOSTILE = [
    ("x" * (MAX_TEXT_CHARS + 1), f"more than {MAX_TEXT_CHARS}"),
    ('{"type": "obstacle", "cells": [[1, 2, 3]], "note": "\ufffd"}', "not valid UTF-8"),
    ("[" * 100_000, "not JSON"),
    ('{"a": ' * 5_000 + "1" + "}" * 5_000, "not JSON"),
    ('{"type": "whale", "cell": [1, 1, 1], "step": ' + "9" * 5_000 + "}", "not JSON"),
]


@pytest.mark.parametrize(("text", "words"), HOSTILE)
def test_hostile_text_is_rejected_on_both_json_topics(text: str, words: str) -> None:
    for parse in (lambda t: parse_perception(t, GRID), lambda t: parse_fault(t, CAPS, 1500.0)):
        with pytest.raises(MessageError, match=_re(words)) as info:
            parse(text)
        assert len(str(info.value)) < 400  # the message never quotes the whole text


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ('{"type": "x' + "y" * 100_000 + '"}', "unknown type 'xyyy"),
        ('{"type": ["obstacle"]}', "unknown type ['obstacle']"),
        ('{"type": "obstacle", "cells": ' + "[" * 600 + "]" * 600 + "}", "cells[0]"),
        ('{"type": "obstacle", "cells": [[1, 2, ' + "9" * 4_000 + "]]}", "outside the world"),
        (
            '{"type": "obstacle", "cells": [' + "[1,2,3]," * MAX_CELLS + "[1,2,3]]}",
            f"more than {MAX_CELLS}",
        ),
        (
            '{"type": "drift", "origin": [1,1,1], "cell": [1,3,2], "direction": [0,1,0]}',
            "more than 2 cells from origin [1, 1, 1]",
        ),
        ('{"type": "whale", "cell": [1,1,1], "step": 10000001}', "is more than 10000000"),
    ],
)
def test_hostile_perception_is_rejected_briefly(text: str, words: str) -> None:
    with pytest.raises(MessageError, match=_re(words)) as info:
        parse_perception(text, GRID)
    assert len(str(info.value)) < 400


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ('{"battery_wh": 1500.5}', "'battery_wh' 1500.5 exceeds the battery capacity 1500.0 Wh"),
        ('{"battery_wh": 1e308}', "exceeds the battery capacity"),
        ('{"battery_wh": ' + "9" * 400 + "}", "'battery_wh' must be a number >= 0"),
        ('{"battery_wh": 1e999}', "'battery_wh' must be a number >= 0"),
        ('{"capability": "camera", "ok": true, "battery_wh": -1}', "'battery_wh' must be"),
        ('{"capability": "' + "z" * 100_000 + '", "ok": true}', "unknown capability 'zzz"),
    ],
)
def test_hostile_fault_is_rejected_briefly(text: str, words: str) -> None:
    with pytest.raises(MessageError, match=_re(words)) as info:
        parse_fault(text, CAPS, 1500.0)
    assert len(str(info.value)) < 400


def test_drift_within_one_move_and_one_push_is_accepted() -> None:
    text = '{"type": "drift", "origin": [1,1,1], "cell": [1,3,1], "direction": [0,1,0]}'
    assert parse_perception(text, GRID) == DriftPerception((1, 1, 1), (1, 3, 1), (0, 1, 0))


JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=20),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner),
    max_leaves=20,
)
PERCEPTION_KEYS = st.sampled_from(["type", "cells", "origin", "cell", "direction", "step"])
TYPES = st.sampled_from(["obstacle", "drift", "whale"]) | JSON_VALUES


@settings(max_examples=300, deadline=None)
@given(
    st.fixed_dictionaries({"type": TYPES}, optional={}).flatmap(
        lambda d: st.dictionaries(PERCEPTION_KEYS, JSON_VALUES).map(lambda e: {**e, **d})
    )
)
def test_any_perception_json_is_parsed_or_rejected(data: dict[str, object]) -> None:
    try:
        p = parse_perception(json.dumps(data), GRID)
    except MessageError as exc:
        assert len(str(exc)) < 400
        return
    cells = p.cells if isinstance(p, ObstaclePerception) else (p.cell,)
    assert all(GRID.contains(c) for c in cells)


METRIC = PoseFrame("map", MapFrame(5.0, (30, 30, 30)))
METRIC_KEYS = st.sampled_from(["type", "points", "origin", "position", "current_mps", "step"])
POINTS = st.lists(st.floats(-200.0, 200.0) | st.integers(-200, 200), min_size=3, max_size=3)
METRIC_VALUES = JSON_VALUES | POINTS | st.lists(POINTS, max_size=3)


@settings(max_examples=300, deadline=None)
@given(
    st.fixed_dictionaries({"type": TYPES}, optional={}).flatmap(
        lambda d: st.dictionaries(METRIC_KEYS, METRIC_VALUES).map(lambda e: {**e, **d})
    )
)
def test_any_metric_perception_json_is_parsed_or_rejected(data: dict[str, object]) -> None:
    """In a metric frame too: a perception is read onto the map, or rejected briefly."""
    try:
        p = parse_perception(json.dumps(data), GRID, METRIC)
    except MessageError as exc:
        assert len(str(exc)) < 400
        return
    cells = p.cells if isinstance(p, ObstaclePerception) else (p.cell,)
    assert all(GRID.contains(c) for c in cells)


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ('{"type": "obstacle", "points": [[1e308, 0, -5]]}', "is outside the world"),
        ('{"type": "obstacle", "points": [[1, 2, ' + "9" * 4_000 + "]]}", "3 finite numbers"),
        (
            '{"type": "obstacle", "points": [' + "[1,2,-3]," * MAX_CELLS + "[1,2,-3]]}",
            f"{MAX_CELLS + 1} points, more than {MAX_CELLS}",
        ),
        (
            '{"type": "drift", "origin": [0,0,-5], "position": [0,0,-5], '
            '"current_mps": [0,0,1e308]}',
            "faster than 20 m/s",
        ),
    ],
)
def test_hostile_metric_perception_is_rejected_briefly(text: str, words: str) -> None:
    with pytest.raises(MessageError, match=_re(words)) as info:
        parse_perception(text, GRID, METRIC)
    assert len(str(info.value)) < 400


@settings(max_examples=300, deadline=None)
@given(
    st.dictionaries(
        st.sampled_from(["capability", "ok", "battery_wh"]),
        JSON_VALUES | st.sampled_from(CAPS),
    )
)
def test_any_fault_json_is_parsed_or_rejected(data: dict[str, object]) -> None:
    try:
        f = parse_fault(json.dumps(data), CAPS, 1500.0)
    except MessageError as exc:
        assert len(str(exc)) < 400
        return
    assert all(name in CAPS for name, _ in f.capabilities)
    assert f.battery_wh is None or 0 <= f.battery_wh <= 1500.0


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(), min_size=3, max_size=3), st.lists(st.floats(), min_size=4, max_size=4))
def test_any_pose_is_a_cell_inside_the_grid_or_rejected(
    position: list[float], orientation: list[float]
) -> None:
    try:
        cell, heading = pose_to_state(position, orientation, GRID)
    except MessageError as exc:
        assert len(str(exc)) < 400
        return
    assert GRID.contains(cell) and heading in range(4)


def test_pose_with_a_huge_quaternion_has_a_heading() -> None:
    big = 1e300
    assert pose_to_state((1, 1, 1), (0, 0, big, big), GRID) == ((1, 1, 1), 0)  # yaw 90: N
    assert pose_to_state((1, 1, 1), (0, 0, -1e-3, 1e-3), GRID)[1] == 2  # yaw -90: S
    with pytest.raises(MessageError, match="zero quaternion"):
        pose_to_state((1, 1, 1), (0, 0, -1e-300, 1e-300), GRID)


def test_check_stamp() -> None:
    assert check_stamp(0.0, 100.0) == 0.0  # no stamp
    assert check_stamp(105.0, 100.0) == 105.0  # within MAX_FUTURE_S
    assert check_stamp(5_000.0, 0.0) == 5_000.0  # the clock does not run yet
    with pytest.raises(MessageError, match=_re("3600.0 s ahead of the node's clock")):
        check_stamp(3_700.0, 100.0, "odom")
    with pytest.raises(MessageError, match="is not a time"):
        check_stamp(math.nan, 100.0)


# ---------------------------------------------------------------------- the core under abuse
def test_core_rejects_a_pose_older_than_the_newest(core: AdapterCore) -> None:
    core.apply_pose((4, 3, 2), 0, stamp=100.0)
    with pytest.raises(MessageError, match=_re("stamp 99.500 is older than the newest pose's")):
        core.apply_pose((9, 9, 9), 1, stamp=99.5, where="odom")
    assert (core.vehicle.cell, core.vehicle.heading, core.step) == ((4, 3, 2), 0, 1)
    core.apply_pose((4, 3, 3), 1)  # unstamped: always taken
    core.apply_pose((4, 3, 4), 1, stamp=100.0)  # the same stamp again: taken
    assert core.vehicle.cell == (4, 3, 4)


def test_core_rejects_a_whale_sighting_out_of_order() -> None:
    c = AdapterCore(load_mission("whale-p100"), NodeConfig("whale-p100"))
    c.apply_perception(WhalePerception((12, 12, 10), 6))
    with pytest.raises(MessageError, match=_re("step 3 is before the last sighting's step 6")):
        c.apply_perception(WhalePerception((20, 12, 10), 3))
    assert c.model.whale is not None and c.model.whale.sightings == [((12, 12, 10), 6)]
    assert c.step == 6


def test_core_status_counts_inputs_and_blocked_cells(core: AdapterCore) -> None:
    core.apply_perception(ObstaclePerception(((29, 29, 29), (28, 29, 29))))
    core.inputs.accepted("~perception")
    core.inputs.rejected("~faults", "faults: missing field 'ok' " + "x" * 1_000)
    status = StatusMessage.from_json(core.status().to_json())
    assert status.blocked_cells == 2
    assert status.inputs["~perception"] == {"accepted": 1, "rejected": 0, "last_error": ""}
    faults = status.inputs["~faults"]
    assert faults["rejected"] == 1 and faults["last_error"].startswith("faults: missing field")
    assert len(faults["last_error"]) == REASON_CHARS
    assert set(status.inputs) == {"~pose", "~odom", "~perception", "~faults"}


def test_warn_limiter_lets_a_burst_through_then_one_per_period() -> None:
    now = [0.0]
    limiter = WarnLimiter(burst=3, period=5.0, clock=lambda: now[0])
    assert [limiter.allow("~faults") for _ in range(5)] == [0, 0, 0, None, None]
    assert limiter.allow("~pose") == 0  # each topic has its own budget
    now[0] = 4.9
    assert limiter.allow("~faults") is None
    now[0] = 5.1
    assert limiter.allow("~faults") == 3  # three were held back
    assert limiter.allow("~faults") is None
    now[0] = 100.0
    assert [limiter.allow("~faults") for _ in range(4)] == [1, 0, 0, None]  # refilled to 3


def test_core_replans_while_other_threads_apply_inputs(core: AdapterCore) -> None:
    """The service's replan finishes while callbacks update the state from other threads."""
    import threading

    core.initial_plan()
    stop = threading.Event()

    def hammer() -> None:
        i = 0
        while not stop.is_set():
            core.apply_pose((4, 3, 2 + i % 2), i % 4)
            core.apply_fault(FaultUpdate(battery_wh=1400.0 + i % 2))
            core.status()
            i += 1

    threads = [threading.Thread(target=hammer, daemon=True) for _ in range(3)]
    for t in threads:
        t.start()
    try:
        msgs = [core.replan("replan requested") for _ in range(3)]
    finally:
        stop.set()
        for t in threads:
            t.join(10.0)
    assert all(m is not None and m.feasible for m in msgs)
    assert [m.seq for m in msgs if m is not None] == [2, 3, 4]
    assert core.status().mode == "ready"
