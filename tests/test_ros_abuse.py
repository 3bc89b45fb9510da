"""The ROS node under abuse: thousands of malformed and hostile messages on every input topic.

A node runs the pipeline-nominal mission over a real roscore (the fixtures of
tests/test_ros.py). The test sends it a few valid messages, then at least ABUSE_PER_TOPIC
hostile ones on each of ~pose, ~odom, ~perception and ~faults (bad JSON, wrong types, huge
arrays and strings, NaN and infinite numbers, cells outside the grid, unknown capabilities,
impossible battery charges, stale stamps and steps, deep nesting, bytes that are not UTF-8),
calls ~replan while the abuse arrives, then sends a few valid messages more. Every hostile
message must be rejected, counted in ~status `inputs`, and change nothing: the pose, the
blocked cells, the capabilities and the battery in ~status are exactly those of the valid
messages, and ~replan still answers with a valid plan.

The messages go in bursts of ROUND per topic, below the node's inbound queue (rospy drops the
oldest messages of a full queue), and each burst is drained (~status counts all of it)
before the next, so every message sent is handled and the counts are exact.
"""

from __future__ import annotations

import io
import json
import math
import struct
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from test_ros import (  # the session fixtures are shared with test_ros.py (see its _once)
    MISSION,
    STARTUP_TIMEOUT,
    Listener,
    NodeProcess,
    _call,
    listeners,
    ros_master,
    rospy_client,
    start_node,
)

__all__ = ["listeners", "ros_master", "rospy_client", "start_node"]  # fixtures, used by name

pytestmark = [
    pytest.mark.ros,
    pytest.mark.filterwarnings("ignore:notifyAll\\(\\) is deprecated:DeprecationWarning"),
]

ABUSE_PER_TOPIC = 1000
ROUND = 90  # messages per topic per burst: the node's inbound queues hold 100
TOPICS = ("~pose", "~odom", "~perception", "~faults")
DRAIN_TIMEOUT = 60.0  # one burst handled and counted in ~status (huge messages included)
HUGE = 10_000_000  # characters of the largest strings sent
GRID_MAX = 29  # the pipeline missions' world is 30 x 30 x 30


# ---------------------------------------------------------------------- raw messages
class Raw:
    """A message of a ROS type whose serialized bytes are given: what no well-behaved
    publisher sends (strings that are not UTF-8). rospy publishes any object with the
    type's md5sum and a serialize method."""

    _has_header = False

    def __init__(self, kind: Any, raw: bytes) -> None:
        self._md5sum = kind._md5sum
        self._type = kind._type
        self.raw = raw

    def serialize(self, buff: io.BytesIO) -> None:
        buff.write(self.raw)


def _string(payload: bytes | str) -> Raw:
    from std_msgs.msg import String

    data = payload.encode() if isinstance(payload, str) else payload
    return Raw(String, struct.pack("<I", len(data)) + data)


def _serialized(msg: Any) -> bytes:
    buff = io.BytesIO()
    msg.serialize(buff)
    return buff.getvalue()


def _quaternion(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def _pose(
    kind: str,
    position: tuple[float, float, float],
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0),
    stamp: float = 0.0,
    frame: str | bytes = "grid",
) -> Any:
    """A PoseStamped (kind "~pose") or an Odometry ("~odom"); a bytes frame is sent raw."""
    import rospy
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Odometry

    msg = PoseStamped() if kind == "~pose" else Odometry()
    pose = msg.pose if kind == "~pose" else msg.pose.pose
    pose.position.x, pose.position.y, pose.position.z = position
    o = pose.orientation
    o.x, o.y, o.z, o.w = orientation
    msg.header.stamp = rospy.Time.from_sec(stamp) if stamp > 0 else rospy.Time()
    if isinstance(frame, str):
        msg.header.frame_id = frame
        return msg
    marker = "\x01" * len(frame)
    msg.header.frame_id = marker
    body = _serialized(msg).replace(marker.encode(), frame, 1)
    return Raw(type(msg), body)


# ---------------------------------------------------------------------- the abuse
def _cycle(makers: list[Callable[[int], Any]], n: int) -> list[Any]:
    return [makers[i % len(makers)](i) for i in range(n)]


def _nested(depth: int) -> bytes:
    return b'{"type": "obstacle", "cells": [' + b"[" * depth + b"]" * depth + b"]}"


def _common_json(i: int) -> list[bytes]:
    """Hostile texts any JSON topic must reject (i varies them)."""
    return [
        f"not json {i}".encode(),
        b"",
        b"{",
        f"[{i}, 2, 3]".encode(),
        f'"text {i}"'.encode(),
        str(i).encode(),
        b"null",
        b"true",
        b"\xff\xfe\xfd",
        b'{"type": "obst\xc3acle", "capability": "cam\xe9ra", "ok": false}',
        b"[" * (100_000 + i),
        b'{"a": ' * 5_000 + b"1" + b"}" * 5_000,
        _nested(600),
        b'{"battery_wh": ' + b"9" * 5_000 + b', "type": "whale", "cell": [1, 1, 1]}',
        b'{"type": "obstacle", "cells": [[1, 2, 3]]}' + b"\x80",
    ]


def _perception_makers(whale_step: int) -> list[Callable[[int], bytes]]:
    def js(data: Callable[[int], Any]) -> Callable[[int], bytes]:
        return lambda i: json.dumps(data(i)).encode()

    def obstacle(cells: Callable[[int], Any]) -> Callable[[int], bytes]:
        return js(lambda i: {"type": "obstacle", "cells": cells(i)})

    def drift(**fields: Any) -> Callable[[int], bytes]:
        base = {"type": "drift", "origin": [5, 5, 5], "cell": [5, 5, 6], "direction": None}
        return js(lambda i: {**base, **fields})

    def whale(step: Callable[[int], Any], cell: Any = (10, 10, 10)) -> Callable[[int], bytes]:
        return js(lambda i: {"type": "whale", "cell": list(cell), "step": step(i)})

    return [
        js(lambda i: {}),
        js(lambda i: {"type": f"kraken{i}"}),
        js(lambda i: {"type": i}),
        js(lambda i: {"type": ["obstacle"]}),
        js(lambda i: {"type": None, "cells": [[1, 2, 3]]}),
        js(lambda i: {"type": "obstacle"}),
        obstacle(lambda i: "x" * (i % 50)),
        obstacle(lambda i: []),
        obstacle(lambda i: {"0": [1, 2, 3]}),
        obstacle(lambda i: [1, 2, 3]),
        obstacle(lambda i: [[1, 2]]),
        obstacle(lambda i: [[1, 2, 3, i]]),
        obstacle(lambda i: [[1.5, 2, 3]]),
        obstacle(lambda i: [[1, 2, True]]),
        obstacle(lambda i: [["1", "2", "3"]]),
        obstacle(lambda i: [[1, 2, math.nan]]),
        obstacle(lambda i: [[1, 2, math.inf]]),
        obstacle(lambda i: [[GRID_MAX + 1 + i, 0, 0]]),
        obstacle(lambda i: [[0, -1 - i, 0]]),
        obstacle(lambda i: [[0, 0, 10**30 + i]]),
        obstacle(lambda i: [[7, 7, 7], [8, 8, 8], [8, 8, GRID_MAX + 1]]),  # all or nothing
        drift(origin=[5, 5]),
        drift(cell=None),
        drift(direction=[1, 1, 0]),
        drift(direction=[2, 0, 0]),
        drift(direction="west"),
        drift(origin=[5, 5, GRID_MAX + 1]),
        drift(cell=[9, 9, 9]),  # 12 cells from its origin in one step
        js(lambda i: {"type": "drift", "origin": [5, 5, 5], "cell": [5, 5, 6]}),
        whale(lambda i: -1 - i),
        whale(lambda i: str(i)),
        whale(lambda i: 1.5),
        whale(lambda i: True),
        whale(lambda i: 10**12 + i),
        whale(lambda i: i % whale_step),  # before the last sighting: out of order
        whale(lambda i: whale_step + 1, cell=(10, 10, GRID_MAX + 1)),
        js(lambda i: {"type": "whale", "step": whale_step + 1}),
    ]


def _perception_abuse(whale_step: int) -> list[bytes]:
    makers = _perception_makers(whale_step)
    out = _cycle(makers, ABUSE_PER_TOPIC)
    common = [t for i in range(3) for t in _common_json(i)]
    too_many = json.dumps({"type": "obstacle", "cells": [[1, 2, 3]] * 100_001}).encode()
    a_million = b'{"type": "obstacle", "cells": [' + b"[1,2,3]," * 999_999 + b"[1,2,3]]}"
    huge = b'{"type": "obstacle", "cells": [[1, 2, 3]], "note": "' + b"x" * HUGE + b'"}'
    return _spread(out + common, [too_many, a_million, huge, huge])


def _fault_makers(capacity_wh: float) -> list[Callable[[int], bytes]]:
    def js(data: Callable[[int], Any]) -> Callable[[int], bytes]:
        return lambda i: json.dumps(data(i)).encode()

    def battery(value: Callable[[int], Any]) -> Callable[[int], bytes]:
        return js(lambda i: {"battery_wh": value(i)})

    return [
        js(lambda i: {}),
        js(lambda i: {"battery": i}),
        js(lambda i: {"capability": "camera"}),
        js(lambda i: {"ok": False}),
        js(lambda i: {"capability": "camera", "ok": "no"}),
        js(lambda i: {"capability": "camera", "ok": i % 2}),
        js(lambda i: {"capability": "camera", "ok": None}),
        js(lambda i: {"capability": i, "ok": False}),
        js(lambda i: {"capability": "", "ok": False}),
        js(lambda i: {"capability": ["camera"], "ok": True}),
        js(lambda i: {"capability": f"warp_drive_{i}", "ok": False}),
        js(lambda i: {"capability": "Camera", "ok": True}),
        js(lambda i: {"capability": "x" * 10_000, "ok": True}),
        js(lambda i: {"capability": "caméra", "ok": True}),
        js(lambda i: {"capability": "camera", "ok": True, "battery_wh": -1 - i}),  # all or nothing
        js(lambda i: {"capability": "warp_drive", "ok": False, "battery_wh": 100.0}),
        battery(lambda i: -1 - i),
        battery(lambda i: capacity_wh + 1 + i),
        battery(lambda i: 1e308),
        battery(lambda i: 10**400),
        battery(lambda i: math.nan),
        battery(lambda i: math.inf),
        battery(lambda i: -math.inf),
        battery(lambda i: "full"),
        battery(lambda i: True),
        battery(lambda i: None),
        battery(lambda i: [i]),
        battery(lambda i: {"wh": i}),
        lambda i: b'{"battery_wh": 1e999}',
    ]


def _fault_abuse(capacity_wh: float) -> list[bytes]:
    out = _cycle(_fault_makers(capacity_wh), ABUSE_PER_TOPIC)
    common = [t for i in range(3) for t in _common_json(i)]
    huge = b'{"capability": "camera", "ok": true, "note": "' + b"x" * HUGE + b'"}'
    return _spread(out + common, [huge, huge])


def _pose_abuse(kind: str, stale: float, now: float) -> list[Any]:
    nan, inf = math.nan, math.inf
    ok = (6.0, 6.0, 6.0)
    makers: list[Callable[[int], Any]] = [
        lambda i: _pose(kind, (nan, 1.0, 1.0)),
        lambda i: _pose(kind, (1.0, inf, 1.0)),
        lambda i: _pose(kind, (1.0, 1.0, -inf)),
        lambda i: _pose(kind, (GRID_MAX + 0.6 + i, 1.0, 1.0)),
        lambda i: _pose(kind, (1.0, -0.6 - i, 1.0)),
        lambda i: _pose(kind, (1.0, 1.0, 1e300)),
        lambda i: _pose(kind, (-1e300, 1.0, 1.0), (1e300, 1e300, 1e300, 1e300)),
        lambda i: _pose(kind, ok, (0.0, 0.0, 0.0, 0.0)),
        lambda i: _pose(kind, ok, (nan, 0.0, 0.0, 1.0)),
        lambda i: _pose(kind, ok, (0.0, 0.0, inf, 1.0)),
        lambda i: _pose(kind, ok, frame="map"),
        lambda i: _pose(kind, ok, frame="GRID"),
        lambda i: _pose(kind, ok, frame=f"grid{i}"),
        lambda i: _pose(kind, ok, frame=b"gr\xffd"),
        lambda i: _pose(kind, ok, frame=b"\xc3(" * (1 + i % 20)),
        lambda i: _pose(kind, ok, stamp=stale - 1.0 - i / 1000),  # out of order
        lambda i: _pose(kind, ok, stamp=now + 3600.0 + i),  # an hour in the future
        lambda i: _pose(kind, ok, stamp=2.0**32 - 1),
    ]
    huge = _pose(kind, ok, frame="g" * HUGE)
    return _spread(_cycle(makers, ABUSE_PER_TOPIC), [huge, huge])


def _spread(messages: list[Any], big: list[Any]) -> list[Any]:
    """`big` placed at even intervals among `messages`."""
    out = list(messages)
    for k, m in enumerate(big):
        out.insert((k + 1) * len(out) // (len(big) + 1), m)
    return out


# ---------------------------------------------------------------------- the node
def _publishers(rospy: Any, node: NodeProcess) -> dict[str, Any]:
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Odometry
    from std_msgs.msg import String

    kinds = {"~pose": PoseStamped, "~odom": Odometry, "~perception": String, "~faults": String}
    pubs = {
        t: rospy.Publisher(node.topic(t[1:]), k, queue_size=4 * ROUND) for t, k in kinds.items()
    }
    deadline = time.monotonic() + 20.0
    while any(p.get_num_connections() < 1 for p in pubs.values()):
        if time.monotonic() > deadline:
            pytest.fail(f"the node did not subscribe to its inputs:\n{node.stderr()}")
        time.sleep(0.05)
    return pubs


def _counts(status: dict[str, Any], what: str) -> dict[str, int]:
    return {t: status["inputs"][t][what] for t in TOPICS}


def _drained(
    status: Listener,
    node: NodeProcess,
    accepted: dict[str, int],
    rejected: dict[str, int],
    plan_seq: int | None = None,
) -> dict[str, Any]:
    """The first ~status that counts exactly these messages per topic (and, if given, is
    the one published after plan `plan_seq`)."""

    def done(d: dict[str, Any]) -> bool:
        if plan_seq is not None and (d["plan_seq"] != plan_seq or d["mode"] != "ready"):
            return False
        return _counts(d, "accepted") == accepted and _counts(d, "rejected") == rejected

    _, st = status.wait_for(done, DRAIN_TIMEOUT, node)
    return st


def _rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        line = next(line for line in f if line.startswith("VmRSS:"))
    return int(line.split()[1]) / 1024


@pytest.fixture
def node_under_test(
    rospy_client: Any, start_node: Callable[..., NodeProcess], listeners: Any
) -> Iterator[tuple[NodeProcess, Listener, Listener]]:
    node = start_node(f"_mission:={MISSION}")
    plans = listeners(node.topic("plan"))
    plans.wait_for(lambda d: d["seq"] == 1, STARTUP_TIMEOUT, node)
    yield node, plans, listeners(node.topic("status"))


# ---------------------------------------------------------------------- the test
def test_the_node_survives_abuse_on_every_input(
    rospy_client: Any, node_under_test: tuple[NodeProcess, Listener, Listener]
) -> None:
    from std_srvs.srv import Trigger

    rospy = rospy_client
    node, plans, status = node_under_test
    pubs = _publishers(rospy, node)
    replan = rospy.ServiceProxy(node.topic("replan"), Trigger)
    rospy.wait_for_service(node.topic("replan"), timeout=20.0)

    # ---- valid messages: the state the abuse must not change
    t0 = rospy.get_time()
    pubs["~pose"].publish(_pose("~pose", (4.0, 3.0, 2.0), _quaternion(math.pi / 2), t0))
    rejected = dict.fromkeys(TOPICS, 0)
    _drained(status, node, {**rejected, "~pose": 1}, rejected)  # the odom pose is newer
    pubs["~odom"].publish(_pose("~odom", (4.2, 2.9, 3.1), _quaternion(0.0), t0 + 0.5))
    pubs["~perception"].publish(_string('{"type": "obstacle", "cells": [[28,29,29],[29,29,29]]}'))
    pubs["~perception"].publish(_string('{"type": "whale", "cell": [10, 10, 10], "step": 5}'))
    pubs["~faults"].publish(_string('{"capability": "camera", "ok": false, "battery_wh": 1400}'))
    _, sonar = plans.wait_for(lambda d: "camera failed" in d["cause"], node=node)
    assert sonar["feasible"] and sonar["sensor"] == "imaging_sonar"
    accepted = {"~pose": 1, "~odom": 1, "~perception": 2, "~faults": 1}
    before = _drained(status, node, accepted, rejected, sonar["seq"])
    expected = {
        "cell": [4, 3, 3],
        "heading": "E",
        "battery_wh": 1400.0,
        "failed_capabilities": ["camera"],
        "blocked_cells": 2,
        "step": 5,
        "emergency": False,
    }
    assert {k: before[k] for k in expected} == expected
    rss_before = _rss_mb(node.proc.pid)

    # ---- the abuse, in drained bursts, with a replan requested in the middle
    capacity = 1500.0  # pipeline-nominal's battery
    abuse = {
        "~pose": _pose_abuse("~pose", t0, rospy.get_time()),
        "~odom": _pose_abuse("~odom", t0 + 0.5, rospy.get_time()),
        "~perception": [_string(t) for t in _perception_abuse(5)],
        "~faults": [_string(t) for t in _fault_abuse(capacity)],
    }
    assert all(len(msgs) >= ABUSE_PER_TOPIC for msgs in abuse.values())
    answer: dict[str, Any] = {}
    caller = threading.Thread(target=lambda: answer.update(r=_call(replan, 60.0)), daemon=True)
    n_rounds = max(len(msgs) for msgs in abuse.values()) // ROUND + 1
    for r in range(n_rounds):
        for topic, msgs in abuse.items():
            for msg in msgs[r * ROUND : (r + 1) * ROUND]:
                pubs[topic].publish(msg)
            rejected[topic] = min(len(msgs), (r + 1) * ROUND)
        if r == 2:
            caller.start()  # the service thread replans while the callbacks reject
        _drained(status, node, accepted, rejected)
    caller.join(60.0)
    assert "r" in answer, "~replan did not answer during the abuse"
    last = _drained(status, node, accepted, rejected, before["plan_seq"] + 1)
    assert answer["r"].success is True and "replan requested" in answer["r"].message
    assert "sensor=imaging_sonar" in answer["r"].message

    # ---- nothing the abuse said was taken
    assert node.proc.poll() is None
    assert {k: last[k] for k in expected} == expected
    assert last["world_model_version"] == before["world_model_version"]
    assert all(last["inputs"][t]["last_error"] for t in TOPICS)
    _, during = plans.wait_for(lambda d: d["cause"] == "replan requested", node=node)
    assert during["feasible"] and during["sensor"] == "imaging_sonar"
    assert _rss_mb(node.proc.pid) < rss_before + 500.0  # no message is kept

    # ---- valid messages after the abuse are taken exactly
    pubs["~pose"].publish(_pose("~pose", (6.0, 4.0, 3.0), _quaternion(math.pi / 2), t0 + 1.0))
    pubs["~perception"].publish(_string('{"type": "obstacle", "cells": [[29, 28, 29]]}'))
    pubs["~faults"].publish(_string('{"capability": "camera", "ok": true}'))
    _, restored = plans.wait_for(lambda d: d["cause"] == "camera restored", node=node)
    accepted.update({"~pose": 2, "~perception": 3, "~faults": 2})
    after = _drained(status, node, accepted, rejected, restored["seq"])
    assert after["cell"] == [6, 4, 3] and after["heading"] == "N"
    assert after["failed_capabilities"] == [] and after["battery_wh"] == 1400.0
    assert after["blocked_cells"] == 3
    final = _call(replan, 30.0)
    assert final.success is True and "trackPipeline" in final.message
    _, plan = plans.wait_for(lambda d: d["seq"] == after["plan_seq"] + 1, node=node)
    assert plan["feasible"] and plan["sensor"] == "camera"
    steps = [s["cell"] for d in plan["primitives_detail"] for s in d["steps"]]
    assert max(abs(a - b) for a, b in zip(steps[0], [6, 4, 3], strict=True)) <= 1
    assert not {(28, 29, 29), (29, 29, 29), (29, 28, 29)} & {tuple(c) for c in steps}

    # ---- and the warnings were few, and said how many they held back
    text = node.stderr()
    warnings = [ln for ln in text.splitlines() if "ignored a ~" in ln]
    assert len(warnings) < sum(rejected.values()) // 10, len(warnings)
    assert all(len(ln) < 2_000 for ln in warnings)
    assert "warnings held back since the last one" in text
    assert "Traceback" not in text
