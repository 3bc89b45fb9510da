"""The ROS 1 wiring of the node: rospy topics and the ~replan service around one core.

:class:`AdapterNode` turns ROS messages into the core's inputs (auvplan.ros.core) and the
core's outputs into ROS messages: ~plan, ~next_primitive and ~status (std_msgs/String, JSON),
~path (nav_msgs/Path) and ~markers (visualization_msgs/MarkerArray), all latched. rospy and
the message packages are imported only by :func:`load_ros`, so importing this module needs
no ROS. The reference is docs/ros.md.

Abuse: a callback never raises. Every message is checked whole by its topic's schema
(auvplan.ros.messages) before anything is applied; a rejected one is counted per topic
(~status `inputs`) and reported by a warning limited per topic (core.WarnLimiter).
"""

from __future__ import annotations

import json
import re
import sys
import threading
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from auvplan.errors import AuvplanError
from auvplan.ros.config import quaternion_of_yaw
from auvplan.ros.core import AdapterCore, MarkerSpec, WarnLimiter
from auvplan.ros.messages import (
    MessageError,
    PlanMessage,
    StatusMessage,
    check_stamp,
    next_primitive_message,
    parse_fault,
    parse_perception,
    pose_to_state,
    show,
)
from auvplan.ros.sim_bridge import BridgeError

DEBIAN_PACKAGES = (
    "ros-core",
    "python3-rospy",
    "python3-std-msgs",
    "python3-geometry-msgs",
    "python3-nav-msgs",
    "python3-std-srvs",
    "python3-visualization-msgs",
)
STATUS_PERIOD_S = 1.0  # inputs that change no plan publish ~status at most this often
QUEUE_SIZE = 100  # rospy's inbound queue of each input topic (messages beyond are dropped)


class RosUnavailable(AuvplanError):
    """rospy or a message package is missing from this Python."""


def ros_missing_message(what: str) -> str:
    return (
        f"ROS 1 is not available to {sys.executable} ({what}). Install Debian's ROS 1 "
        f"packages (apt-get install {' '.join(DEBIAN_PACKAGES)}) and run auvplan with "
        "Debian's Python, e.g. from a venv made with "
        "`/usr/bin/python3 -m venv --system-site-packages`."
    )


@dataclass
class Ros:
    """rospy and the message classes the node uses."""

    rospy: Any
    String: Any
    PoseStamped: Any
    Odometry: Any
    Trigger: Any
    TriggerResponse: Any
    Path: Any = None
    Marker: Any = None
    MarkerArray: Any = None
    Point: Any = None


def load_ros() -> Ros:
    """Import rospy and the message packages; RosUnavailable saying what to install."""
    try:
        import rospy
        from geometry_msgs.msg import Point, PoseStamped
        from nav_msgs.msg import Odometry, Path
        from std_msgs.msg import String
        from std_srvs.srv import Trigger, TriggerResponse
        from visualization_msgs.msg import Marker, MarkerArray
    except ImportError as exc:
        raise RosUnavailable(ros_missing_message(f"cannot import {exc.name or exc}")) from None
    return Ros(
        rospy, String, PoseStamped, Odometry, Trigger, TriggerResponse, Path, Marker,
        MarkerArray, Point,
    )  # fmt: skip


# ---------------------------------------------------------------------- message builders
def path_message(ros: Ros, plan: PlanMessage, stamp: Any) -> Any:
    """The plan's waypoints as a nav_msgs/Path in their frame (an infeasible plan: empty)."""
    path = ros.Path()
    path.header.frame_id = plan.waypoints_frame
    path.header.stamp = stamp
    for i, wp in enumerate(plan.waypoints):
        ps = ros.PoseStamped()
        ps.header.frame_id = plan.waypoints_frame
        ps.header.stamp = stamp
        ps.header.seq = i
        p = ps.pose.position
        p.x, p.y, p.z = wp["position"]
        o = ps.pose.orientation
        o.x, o.y, o.z, o.w = quaternion_of_yaw(wp["yaw"]) if wp["yaw"] is not None else (0, 0, 0, 1)
        path.poses.append(ps)
    return path


_MARKER_TYPES = {"arrow": "ARROW", "cube_list": "CUBE_LIST", "line_strip": "LINE_STRIP"}


def marker_array(ros: Ros, specs: Sequence[MarkerSpec], frame_id: str, stamp: Any) -> Any:
    """The core's marker specs as a visualization_msgs/MarkerArray in `frame_id`."""
    M = ros.Marker
    out = ros.MarkerArray()
    for spec in specs:
        m = M()
        m.header.frame_id = frame_id
        m.header.stamp = stamp
        m.ns, m.id = spec.ns, spec.id
        if spec.kind == "delete_all":
            m.action = M.DELETEALL
            out.markers.append(m)
            continue
        m.type = getattr(M, _MARKER_TYPES[spec.kind])
        m.action = M.ADD
        m.pose.orientation.w = 1.0
        m.scale.x, m.scale.y, m.scale.z = spec.scale
        m.color.r, m.color.g, m.color.b, m.color.a = spec.color
        m.points = [ros.Point(x, y, z) for x, y, z in spec.points]
        m.text = spec.text
        out.markers.append(m)
    return out


# ---------------------------------------------------------------------- the node
class AdapterNode:
    """The ROS interface of one AdapterCore (topics and service: docs/ros.md)."""

    def __init__(self, core: AdapterCore, ros: Ros) -> None:
        self.core = core
        self.ros = ros
        self.rospy = ros.rospy
        self._last_status = 0.0
        self._status_total = -1  # core.inputs.total when ~status was last published
        self._status_lock = threading.Lock()  # statuses go out in the order they are made
        self._markers_lock = threading.Lock()
        self._markers_version = -1  # the world model's version the last ~markers showed
        self.limiter = WarnLimiter()
        core.on_plan = self._publish_plan
        core.on_status = self._publish_status
        rp = self.rospy
        self.pub_plan = rp.Publisher("~plan", ros.String, queue_size=10, latch=True)
        self.pub_next = rp.Publisher("~next_primitive", ros.String, queue_size=10, latch=True)
        self.pub_status = rp.Publisher("~status", ros.String, queue_size=10, latch=True)
        self.pub_path = rp.Publisher("~path", ros.Path, queue_size=10, latch=True)
        self.pub_markers = rp.Publisher("~markers", ros.MarkerArray, queue_size=10, latch=True)
        self.subscribers: list[Any] = []
        self.service: Any = None

    def start(self) -> PlanMessage:
        """Publish the initial plan, then listen to the input topics and the service."""
        self._publish_status()
        self._publish_markers()
        msg = self.core.initial_plan()
        rp, ros = self.rospy, self.ros
        self.subscribers = [
            rp.Subscriber(f"~{topic[1:]}", kind, callback, queue_size=QUEUE_SIZE)
            for topic, kind, callback in (
                ("~pose", ros.PoseStamped, self._on_pose),
                ("~odom", ros.Odometry, self._on_odom),
                ("~perception", ros.String, self._on_perception),
                ("~faults", ros.String, self._on_faults),
            )
        ]
        self.service = rp.Service("~replan", ros.Trigger, self._on_replan)
        return msg

    def tick(self) -> None:
        """The main thread's periodic call: publish ~status when inputs were handled since the
        last one (poses, rejected messages) and it is STATUS_PERIOD_S old. Never raises."""
        try:
            if self.core.inputs.total == self._status_total:
                return
            if time.monotonic() - self._last_status >= STATUS_PERIOD_S:
                self._publish_status()
        except Exception:
            self._warn("~status", "cannot publish ~status", traceback.format_exc())

    # ------------------------------------------------------------------ outputs
    def _publish_plan(self, msg: PlanMessage) -> None:
        rp = self.rospy
        if rp.is_shutdown():
            return
        self.pub_plan.publish(self.ros.String(data=msg.to_json()))
        self.pub_next.publish(self.ros.String(data=json.dumps(next_primitive_message(msg))))
        self.pub_path.publish(path_message(self.ros, msg, rp.Time.now()))
        if msg.feasible:
            rp.loginfo(f"published {msg.summary()} ({msg.seconds:.3f} s, {msg.n_states} states)")
        else:
            rp.logwarn(f"published {msg.summary()}")
        if not msg.within_budget:
            rp.logwarn(
                f"plan {msg.seq} took {msg.latency_s:.3f} s from its cause to publication, over "
                f"the latency budget of {self.core.config.latency_budget_s} s"
            )

    def _publish_status(self, _status: StatusMessage | None = None) -> None:
        """Publish the core's status as it is now (the one passed in may be older)."""
        if self.rospy.is_shutdown():
            return
        with self._status_lock:
            total = self.core.inputs.total
            status = self.core.status()
            self._last_status = time.monotonic()
            self._status_total = total
            self.pub_status.publish(self.ros.String(data=status.to_json()))

    def _publish_markers(self) -> None:
        """Publish ~markers if the world model changed since the last ones."""
        if self.rospy.is_shutdown() or self.core.model.version == self._markers_version:
            return
        with self._markers_lock:
            version, specs = self.core.markers()
            if version == self._markers_version:
                return
            frame = self.core.frame.output_frame
            self.pub_markers.publish(marker_array(self.ros, specs, frame, self.rospy.Time.now()))
            self._markers_version = version

    # ------------------------------------------------------------------ inputs
    def _accept(self, topic: str, apply: Callable[[], str | None]) -> tuple[bool, str | None]:
        """Check and apply one message: (accepted, what it calls for). A rejected message is
        counted and warned about (rate-limited); nothing escapes to rospy."""
        try:
            cause = apply()
        except MessageError as exc:
            self._reject(topic, str(exc))
            return False, None
        except Exception as exc:  # a bug, not the sender's fault: the same, with the traceback
            self._reject(topic, f"{type(exc).__name__}: {show(str(exc))}", traceback.format_exc())
            return False, None
        self.core.inputs.accepted(topic)
        return True, cause

    def _reject(self, topic: str, reason: str, trace: str = "") -> None:
        self.core.inputs.rejected(topic, reason)
        self._warn(topic, f"ignored a {topic} message: {reason}", trace)

    def _warn(self, key: str, text: str, trace: str = "") -> None:
        """Log `text` (with a traceback: as an error) unless `key` has used up its warnings
        (WarnLimiter); the one logged after a pause says how many were held back."""
        held = self.limiter.allow(key)
        if held is None:
            return
        if held:
            text += f" ({held} more {key} warnings held back since the last one)"
        if trace:
            self.rospy.logerr(f"{text}\n{trace}")
        else:
            self.rospy.logwarn(text)

    def _pose(self, topic: str, header: Any, pose: Any) -> str | None:
        where = topic[1:]
        core = self.core
        p, o = pose.position, pose.orientation
        cell, heading = pose_to_state(
            (p.x, p.y, p.z),
            (o.x, o.y, o.z, o.w),
            core.mission.grid,
            header.frame_id,
            core.config.frame_id,
            where,
            core.frame,
        )
        stamp = check_stamp(header.stamp.to_sec(), self.rospy.get_time(), where)
        return "phase" if core.apply_pose(cell, heading, stamp, where) else None

    def _on_pose(self, msg: Any) -> None:
        self._pose_message("~pose", msg.header, msg.pose)

    def _on_odom(self, msg: Any) -> None:
        self._pose_message("~odom", msg.header, msg.pose.pose)

    def _pose_message(self, topic: str, header: Any, pose: Any) -> None:
        _, phase = self._accept(topic, lambda: self._pose(topic, header, pose))
        if phase:  # other poses: ~status from tick(), at most once per STATUS_PERIOD_S
            self._publish_status()

    def _on_perception(self, msg: Any) -> None:
        received = time.monotonic()

        def apply() -> str | None:
            core = self.core
            p = parse_perception(
                msg.data, core.mission.grid, core.frame, core.mission.energy.step_seconds
            )
            return core.apply_perception(p)

        ok, cause = self._accept("~perception", apply)
        if ok:
            try:
                self._publish_markers()
            except Exception:
                self._warn("~markers", "cannot publish ~markers", traceback.format_exc())
            self._event("~perception", cause, received)

    def _on_faults(self, msg: Any) -> None:
        received = time.monotonic()
        core = self.core

        def apply() -> str | None:
            return core.apply_fault(parse_fault(msg.data, core.capabilities(), core.capacity_wh))

        ok, cause = self._accept("~faults", apply)
        if ok and cause is None:
            self._info("~faults", f"fault message changes nothing: {show(msg.data, 200)}")
        if ok:
            self._event("~faults", cause, received)

    def _info(self, topic: str, text: str) -> None:
        if self.limiter.allow(f"{topic} info") is not None:
            self.rospy.loginfo(text)

    def _event(self, topic: str, cause: str | None, received: float) -> None:
        """After an accepted perception or fault: replan for its cause, or publish ~status."""
        try:
            if cause is None:
                self._publish_status()
            elif self.core.replan(cause, received) is None:
                self._info(topic, f"emergency surface ordered: not replanning for '{cause}'")
                self._publish_status()
        except Exception:
            self._warn(topic, f"replan for a {topic} message failed", traceback.format_exc())

    def _on_replan(self, _request: Any) -> Any:
        resp = self.ros.TriggerResponse
        try:
            msg = self.core.replan("replan requested")
        except Exception as exc:
            self.rospy.logerr(f"~replan failed:\n{traceback.format_exc()}")
            return resp(success=False, message=f"replan failed: {exc}")
        if msg is None:
            cur = self.core.current
            why = cur.reason if cur is not None else ""
            return resp(success=False, message=f"emergency surface ordered ({why}): not replanning")
        return resp(success=msg.feasible, message=msg.summary())


# ---------------------------------------------------------------------- a simulated vehicle
def _connected(pub: Any) -> Callable[[], bool]:
    return lambda: bool(pub.get_num_connections() > 0)


LINK_TIMEOUT_S = 20.0  # any wait of the simulated vehicle on the node
_PLAN_SEQ = re.compile(r"^plan (\d+) ")


class RosNodeLink:
    """The simulated vehicle's link to a running node over ROS 1 (sim_bridge.NodeLink):
    ``~odom`` (nav_msgs/Odometry: the pose in metres in the node's frame; the twist is
    left zero, the node ignores it), ``~perception`` and ``~faults`` out; ``~plan`` and
    ``~status`` in; ``~replan`` called. `node` is the node's name (``/auvplan_adapter``),
    `frame_id` its ``~frame_id``. rospy must be initialised (``rospy.init_node``) by the
    caller. Every wait ends within `timeout_s` with a BridgeError saying what it waited for,
    and with `budget_s` (None: no bound) all of them end once the link is that old, so a
    whole run is bounded too.

    settle: the node's ``~status`` counts, per input topic, the messages it took; the link
    waits for a status that counts every message it sent (a perception or fault brings one
    out at once, after any replan it caused; poses within about a second)."""

    def __init__(
        self,
        ros: Ros,
        node: str,
        frame_id: str,
        timeout_s: float = LINK_TIMEOUT_S,
        budget_s: float | None = None,
    ) -> None:
        rp = ros.rospy
        self.ros, self.rospy, self.timeout_s = ros, rp, timeout_s
        self._end = None if budget_s is None else time.monotonic() + budget_s
        self.budget_s = budget_s
        self._frame_id = frame_id
        self.node = node.rstrip("/")
        self._cond = threading.Condition()
        self.plans: dict[int, PlanMessage] = {}
        self.status: StatusMessage | None = None
        self.sent = {"~odom": 0, "~perception": 0, "~faults": 0}
        self._subs = [
            rp.Subscriber(f"{self.node}/plan", ros.String, self._on_plan, queue_size=100),
            rp.Subscriber(f"{self.node}/status", ros.String, self._on_status, queue_size=100),
        ]
        self._odom = rp.Publisher(f"{self.node}/odom", ros.Odometry, queue_size=100)
        self._perception = rp.Publisher(f"{self.node}/perception", ros.String, queue_size=100)
        self._faults = rp.Publisher(f"{self.node}/faults", ros.String, queue_size=100)
        self._replan = rp.ServiceProxy(f"{self.node}/replan", ros.Trigger)
        for pub in (self._odom, self._perception, self._faults):
            self._wait(_connected(pub), f"the node subscribed to {pub.name}")

    @property
    def frame_id(self) -> str:
        return self._frame_id

    def close(self) -> None:
        for sub in self._subs:
            sub.unregister()
        for pub in (self._odom, self._perception, self._faults):
            pub.unregister()

    # ------------------------------------------------------------------ in
    def _on_plan(self, msg: Any) -> None:
        plan = PlanMessage.from_json(msg.data)
        with self._cond:
            self.plans[plan.seq] = plan
            self._cond.notify_all()

    def _on_status(self, msg: Any) -> None:
        status = StatusMessage.from_json(msg.data)
        with self._cond:
            self.status = status
            self._cond.notify_all()

    def _deadline(self) -> float:
        """When the wait starting now must end: `timeout_s` from now, or the budget's end."""
        deadline = time.monotonic() + self.timeout_s
        return deadline if self._end is None else min(deadline, self._end)

    def _late(self, what: str) -> BridgeError:
        if self._end is not None and time.monotonic() >= self._end:
            return BridgeError(f"the run used up its {self.budget_s} s on {self.node}: {what}")
        return BridgeError(f"no answer from {self.node} in {self.timeout_s} s: {what}")

    def _wait(self, done: Callable[[], bool], what: str) -> None:
        deadline = self._deadline()
        with self._cond:
            while not done():
                left = deadline - time.monotonic()
                if left <= 0 or self.rospy.is_shutdown():
                    raise self._late(what)
                self._cond.wait(min(left, 0.05))

    # ------------------------------------------------------------------ out
    def pose(self, position: list[float], yaw: float) -> None:
        m = self.ros.Odometry()
        m.header.frame_id = self._frame_id
        m.header.stamp = self.rospy.Time.now()
        p, o = m.pose.pose.position, m.pose.pose.orientation
        p.x, p.y, p.z = position
        o.x, o.y, o.z, o.w = quaternion_of_yaw(yaw)
        self._send("~odom", self._odom, m)

    def perception(self, text: str) -> None:
        self._send("~perception", self._perception, self.ros.String(data=text))

    def fault(self, text: str) -> None:
        self._send("~faults", self._faults, self.ros.String(data=text))

    def _send(self, topic: str, pub: Any, msg: Any) -> None:
        with self._cond:
            self.sent[topic] += 1
        pub.publish(msg)

    def settle(self) -> None:
        def taken() -> bool:
            st = self.status
            if st is None:
                return False
            for topic, n in self.sent.items():
                counts = st.inputs.get(topic, {})
                if counts.get("rejected", 0):
                    raise BridgeError(
                        f"{self.node} rejected a {topic} message: {counts.get('last_error')}"
                    )
                if counts.get("accepted", 0) < n:
                    return False
            return True

        self._wait(taken, f"~status counting the messages sent ({self.sent})")

    # ------------------------------------------------------------------ plans
    def initial_plan(self) -> PlanMessage:
        self._wait(lambda: 1 in self.plans, "the initial plan (seq 1) on ~plan")
        return self.plans[1]

    def replan(self) -> PlanMessage:
        box: dict[str, Any] = {}

        def call() -> None:
            try:
                self._replan.wait_for_service(timeout=self.timeout_s)
                box["answer"] = self._replan()
            except Exception as exc:  # reported below, as a BridgeError
                box["error"] = exc

        t = threading.Thread(target=call, daemon=True)  # a service call has no timeout
        t.start()
        t.join(max(0.0, self._deadline() - time.monotonic()))
        if t.is_alive():
            raise self._late("the ~replan service's answer")
        if "error" in box:
            raise BridgeError(f"{self.node}/replan failed: {box['error']}")
        m = _PLAN_SEQ.match(box["answer"].message)
        if m is None:  # an emergency surface ordered earlier: the plan in force
            self._wait(lambda: self.status is not None, "~status")
            assert self.status is not None
            seq = self.status.plan_seq
        else:
            seq = int(m.group(1))
        self._wait(lambda: seq in self.plans, f"plan {seq} on ~plan")
        return self.plans[seq]
