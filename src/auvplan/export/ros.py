"""A run as a ROS 2 bag (MCAP storage, CDR) or a ROS 1 bag: `auvplan run --rosbag2 DIR`,
`--rosbag1 FILE.bag`, `auvplan export`.

Standard messages only, serialized by ``rosbags`` (the ``viz`` extra) from its type
stores (ROS 2: Jazzy's definitions, bag format 9; ROS 1: Noetic's), so `ros2 bag info`,
`ros2 bag play`, rviz, Foxglove and PlotJuggler read them as they are:

============== ================================== =============================================
topic          type                               content
============== ================================== =============================================
/tf            tf2_msgs/TFMessage                 world -> vehicle, one per pose
/vehicle/pose  geometry_msgs/PoseStamped          the start pose, then one per step
/plan          nav_msgs/Path                      each plan's path, at each replan
/scene         visualization_msgs/MarkerArray     pipeline, obstacles, currents, mission area
/scene/vehicle visualization_msgs/MarkerArray     hull, camera field of view (frame_locked)
/scene/whale   visualization_msgs/MarkerArray     whale, belief mean and particles
/status        std_msgs/String                    JSON: executive status and battery, per step
/events        std_msgs/String                    JSON: events, adapter calls, the end
============== ================================== =============================================

Each MarkerArray holds the full content of its layer (namespace = entity id), with DELETE
markers for what left it, and the scene topics are latched (ROS 2: transient local, depth
1; ROS 1: latching), so a late rviz sees the scene. Stamps are simulation time.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Literal

import numpy as np

from auvplan.export import files, topics
from auvplan.export import scene as sc

__all__ = ["RosMessages", "write_rosbag1", "write_rosbag2"]

Flavour = Literal["ros1", "ros2"]


class RosMessages:
    """The timeline as ROS messages of one type store (ROS 1 Noetic or ROS 2 Jazzy)."""

    def __init__(self, flavour: Flavour):
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        self.flavour = flavour
        if flavour == "ros1":
            self.typestore = get_typestore(Stores.ROS1_NOETIC)
            # not in rosbags' Noetic store; the definition of tf2_msgs/TFMessage (its MD5
            # sum is the one ROS 1 computes, 94810edda583a504dfda3829e70d7eec)
            self.typestore.register(
                get_types_from_msg(
                    "geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"
                )
            )
        else:
            self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self._markers: dict[str, dict[str, int]] = {}  # topic -> entity id -> markers sent

    # -------------------------------------------------------------- construction
    def new(self, msgtype: str, **values: Any) -> Any:
        """A message of `msgtype` with `values`; every field not given gets its zero."""
        ts = self.typestore
        cls = ts.types[msgtype]
        kwargs: dict[str, Any] = {}
        for name, desc in ts.fielddefs[msgtype][1]:
            if name in values:
                kwargs[name] = values[name]
            else:
                kwargs[name] = self._zero(desc)
        return cls(**kwargs)

    def _zero(self, desc: Any) -> Any:
        from rosbags.interfaces import Nodetype

        kind, sub = desc
        if kind == Nodetype.NAME:
            return self.new(sub)
        if kind == Nodetype.BASE:
            typ = sub[0]
            if typ == "string":
                return ""
            if typ == "bool":
                return False
            return 0.0 if typ.startswith("float") else 0
        if kind == Nodetype.SEQUENCE:
            inner = sub[0]
            if inner[0] == Nodetype.BASE and inner[1][0] != "string":
                return np.array([], dtype=_dtype(inner[1][0]))
            return []
        if kind == Nodetype.ARRAY:
            inner, n = sub
            if inner[0] == Nodetype.BASE and inner[1][0] != "string":
                return np.zeros(n, dtype=_dtype(inner[1][0]))
            return [self._zero(inner) for _ in range(n)]
        raise TypeError(f"no zero for {desc!r}")

    def serialize(self, message: Any, msgtype: str) -> bytes:
        if self.flavour == "ros1":
            return bytes(self.typestore.serialize_ros1(message, msgtype))
        return bytes(self.typestore.serialize_cdr(message, msgtype))

    # -------------------------------------------------------------- the timeline
    def messages(self, timeline: sc.Timeline) -> Iterator[tuple[str, str, Any, int]]:
        """(topic, msgtype, message, stamp in ns) of every item, in time order."""
        string = "std_msgs/msg/String"
        for item in timeline.items:
            if isinstance(item, sc.VehiclePose):
                yield topics.TF, topics.ROS2[topics.TF], self.tf(item), item.t_ns
                pose = self.pose_stamped(item.pose, item.t_ns)
                yield topics.POSE, topics.ROS2[topics.POSE], pose, item.t_ns
            elif isinstance(item, sc.Status):
                text = json.dumps(dict(item.values), allow_nan=False)
                yield topics.STATUS, string, self.new(string, data=text), item.t_ns
            elif isinstance(item, sc.PlanPath):
                path = self.new(
                    topics.ROS2[topics.PLAN],
                    header=self.header(item.t_ns, sc.WORLD_FRAME),
                    poses=[self.pose_stamped(p, item.t_ns) for p in item.poses],
                )
                yield topics.PLAN, topics.ROS2[topics.PLAN], path, item.t_ns
            elif isinstance(item, sc.SceneChange):
                topic = topics.SCENE_TOPICS[item.layer]
                yield topic, topics.ROS2[topic], self.marker_array(topic, item), item.t_ns
            elif isinstance(item, sc.LogEntry):
                entry = {
                    "step": item.step,
                    "time_s": item.t_ns / 1e9,
                    "level": item.level,
                    "source": item.source,
                    "kind": item.kind,
                    "message": item.message,
                    "data": dict(item.data),
                }
                text = json.dumps(entry, allow_nan=False, default=str)
                yield topics.EVENTS, string, self.new(string, data=text), item.t_ns

    def header(self, t_ns: int, frame: str) -> Any:
        stamp = self.new(
            "builtin_interfaces/msg/Time", sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000
        )
        return self.new("std_msgs/msg/Header", stamp=stamp, frame_id=frame)

    def point(self, v: sc.Vec3) -> Any:
        return self.new("geometry_msgs/msg/Point", x=v[0], y=v[1], z=v[2])

    def quaternion(self, q: tuple[float, float, float, float]) -> Any:
        return self.new("geometry_msgs/msg/Quaternion", x=q[0], y=q[1], z=q[2], w=q[3])

    def pose(self, position: sc.Vec3, q: tuple[float, float, float, float] = (0, 0, 0, 1)) -> Any:
        return self.new(
            "geometry_msgs/msg/Pose", position=self.point(position), orientation=self.quaternion(q)
        )

    def pose_stamped(self, p: sc.Pose, t_ns: int) -> Any:
        return self.new(
            "geometry_msgs/msg/PoseStamped",
            header=self.header(t_ns, sc.WORLD_FRAME),
            pose=self.pose(p.position, p.quaternion),
        )

    def tf(self, item: sc.VehiclePose) -> Any:
        p = item.pose
        transform = self.new(
            "geometry_msgs/msg/Transform",
            translation=self.new(
                "geometry_msgs/msg/Vector3", x=p.position[0], y=p.position[1], z=p.position[2]
            ),
            rotation=self.quaternion(p.quaternion),
        )
        stamped = self.new(
            "geometry_msgs/msg/TransformStamped",
            header=self.header(item.t_ns, sc.WORLD_FRAME),
            child_frame_id=sc.VEHICLE_FRAME,
            transform=transform,
        )
        return self.new("tf2_msgs/msg/TFMessage", transforms=[stamped])

    # -------------------------------------------------------------- markers
    def marker_array(self, topic: str, change: sc.SceneChange) -> Any:
        sent = self._markers.setdefault(topic, {})
        markers: list[Any] = []
        for entity in change.entities:
            mine = list(self.entity_markers(entity, change.t_ns))
            markers += mine
            markers += [
                self.marker(entity.id, k, change.t_ns, entity.frame, action=2)
                for k in range(len(mine), sent.get(entity.id, 0))
            ]
            sent[entity.id] = len(mine)
        for gone in change.deleted:
            markers += [
                self.marker(gone, k, change.t_ns, sc.WORLD_FRAME, action=2)
                for k in range(sent.pop(gone, 0))
            ]
        return self.new("visualization_msgs/msg/MarkerArray", markers=markers)

    def marker(self, ns: str, mid: int, t_ns: int, frame: str, **values: Any) -> Any:
        values.setdefault("pose", self.pose((0.0, 0.0, 0.0)))  # an identity, never a zero
        return self.new(
            "visualization_msgs/msg/Marker",
            header=self.header(t_ns, frame),
            ns=ns,
            id=mid,
            frame_locked=frame != sc.WORLD_FRAME,
            **values,
        )

    def entity_markers(self, e: sc.Entity, t_ns: int) -> Iterator[Any]:
        k = 0

        def vec(v: sc.Vec3) -> Any:
            return self.new("geometry_msgs/msg/Vector3", x=v[0], y=v[1], z=v[2])

        def colour(c: sc.RGBA) -> Any:
            return self.new("std_msgs/msg/ColorRGBA", r=c[0], g=c[1], b=c[2], a=c[3])

        def mk(kind: int, **values: Any) -> Any:
            nonlocal k
            k += 1
            return self.marker(e.id, k - 1, t_ns, e.frame, type=kind, action=0, **values)

        for b in e.boxes:
            yield mk(1, pose=self.pose(b.centre), scale=vec(b.size), color=colour(b.colour))
        for s in e.spheres:
            yield mk(2, pose=self.pose(s.centre), scale=vec(s.size), color=colour(s.colour))
        for ln in e.lines:
            yield mk(
                5 if ln.segments else 4,
                scale=vec((ln.width, 0.0, 0.0)),
                color=colour(ln.colour),
                points=[self.point(p) for p in ln.points],
            )
        for a in e.arrows:
            yield mk(
                0,
                scale=vec((0.08 * a.length, 0.22 * a.length, 0.3 * a.length)),
                color=colour(a.colour),
                points=[self.point(a.tail), self.point(a.head)],
            )
        for tri in e.triangles:
            yield mk(
                11,
                scale=vec((1.0, 1.0, 1.0)),
                color=colour(tri.colour),
                points=[self.point(p) for p in tri.points],
            )
        for p in e.points:
            yield mk(
                7,
                scale=vec((p.size, p.size, p.size)),
                color=colour(p.colour),
                points=[self.point(q) for q in p.points],
            )
        for t in e.texts:
            yield mk(
                9,
                pose=self.pose(t.position),
                scale=vec((0.0, 0.0, t.size)),
                color=colour(t.colour),
                text=t.text,
            )


def _dtype(ros_type: str) -> Any:
    return {
        "bool": np.bool_,
        "byte": np.uint8,
        "char": np.uint8,
        "int8": np.int8,
        "uint8": np.uint8,
        "int16": np.int16,
        "uint16": np.uint16,
        "int32": np.int32,
        "uint32": np.uint32,
        "int64": np.int64,
        "uint64": np.uint64,
        "float32": np.float32,
        "float64": np.float64,
    }[ros_type]


_LATCHED = (topics.SCENE, topics.SCENE_VEHICLE, topics.SCENE_WHALE)


def write_rosbag2(timeline: sc.Timeline, path: str | Path, option: str = "--rosbag2") -> Path:
    """Write `timeline` as a ROS 2 bag directory `path` (which must not exist): format
    version 9, MCAP storage, CDR. Returns the path."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability
    from rosbags.interfaces import QosTime as QT
    from rosbags.rosbag2 import StoragePlugin, Writer

    ros = RosMessages("ros2")
    zero = QT(0, 0)
    latched = Qos(
        QosHistory.KEEP_LAST,
        1,
        QosReliability.RELIABLE,
        QosDurability.TRANSIENT_LOCAL,
        zero,
        zero,
        QosLiveliness.AUTOMATIC,
        zero,
        False,
    )
    target = Path(path)
    with files.atomic_dir(target, option) as tmp:
        writer = Writer(tmp, version=9, storage_plugin=StoragePlugin.MCAP)
        writer.open()
        try:
            conns = {}
            for topic, msgtype in _connections():
                conns[topic] = writer.add_connection(
                    topic,
                    msgtype,
                    typestore=ros.typestore,
                    offered_qos_profiles=[latched] if topic in _LATCHED else [],
                )
            for topic, msgtype, msg, t_ns in ros.messages(timeline):
                writer.write(conns[topic], t_ns, ros.serialize(msg, msgtype))
        finally:
            writer.close()
    return target


def write_rosbag1(timeline: sc.Timeline, path: str | Path, option: str = "--rosbag1") -> Path:
    """Write `timeline` as a ROS 1 bag file `path` (replaced if it exists). Returns it."""
    from rosbags.rosbag1 import Writer

    ros = RosMessages("ros1")
    target = Path(path)
    with files.atomic_file(target, option) as tmp:
        writer = Writer(tmp)
        writer.open()
        try:
            conns = {}
            for topic, msgtype in _connections():
                conns[topic] = writer.add_connection(
                    topic,
                    msgtype,
                    typestore=ros.typestore,
                    callerid="/auvplan",
                    latching=1 if topic in _LATCHED else 0,
                )
            for topic, msgtype, msg, t_ns in ros.messages(timeline):
                writer.write(conns[topic], t_ns, ros.serialize(msg, msgtype))
        finally:
            writer.close()
    return target


def _connections() -> list[tuple[str, str]]:
    return list(topics.ROS2.items())
