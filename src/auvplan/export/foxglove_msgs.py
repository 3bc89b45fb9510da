"""The timeline as Foxglove messages (the SDK's well-known protobuf schemas) and the JSON
status, for the MCAP writer (mcap.py) and the live server (live.py).

Needs the optional dependency ``foxglove-sdk`` (the ``viz`` extra).
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import foxglove
from foxglove import Context, Schema
from foxglove.channels import (
    FrameTransformChannel,
    LogChannel,
    PoseInFrameChannel,
    PosesInFrameChannel,
    SceneUpdateChannel,
)
from foxglove.messages import (
    ArrowPrimitive,
    Color,
    CubePrimitive,
    FrameTransform,
    KeyValuePair,
    LinePrimitive,
    LinePrimitiveLineType,
    Log,
    LogLevel,
    Point3,
    Pose,
    PoseInFrame,
    PosesInFrame,
    Quaternion,
    SceneEntity,
    SceneEntityDeletion,
    SceneEntityDeletionType,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Timestamp,
    TriangleListPrimitive,
    Vector3,
)

from auvplan.export import scene as sc
from auvplan.export import topics

__all__ = ["STATUS_SCHEMA", "Channels", "messages"]

#: The JSON schema of /status (every key of export.scene's Status values).
STATUS_SCHEMA: dict[str, Any] = {
    "title": "auvplan.Status",
    "description": "The executive's status and the battery after each step (step 0: start)",
    "type": "object",
    "properties": {
        "step": {"type": "integer"},
        "time_s": {"type": "number", "description": "simulation time"},
        "primitive": {"type": "string", "description": "primitive with its arguments"},
        "primitive_name": {"type": "string"},
        "action": {"type": "string", "description": "the simple action of the step"},
        "heading": {"type": "string", "enum": ["N", "E", "S", "W"]},
        "cell": {"type": "array", "items": {"type": "integer"}},
        "x_m": {"type": "number"},
        "y_m": {"type": "number"},
        "z_m": {"type": "number", "description": "up; -depth"},
        "depth_m": {"type": "number"},
        "battery_wh": {"type": "number"},
        "battery_fraction": {"type": "number"},
        "energy_wh": {"type": "number", "description": "energy of the step"},
        "energy_used_wh": {"type": "number"},
        "replans": {"type": "integer", "description": "replans so far"},
        "pushed": {"type": "boolean", "description": "a current pushed the vehicle"},
        "contact": {"type": "boolean", "description": "the move hit an obstacle"},
        "phase": {"type": ["integer", "null"]},
        "whale_perceived": {"type": "boolean"},
    },
}

_LIST, _STRIP = LinePrimitiveLineType.LineList, LinePrimitiveLineType.LineStrip
_LEVEL = {
    "debug": LogLevel.Debug,
    "info": LogLevel.Info,
    "warning": LogLevel.Warning,
    "error": LogLevel.Error,
}


class Channels:
    """One channel per topic (topics.FOXGLOVE) on `context`."""

    def __init__(self, context: Context):
        self.by_topic: dict[str, Any] = {
            topics.TF: FrameTransformChannel(topics.TF, context=context),
            topics.POSE: PoseInFrameChannel(topics.POSE, context=context),
            topics.PLAN: PosesInFrameChannel(topics.PLAN, context=context),
            topics.SCENE: SceneUpdateChannel(topics.SCENE, context=context),
            topics.SCENE_VEHICLE: SceneUpdateChannel(topics.SCENE_VEHICLE, context=context),
            topics.SCENE_WHALE: SceneUpdateChannel(topics.SCENE_WHALE, context=context),
            topics.LOG: LogChannel(topics.LOG, context=context),
            topics.STATUS: foxglove.Channel(
                topics.STATUS,
                message_encoding="json",
                schema=Schema(
                    name="auvplan.Status",
                    encoding="jsonschema",
                    data=json.dumps(STATUS_SCHEMA).encode(),
                ),
                context=context,
            ),
        }

    def log(self, topic: str, message: Any, t_ns: int, sink_id: int | None = None) -> None:
        self.by_topic[topic].log(message, log_time=t_ns, sink_id=sink_id)

    def close(self) -> None:
        for ch in self.by_topic.values():
            ch.close()


def messages(timeline: sc.Timeline) -> Iterator[tuple[str, Any, int]]:
    """(topic, message, log time in ns) of every item, in time order. /status messages
    are dicts (JSON), the others Foxglove message objects."""
    for item in timeline.items:
        stamp = _stamp(item.t_ns)
        if isinstance(item, sc.VehiclePose):
            p = item.pose
            yield (
                topics.TF,
                FrameTransform(
                    timestamp=stamp,
                    parent_frame_id=sc.WORLD_FRAME,
                    child_frame_id=sc.VEHICLE_FRAME,
                    translation=_vec(p.position),
                    rotation=_quat(p.quaternion),
                ),
                item.t_ns,
            )
            yield (
                topics.POSE,
                PoseInFrame(timestamp=stamp, frame_id=sc.WORLD_FRAME, pose=_pose(p)),
                item.t_ns,
            )
        elif isinstance(item, sc.Status):
            yield topics.STATUS, dict(item.values), item.t_ns
        elif isinstance(item, sc.PlanPath):
            yield (
                topics.PLAN,
                PosesInFrame(
                    timestamp=stamp,
                    frame_id=sc.WORLD_FRAME,
                    poses=[_pose(p) for p in item.poses],
                ),
                item.t_ns,
            )
        elif isinstance(item, sc.SceneChange):
            yield topics.SCENE_TOPICS[item.layer], scene_update(item), item.t_ns
        elif isinstance(item, sc.LogEntry):
            yield (
                topics.LOG,
                Log(
                    timestamp=stamp,
                    level=_LEVEL[item.level],
                    message=item.message,
                    name=f"auvplan.{item.source}",
                    file=item.kind,
                    line=item.step,
                ),
                item.t_ns,
            )


def scene_update(change: sc.SceneChange) -> SceneUpdate:
    stamp = _stamp(change.t_ns)
    return SceneUpdate(
        deletions=[
            SceneEntityDeletion(timestamp=stamp, type=SceneEntityDeletionType.MatchingId, id=i)
            for i in change.deleted
        ],
        entities=[_entity(e, stamp) for e in change.entities],
    )


def _entity(e: sc.Entity, stamp: Timestamp) -> SceneEntity:
    return SceneEntity(
        timestamp=stamp,
        frame_id=e.frame,
        id=e.id,
        frame_locked=e.frame != sc.WORLD_FRAME,
        metadata=[KeyValuePair(key="kind", value=e.kind)]
        + [KeyValuePair(key=k, value=v) for k, v in e.info],
        cubes=[
            CubePrimitive(pose=_at(b.centre), size=_vec(b.size), color=_colour(b.colour))
            for b in e.boxes
        ],
        spheres=[
            SpherePrimitive(pose=_at(s.centre), size=_vec(s.size), color=_colour(s.colour))
            for s in e.spheres
        ]
        + [
            SpherePrimitive(
                pose=_at(pt), size=_vec((p.size, p.size, p.size)), color=_colour(p.colour)
            )
            for p in e.points
            for pt in p.points
        ],
        lines=[
            LinePrimitive(
                type=_LIST if ln.segments else _STRIP,
                pose=_at((0.0, 0.0, 0.0)),
                thickness=ln.width,
                scale_invariant=False,
                points=[_point(p) for p in ln.points],
                color=_colour(ln.colour),
            )
            for ln in e.lines
        ],
        arrows=[
            ArrowPrimitive(
                pose=Pose(position=_vec(a.tail), orientation=_quat(a.quaternion)),
                shaft_length=0.7 * a.length,
                shaft_diameter=0.08 * a.length,
                head_length=0.3 * a.length,
                head_diameter=0.22 * a.length,
                color=_colour(a.colour),
            )
            for a in e.arrows
        ],
        triangles=[
            TriangleListPrimitive(
                pose=_at((0.0, 0.0, 0.0)),
                points=[_point(p) for p in t.points],
                color=_colour(t.colour),
            )
            for t in e.triangles
        ],
        texts=[
            TextPrimitive(
                pose=_at(t.position),
                billboard=True,
                font_size=t.size,
                scale_invariant=False,
                color=_colour(t.colour),
                text=t.text,
            )
            for t in e.texts
        ],
    )


# ---------------------------------------------------------------------- small conversions
def _stamp(t_ns: int) -> Timestamp:
    return Timestamp(t_ns // 1_000_000_000, t_ns % 1_000_000_000)


def _vec(v: sc.Vec3) -> Vector3:
    return Vector3(x=v[0], y=v[1], z=v[2])


def _point(v: sc.Vec3) -> Point3:
    return Point3(x=v[0], y=v[1], z=v[2])


def _quat(q: tuple[float, float, float, float]) -> Quaternion:
    return Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])


def _pose(p: sc.Pose) -> Pose:
    return Pose(position=_vec(p.position), orientation=_quat(p.quaternion))


def _at(v: sc.Vec3) -> Pose:
    return Pose(position=_vec(v), orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))


def _colour(c: sc.RGBA) -> Color:
    return Color(r=c[0], g=c[1], b=c[2], a=c[3])
