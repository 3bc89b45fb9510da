"""`auvplan ros-adapter` over a real ROS 1 master (Debian's roscore and rospy).

A session fixture starts `roscore -p <free port>` with ROS_HOME and ROS_LOG_DIR in a
temporary folder; each test starts the node as a subprocess under its own name and talks to
it with real rospy publishers, subscribers and service proxies from this process. Every
wait has a timeout, and every process started here is stopped in a fixture's teardown.

Without roscore or rospy these tests fail (they do not skip), naming the Debian packages to
install. Run them alone with `pytest -m ros`.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

pytestmark = [
    pytest.mark.ros,
    pytest.mark.filterwarnings("ignore:notifyAll\\(\\) is deprecated:DeprecationWarning"),
]

DEBIAN_PACKAGES = (
    "ros-core python3-rospy python3-std-msgs python3-geometry-msgs python3-nav-msgs "
    "python3-std-srvs python3-visualization-msgs"
)
STARTUP_TIMEOUT = 120.0  # a node's first plan (a cold numba cache compiles the kernels)
TIMEOUT = 20.0  # any other wait
LATENCY_BUDGET_S = 5.0  # fault published -> new plan received (generous: CI is noisy)
MISSION = "pipeline-nominal"
_names = itertools.count(1)


# ---------------------------------------------------------------------- ROS itself
def _require_ros() -> None:
    problems = []
    if shutil.which("roscore") is None:
        problems.append("`roscore` is not on PATH (Debian package ros-core)")
    try:
        import geometry_msgs.msg  # noqa: F401
        import nav_msgs.msg  # noqa: F401
        import rosgraph  # noqa: F401
        import rospy  # noqa: F401
        import std_msgs.msg  # noqa: F401
        import std_srvs.srv  # noqa: F401
        import visualization_msgs.msg  # noqa: F401
    except ImportError as exc:
        problems.append(f"{sys.executable} cannot import {exc.name or exc}")
    if problems:
        pytest.fail(
            "the ROS integration tests need ROS 1: "
            + "; ".join(problems)
            + f". Install it with `apt-get install {DEBIAN_PACKAGES}` and run the tests from "
            "a venv made with `/usr/bin/python3 -m venv --system-site-packages`.",
            pytrace=False,
        )


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _children(pid: int) -> list[int]:
    out: list[int] = []
    for f in Path(f"/proc/{pid}/task").glob("*/children"):
        with contextlib.suppress(OSError, ValueError):
            out += [int(p) for p in f.read_text().split()]
    return out


def _stop(proc: subprocess.Popen[bytes], grace: float = 10.0) -> int | None:
    """SIGINT, then SIGKILL (with its children) if it has not ended within `grace`."""
    if proc.poll() is None:
        kids = _children(proc.pid)
        with contextlib.suppress(ProcessLookupError):
            proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            for pid in [*kids, proc.pid]:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
            proc.wait(timeout=grace)
    return proc.returncode


_SHARED: dict[str, list[Any]] = {}


@contextlib.contextmanager
def _once(key: str, make: Callable[[], contextlib.AbstractContextManager[Any]]) -> Iterator[Any]:
    """One value per process for a session fixture that other modules import
    (tests/test_ros_abuse.py): pytest makes one instance per importing module, but there
    must be one roscore and one rospy node (rospy allows one per process). The last user
    to finish tears it down."""
    entry = _SHARED.get(key)
    if entry is None:
        cm = make()
        entry = _SHARED[key] = [cm.__enter__(), 0, cm]
    entry[1] += 1
    try:
        yield entry[0]
    finally:
        entry[1] -= 1
        if entry[1] == 0:
            del _SHARED[key]
            entry[2].__exit__(None, None, None)


@pytest.fixture(scope="session")
def ros_master(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A real roscore on a free port; its URI (also set in os.environ for the session)."""
    with _once("master", lambda: _roscore(tmp_path_factory)) as uri:
        yield uri


@contextlib.contextmanager
def _roscore(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    _require_ros()
    import rosgraph

    home = tmp_path_factory.mktemp("ros_home")
    port = _free_port()
    uri = f"http://127.0.0.1:{port}"
    env = {
        "ROS_MASTER_URI": uri,
        "ROS_IP": "127.0.0.1",
        "ROS_HOME": str(home),
        "ROS_LOG_DIR": str(home / "log"),
        "PYTHONUNBUFFERED": "1",
    }
    saved = {k: os.environ.get(k) for k in [*env, "ROS_HOSTNAME"]}
    os.environ.update(env)
    os.environ.pop("ROS_HOSTNAME", None)
    log = (home / "roscore.log").open("wb")
    proc = subprocess.Popen(
        ["roscore", "-p", str(port)], stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL
    )
    master_pid: int | None = None
    try:
        deadline = time.monotonic() + 60.0
        while master_pid is None:
            if proc.poll() is not None:
                pytest.fail(
                    f"roscore exited with {proc.returncode}:\n{_read(home / 'roscore.log')}"
                )
            if time.monotonic() > deadline:
                pytest.fail(f"roscore did not come up in 60 s:\n{_read(home / 'roscore.log')}")
            with contextlib.suppress(Exception):
                master_pid = int(rosgraph.Master("/auvplan_test_probe", master_uri=uri).getPid())
            time.sleep(0.2)
        yield uri
    finally:
        kids = _children(proc.pid)
        _stop(proc)
        for pid in [*kids, *([master_pid] if master_pid else [])]:  # orphans, if any
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.kill(pid, signal.SIGKILL)
        log.close()
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@pytest.fixture(scope="session")
def rospy_client(ros_master: str) -> Iterator[Any]:
    """This test process as an (anonymous) ROS node."""
    with _once("client", _rospy_node) as rospy:
        yield rospy


@contextlib.contextmanager
def _rospy_node() -> Iterator[Any]:
    import rospy

    rospy.init_node("auvplan_test", anonymous=True, disable_signals=True)
    try:
        yield rospy
    finally:
        rospy.signal_shutdown("tests done")


def _read(path: Path) -> str:
    try:
        return path.read_text(errors="replace")
    except OSError:
        return ""


# ---------------------------------------------------------------------- helpers
class Listener:
    """Every message of a topic, with the time it arrived: by default the JSON of a
    std_msgs/String topic, else messages of type `kind` made plain by `decode`."""

    def __init__(
        self,
        rospy: Any,
        topic: str,
        kind: Any = None,
        decode: Callable[[Any], dict[str, Any]] | None = None,
    ) -> None:
        from std_msgs.msg import String

        self.topic = topic
        self.messages: list[tuple[float, dict[str, Any]]] = []
        self._cond = threading.Condition()
        self._decode = decode or (lambda msg: json.loads(msg.data))
        self._sub = rospy.Subscriber(topic, kind or String, self._callback, queue_size=100)

    def _callback(self, msg: Any) -> None:
        t = time.monotonic()
        data = self._decode(msg)
        with self._cond:
            self.messages.append((t, data))
            self._cond.notify_all()

    def wait_for(
        self,
        pred: Callable[[dict[str, Any]], bool],
        timeout: float = TIMEOUT,
        node: NodeProcess | None = None,
    ) -> tuple[float, dict[str, Any]]:
        deadline = time.monotonic() + timeout
        seen = 0
        with self._cond:
            while True:
                for t, data in self.messages[seen:]:
                    if pred(data):
                        return t, data
                seen = len(self.messages)
                if node is not None and node.proc.poll() is not None:
                    pytest.fail(f"the node exited with {node.proc.returncode}:\n{node.stderr()}")
                left = deadline - time.monotonic()
                if left <= 0:
                    got = [d.get("seq", d) for _, d in self.messages]
                    extra = f"\nnode stderr:\n{node.stderr()}" if node is not None else ""
                    pytest.fail(
                        f"nothing matching on {self.topic} in {timeout} s (got {got}){extra}"
                    )
                self._cond.wait(min(left, 0.2))

    def close(self) -> None:
        self._sub.unregister()


@dataclass
class NodeProcess:
    name: str
    proc: subprocess.Popen[bytes]
    out: Path
    err: Path

    def topic(self, name: str) -> str:
        return f"/{self.name}/{name}"

    def stderr(self) -> str:
        return _read(self.err)

    def wait_stderr(self, *words: str, timeout: float = TIMEOUT) -> str:
        deadline = time.monotonic() + timeout
        while True:
            text = self.stderr()
            if all(w in text for w in words):
                return text
            if time.monotonic() > deadline:
                pytest.fail(f"the node's stderr lacks {words} after {timeout} s:\n{text}")
            time.sleep(0.1)


def _new_name() -> str:
    return f"adapter_{os.getpid()}_{next(_names)}"


@pytest.fixture
def start_node(rospy_client: Any, tmp_path: Path) -> Iterator[Callable[..., NodeProcess]]:
    """Start `auvplan ros-adapter` as a subprocess under a fresh node name; stopped (SIGINT,
    then SIGKILL) at teardown."""
    started: list[NodeProcess] = []

    def start(*args: str, name: str | None = None) -> NodeProcess:
        name = name or _new_name()
        out, err = tmp_path / f"{name}.out", tmp_path / f"{name}.err"
        cmd = [
            sys.executable,
            "-c",
            "from auvplan.ros.cli import main; main()",
            *args,
            f"_latency_budget_s:={LATENCY_BUDGET_S}",
            f"__name:={name}",
        ]
        with out.open("wb") as fo, err.open("wb") as fe:
            proc = subprocess.Popen(cmd, stdout=fo, stderr=fe, stdin=subprocess.DEVNULL)
        node = NodeProcess(name, proc, out, err)
        started.append(node)
        return node

    yield start
    for node in started:
        _stop(node.proc, grace=5.0)


@pytest.fixture
def listeners(rospy_client: Any) -> Iterator[Callable[..., Listener]]:
    made: list[Listener] = []

    def listen(topic: str, kind: Any = None, decode: Any = None) -> Listener:
        made.append(Listener(rospy_client, topic, kind, decode))
        return made[-1]

    yield listen
    for lst in made:
        lst.close()


def _publisher(rospy: Any, topic: str, kind: Any = None) -> Any:
    from std_msgs.msg import String

    pub = rospy.Publisher(topic, kind or String, queue_size=100)
    deadline = time.monotonic() + TIMEOUT
    while pub.get_num_connections() < 1:
        if time.monotonic() > deadline:
            pytest.fail(f"the node did not subscribe to {topic} in {TIMEOUT} s")
        time.sleep(0.05)
    return pub


def _started(
    start_node: Callable[..., NodeProcess], listeners: Callable[[str], Listener], *args: str
) -> tuple[NodeProcess, Listener]:
    node = start_node(*args)
    plans = listeners(node.topic("plan"))
    plans.wait_for(lambda d: d["seq"] == 1, STARTUP_TIMEOUT, node)
    return node, plans


def _fault(text: str) -> Any:
    from std_msgs.msg import String

    return String(data=text)


def _sonar_track(plan: dict[str, Any]) -> bool:
    return plan["feasible"] and any(
        d["name"] == "trackPipeline" and d["sensor"] == "imaging_sonar"
        for d in plan["primitives_detail"]
    )


# ---------------------------------------------------------------------- the tests
def test_initial_plan_is_published(start_node: Any, listeners: Any) -> None:
    node, plans = _started(start_node, listeners, f"_mission:={MISSION}")
    _, plan = plans.messages[0]
    assert plan["cause"] == "initial plan" and plan["feasible"] is True
    assert plan["algorithm"] == "value_iteration" and plan["n_states"] > 0
    assert plan["primitives"][-1] == "surface()"
    assert any(p.startswith("trackPipeline(") and "sensor=camera" in p for p in plan["primitives"])
    _, nxt = listeners(node.topic("next_primitive")).wait_for(lambda d: d["seq"] == 1, node=node)
    assert nxt["name"] == plan["primitives_detail"][0]["name"] and "params" in nxt
    _, status = listeners(node.topic("status")).wait_for(lambda d: d["plan_seq"] == 1, node=node)
    assert status["mode"] == "ready" and status["emergency"] is False
    assert status["mission"] == MISSION and status["latency_budget_s"] == LATENCY_BUDGET_S


def test_camera_fault_gives_a_sonar_plan_within_the_budget(
    rospy_client: Any, start_node: Any, listeners: Any
) -> None:
    node, plans = _started(start_node, listeners, f"_mission:={MISSION}")
    faults = _publisher(rospy_client, node.topic("faults"))
    t0 = time.monotonic()
    faults.publish(_fault(json.dumps({"capability": "camera", "ok": False})))
    t1, plan = plans.wait_for(lambda d: d["seq"] >= 2, node=node)
    assert _sonar_track(plan), plan["primitives"]
    assert plan["cause"] == "camera failed" and plan["sensor"] == "imaging_sonar"
    assert any("sensor=imaging_sonar" in p for p in plan["primitives"])
    latency = t1 - t0
    assert latency < LATENCY_BUDGET_S, f"fault -> plan took {latency:.2f} s"
    assert plan["within_budget"] is True


def test_camera_and_sonar_lost_orders_an_emergency_surface(
    rospy_client: Any, start_node: Any, listeners: Any
) -> None:
    node, plans = _started(start_node, listeners, f"_mission:={MISSION}")
    status = listeners(node.topic("status"))
    faults = _publisher(rospy_client, node.topic("faults"))
    faults.publish(_fault('{"capability": "camera", "ok": false}'))
    faults.publish(_fault('{"capability": "imaging_sonar", "ok": false}'))
    _, plan = plans.wait_for(lambda d: not d["feasible"], node=node)
    assert plan["primitives"] == ["emergencySurface()"]
    assert "camera" in plan["reason"] and "imaging_sonar" in plan["reason"]
    _, st = status.wait_for(lambda d: d["emergency"], node=node)
    assert st["mode"] == "emergency"
    assert sorted(st["failed_capabilities"]) == ["camera", "imaging_sonar"]


def test_malformed_messages_are_ignored_with_a_warning(
    rospy_client: Any, start_node: Any, listeners: Any
) -> None:
    from geometry_msgs.msg import PoseStamped

    node, plans = _started(start_node, listeners, f"_mission:={MISSION}")
    status = listeners(node.topic("status"))
    faults = _publisher(rospy_client, node.topic("faults"))
    perception = _publisher(rospy_client, node.topic("perception"))
    pose = _publisher(rospy_client, node.topic("pose"), PoseStamped)
    for bad in (
        "this is not JSON",
        "[1, 2, 3]",
        '{"capability": "camera"}',
        '{"capability": "warp_drive", "ok": false}',
        '{"battery_wh": "full"}',
    ):
        faults.publish(_fault(bad))
    for bad in (
        '{"type": "obstacle", "cells": [[99, 0, 0]]}',
        '{"type": "kraken"}',
        '{"type": "drift", "origin": [1, 1, 1]}',
    ):
        perception.publish(_fault(bad))
    outside = PoseStamped()
    outside.pose.position.x, outside.pose.orientation.w = 250.0, 1.0
    pose.publish(outside)
    faults.publish(_fault('{"capability": "camera", "ok": false}'))
    _, plan = plans.wait_for(lambda d: d["seq"] >= 2, node=node)
    assert plan["seq"] == 2 and plan["cause"] == "camera failed" and _sonar_track(plan)
    text = node.wait_stderr(
        "ignored a ~faults message: faults: not JSON",
        "unknown capability 'warp_drive'",
        "missing field 'ok'",
        "ignored a ~perception message",
        "cell [99, 0, 0] is outside the world",
        "unknown type 'kraken'",
        "ignored a ~pose message",
    )
    assert "[WARN]" in text and "Traceback" not in text
    assert node.proc.poll() is None
    _, st = status.wait_for(lambda d: d["inputs"]["~pose"]["rejected"] == 1, node=node)
    assert st["inputs"]["~faults"] == {
        "accepted": 1,
        "rejected": 5,
        "last_error": st["inputs"]["~faults"]["last_error"],
    }
    assert st["inputs"]["~perception"]["rejected"] == 3
    assert "outside the world" in st["inputs"]["~pose"]["last_error"]


def test_replan_service_answers_from_the_latest_pose(
    rospy_client: Any, start_node: Any, listeners: Any
) -> None:
    from geometry_msgs.msg import PoseStamped
    from std_srvs.srv import Trigger

    name = _new_name()
    rospy_client.set_param(f"/{name}/mission", MISSION)  # ~mission from the parameter server
    node = start_node(name=name)
    plans = listeners(node.topic("plan"))
    plans.wait_for(lambda d: d["seq"] == 1, STARTUP_TIMEOUT, node)
    status = listeners(node.topic("status"))
    pose = _publisher(rospy_client, node.topic("pose"), PoseStamped)
    msg = PoseStamped()
    msg.header.frame_id = "grid"
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = 5.0, 5.0, 10.0
    msg.pose.orientation.z, msg.pose.orientation.w = 0.7071068, 0.7071068  # yaw 90: north
    deadline = time.monotonic() + TIMEOUT
    while True:  # poses publish ~status at most once a second: repeat until it shows
        pose.publish(msg)
        if any(d["cell"] == [5, 5, 10] for _, d in status.messages):
            break
        if time.monotonic() > deadline:
            pytest.fail(f"the pose never showed in ~status:\n{node.stderr()}")
        time.sleep(0.3)
    _, st = status.wait_for(lambda d: d["cell"] == [5, 5, 10], node=node)
    assert st["heading"] == "N"
    rospy_client.wait_for_service(node.topic("replan"), timeout=TIMEOUT)
    answer = _call(rospy_client.ServiceProxy(node.topic("replan"), Trigger))
    assert answer.success is True
    assert "replan requested" in answer.message and "trackPipeline" in answer.message
    _, plan = plans.wait_for(lambda d: d["seq"] == 2, node=node)
    assert plan["cause"] == "replan requested" and plan["feasible"]
    first = plan["primitives_detail"][0]["steps"][0]["cell"]
    assert max(abs(a - b) for a, b in zip(first, [5, 5, 10], strict=True)) <= 1


def _call(proxy: Any, timeout: float = TIMEOUT) -> Any:
    """A service call that cannot hang the tests."""
    box: dict[str, Any] = {}

    def run() -> None:
        try:
            box["answer"] = proxy()
        except Exception as exc:  # reported below
            box["error"] = exc

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(timeout)
    if t.is_alive():
        pytest.fail(f"the service call did not return in {timeout} s")
    if "error" in box:
        raise box["error"]
    return box["answer"]


def test_sigint_ends_the_node_with_exit_code_0(start_node: Any, listeners: Any) -> None:
    node, _ = _started(start_node, listeners, "--mission", MISSION)  # the CLI option path
    node.proc.send_signal(signal.SIGINT)
    try:
        rc = node.proc.wait(timeout=10.0)
    except subprocess.TimeoutExpired:
        pytest.fail(f"the node did not end within 10 s of SIGINT:\n{node.stderr()}")
    assert rc == 0, node.stderr()
    assert "Traceback" not in node.stderr()


def test_unknown_mission_exits_2_with_a_message(start_node: Any) -> None:
    node = start_node("_mission:=no-such-mission")
    try:
        rc = node.proc.wait(timeout=STARTUP_TIMEOUT)
    except subprocess.TimeoutExpired:
        pytest.fail(f"the node did not exit:\n{node.stderr()}")
    assert rc == 2
    assert "'no-such-mission' is neither a bundled scenario" in node.stderr()
    assert "Traceback" not in node.stderr()


# ---------------------------------------------------------------------- metres, rviz
def _path_data(msg: Any) -> dict[str, Any]:
    return {
        "frame_id": msg.header.frame_id,
        "poses": [
            {
                "frame_id": p.header.frame_id,
                "position": [p.pose.position.x, p.pose.position.y, p.pose.position.z],
                "orientation": [
                    p.pose.orientation.x,
                    p.pose.orientation.y,
                    p.pose.orientation.z,
                    p.pose.orientation.w,
                ],
            }
            for p in msg.poses
        ],
    }


def _markers_data(msg: Any) -> dict[str, Any]:
    return {
        "markers": [
            {
                "frame_id": m.header.frame_id,
                "ns": m.ns,
                "id": m.id,
                "type": m.type,
                "action": m.action,
                "scale": [m.scale.x, m.scale.y, m.scale.z],
                "points": [(p.x, p.y, p.z) for p in m.points],
                "text": m.text,
            }
            for m in msg.markers
        ]
    }


def _path_matches(path: dict[str, Any], plan: dict[str, Any]) -> bool:
    return [p["position"] for p in path["poses"]] == [w["position"] for w in plan["waypoints"]]


def _yaw(q: list[float]) -> float:
    x, y, z, w = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


# (frame, a cell's centre in metres, a pose 1 m off cell [5, 5, 10]'s centre facing north,
#  the axis north is on); the expectations are written out here, not taken from the node
FRAMES = {
    "map": (  # ENU: x east, y north, z up
        lambda c, s: (c[0] * s, c[1] * s, -c[2] * s + 0.0),
        ((26.0, 24.0, -50.0), math.pi / 2),
        1,
    ),
    "odom_ned": (  # NED: x north, y east, z down
        lambda c, s: (c[1] * s, c[0] * s, c[2] * s),
        ((24.0, 26.0, 50.0), 0.0),
        0,
    ),
}


@pytest.mark.parametrize("frame_id", sorted(FRAMES))
def test_metric_poses_path_and_markers_in_rviz_frames(
    rospy_client: Any, start_node: Any, listeners: Any, frame_id: str
) -> None:
    """A node in a metric frame (ENU `map`, NED `odom_ned`): a pose in metres sets the
    vehicle's cell; ~path is every plan's waypoints in metres (a nav_msgs/Path); ~markers
    shows the obstacles and the currents the world model believes, and the pipeline."""
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path as NavPath
    from std_srvs.srv import Trigger
    from visualization_msgs.msg import Marker, MarkerArray

    from auvplan.mission.mission import load_mission
    from auvplan.ros.config import cell_size_of

    node, plans = _started(start_node, listeners, f"_mission:={MISSION}", f"_frame_id:={frame_id}")
    mission = load_mission(MISSION)
    s = cell_size_of(mission)
    to_m, ((px, py, pz), yaw_north), north_axis = FRAMES[frame_id]

    def metres(cells: Any) -> list[tuple[float, float, float]]:
        return sorted(to_m(c, s) for c in cells)

    paths = listeners(node.topic("path"), NavPath, _path_data)
    markers = listeners(node.topic("markers"), MarkerArray, _markers_data)
    status = listeners(node.topic("status"))

    # the initial plan: its waypoints in metres, and the same as a Path in the frame
    _, first = plans.wait_for(lambda d: d["seq"] == 1, node=node)
    assert first["waypoints_frame"] == frame_id and first["cell_size_m"] == s
    cells = [st["cell"] for d in first["primitives_detail"] for st in d["steps"]]
    assert [w["cell"] for w in first["waypoints"]] == cells
    assert [tuple(w["position"]) for w in first["waypoints"]] == [to_m(c, s) for c in cells]
    _, path = paths.wait_for(lambda d: _path_matches(d, first), node=node)
    assert path["frame_id"] == frame_id and len(path["poses"]) == len(cells)
    for pose, wp in zip(path["poses"], first["waypoints"], strict=True):
        assert pose["frame_id"] == frame_id
        assert math.isclose(math.cos(_yaw(pose["orientation"]) - wp["yaw"]), 1.0)
    _, initial = markers.wait_for(lambda d: any(m["ns"] == "pipeline" for m in d["markers"]))
    assert initial["markers"][0]["action"] == Marker.DELETEALL
    (line,) = [m for m in initial["markers"] if m["ns"] == "pipeline"]
    assert line["type"] == Marker.LINE_STRIP and line["frame_id"] == frame_id
    chart = [(5, 5, 27), (20, 5, 27), (20, 22, 27), (8, 22, 27)]  # pipeline-nominal's
    assert line["points"] == [to_m(c, s) for c in chart]

    # a pose in metres, 50 m deep, facing north
    pose = _publisher(rospy_client, node.topic("pose"), PoseStamped)
    msg = PoseStamped()
    msg.header.frame_id = frame_id
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = px, py, pz
    msg.pose.orientation.z = math.sin(yaw_north / 2)
    msg.pose.orientation.w = math.cos(yaw_north / 2)
    deadline = time.monotonic() + TIMEOUT
    while not any(d["cell"] == [5, 5, 10] for _, d in status.messages):
        if time.monotonic() > deadline:
            pytest.fail(f"the metric pose never showed in ~status:\n{node.stderr()}")
        pose.publish(msg)
        time.sleep(0.3)
    _, st = status.wait_for(lambda d: d["cell"] == [5, 5, 10], node=node)
    assert st["heading"] == "N" and tuple(st["position_m"]) == to_m((5, 5, 10), s)

    # an obstacle on the plan and a current felt, in metres of the frame: both in
    # ~markers, and a new ~path
    perception = _publisher(rospy_client, node.topic("perception"))
    blocked = [[19, 11, 26], [19, 12, 26]]
    points = [[v + 1.0 for v in to_m(c, s)] for c in blocked]  # 1 m off the centres
    perception.publish(_fault(json.dumps({"type": "obstacle", "points": points})))
    north = [0.0, 0.0, 0.0]
    north[north_axis] = 0.5  # 0.5 m/s north: a full push of a 5 m cell in a 10 s step
    drift = {
        "type": "drift",
        "origin": list(to_m((5, 5, 10), s)),
        "position": list(to_m((5, 6, 10), s)),
        "current_mps": north,
    }
    perception.publish(_fault(json.dumps(drift)))
    _, shown = markers.wait_for(
        lambda d: any(m["ns"] == "currents" for m in d["markers"]), node=node
    )
    model = mission.new_world_model()  # what the node's world model believes now
    model.add_blocked((c[0], c[1], c[2]) for c in blocked)
    model.feel_current((5, 5, 10), (5, 6, 10), (0, 1, 0))
    (believed,) = (c.cells for c in model.currents)
    (cubes,) = [m for m in shown["markers"] if m["ns"] == "obstacles"]
    assert cubes["type"] == Marker.CUBE_LIST and cubes["scale"] == [s, s, s]
    assert sorted(cubes["points"]) == metres(model.blocked)
    (current,) = [m for m in shown["markers"] if m["ns"] == "currents"]
    assert sorted(current["points"]) == metres(believed)
    (arrow,) = [m for m in shown["markers"] if m["ns"] == "current_arrows"]
    a, b = arrow["points"]
    assert arrow["type"] == Marker.ARROW and b[north_axis] > a[north_axis]  # flows north
    assert [b[k] - a[k] for k in range(3) if k != north_axis] == [0.0, 0.0]
    rospy_client.wait_for_service(node.topic("replan"), timeout=TIMEOUT)
    answer = _call(rospy_client.ServiceProxy(node.topic("replan"), Trigger))
    assert answer.success is True
    _, plan = plans.wait_for(lambda d: d["cause"] == "replan requested", node=node)
    _, path = paths.wait_for(lambda d: _path_matches(d, plan), node=node)
    start = path["poses"][0]["position"]
    assert max(abs(a - b) for a, b in zip(start, to_m((5, 6, 10), s), strict=True)) <= s
    on_path = {tuple(w["cell"]) for w in plan["waypoints"]}
    assert not on_path & {tuple(c) for c in blocked}


# ---------------------------------------------------------------------- closed loop
@pytest.mark.parametrize(
    ("mission_name", "outcome"),
    [("pipeline-current", "completed"), ("pipeline-sensor-loss", "aborted")],
)
def test_a_continuous_mission_flown_through_the_node_ends_as_in_process(
    rospy_client: Any,
    start_node: Any,
    listeners: Any,
    continuous_log: Any,
    mission_name: str,
    outcome: str,
) -> None:
    """The continuous simulator flies a mission closed loop over the node's topics
    (auvplan.ros.sim_bridge over wiring.RosNodeLink): it publishes odometry in metres, the
    drift felt and the events' faults; the node publishes every plan, and the vehicle flies
    their waypoints. The outcome and its reason are the in-process run's, and the replans
    the in-process run made happened here too, each a plan of the node's."""
    from auvplan.mission.mission import load_mission
    from auvplan.ros.sim_bridge import BridgedSimulation
    from auvplan.ros.wiring import RosNodeLink, load_ros
    from auvplan.sim.runner import run_mission

    mission = load_mission(mission_name)
    reference = (
        continuous_log
        if mission_name == "pipeline-current"
        else run_mission(mission, dynamics="continuous")
    )
    assert reference.outcome == outcome  # the scenario's thesis outcome, in process
    node, plans = _started(start_node, listeners, f"_mission:={mission_name}", "_frame_id:=map")
    link = RosNodeLink(load_ros(), f"/{node.name}", "map", timeout_s=TIMEOUT, budget_s=120.0)
    try:
        sim = BridgedSimulation(mission, link)
        log = sim.run()
    finally:
        link.close()
    assert node.proc.poll() is None, node.stderr()
    assert (log.outcome, log.reason) == (reference.outcome, reference.reason)
    assert log.surfaced and log.dynamics == "continuous"
    assert len(log.replans) >= len(reference.replans) >= 1
    for r in reference.replans:  # the in-process replans, by what caused them
        assert any(b.cause.split(",")[0] == r.cause.split(",")[0] for b in log.replans), r.cause
    # every plan flown is one the node published on ~plan, in sequence order
    flown = [p.seq for p in sim.node_adapter.plans]
    assert flown[0] == 1 and flown == sorted(set(flown))
    assert len(flown) == len(log.adapter_calls) == len(log.replans) + 1
    published = {m["seq"]: m for _, m in plans.messages}
    for p in sim.node_adapter.plans:
        assert published[p.seq]["primitives"] == p.primitives
    print(
        f"{mission_name}: {log.steps} steps, {len(log.replans)} replans flown "
        f"(in process {len(reference.replans)}), {max(published)} plans published"
    )
    status = link.status
    assert status is not None and sum(v["rejected"] for v in status.inputs.values()) == 0
    assert status.inputs["~odom"]["accepted"] == log.steps  # one pose a step, in metres


def _ros_sim(*args: str, timeout: float = 180.0) -> subprocess.CompletedProcess[str]:
    """`auvplan ros-sim ARGS` against this session's roscore (its environment)."""
    cmd = [sys.executable, "-c", "from auvplan.cli import main; main()", "ros-sim", *args]
    try:
        return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        pytest.fail(f"auvplan ros-sim did not end in {timeout} s: {exc.stderr!r}")


def test_ros_sim_flies_the_nodes_mission_from_the_command_line(
    start_node: Any, listeners: Any
) -> None:
    """`auvplan ros-sim --node NAME` reads the node's mission and frame from the parameter
    server and flies it: pipeline-sensor-loss ends in the emergency surface, exit code 1,
    the run log as JSON; a node that is not there is exit code 2 with a message."""
    node, _ = _started(
        start_node, listeners, "_mission:=pipeline-sensor-loss", "_frame_id:=odom_ned"
    )
    r = _ros_sim("--node", node.name, "--json", "--timeout", str(TIMEOUT))
    assert r.returncode == 1, r.stderr
    log = json.loads(r.stdout)
    assert log["scenario"] == "pipeline-sensor-loss" and log["dynamics"] == "continuous"
    assert log["outcome"] == "aborted" and "no working means to inspect" in log["reason"]
    assert log["surfaced"] is True
    assert node.proc.poll() is None, node.stderr()
    wrong = _ros_sim("--node", node.name, "--mission", "pipeline-current")
    assert wrong.returncode == 2 and "plans for 'pipeline-sensor-loss'" in wrong.stderr
    missing = _ros_sim("--node", "/nobody_here")
    assert missing.returncode == 2, missing.stderr
    assert "no mission adapter node /nobody_here" in missing.stderr
    assert "Traceback" not in missing.stderr + wrong.stderr


def test_the_simulated_vehicles_link_gives_up_in_time(rospy_client: Any) -> None:
    """Every wait of RosNodeLink ends: at its timeout, or at the run's budget."""
    from auvplan.ros.sim_bridge import BridgeError
    from auvplan.ros.wiring import RosNodeLink, load_ros

    for kw, words in (
        ({"timeout_s": 0.5}, "no answer from /nobody_1 in 0.5 s: the node subscribed to"),
        ({"timeout_s": 20.0, "budget_s": 0.5}, "the run used up its 0.5 s on /nobody_2"),
    ):
        with pytest.raises(BridgeError) as info:  # the budget's message, not the timeout's
            RosNodeLink(load_ros(), f"/nobody_{1 if 'budget_s' not in kw else 2}", "map", **kw)
        assert words in str(info.value)
