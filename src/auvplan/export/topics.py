"""The topics every export writes, and their schemas (docs/reports.md lists them).

The Foxglove files (``--mcap``, ``--live``) use Foxglove's well-known protobuf schemas; the
ROS bags (``--rosbag2``, ``--rosbag1``) standard ROS messages, on the same topic names
where the content is the same.
"""

from __future__ import annotations

TF = "/tf"
POSE = "/vehicle/pose"
PLAN = "/plan"
SCENE = "/scene"
SCENE_VEHICLE = "/scene/vehicle"
SCENE_WHALE = "/scene/whale"
STATUS = "/status"
LOG = "/log"
EVENTS = "/events"

#: The scene layer (export/scene.py) each scene topic carries.
SCENE_TOPICS = {"world": SCENE, "vehicle": SCENE_VEHICLE, "whale": SCENE_WHALE}

#: Foxglove (MCAP, live): topic -> schema name.
FOXGLOVE = {
    TF: "foxglove.FrameTransform",
    POSE: "foxglove.PoseInFrame",
    PLAN: "foxglove.PosesInFrame",
    SCENE: "foxglove.SceneUpdate",
    SCENE_VEHICLE: "foxglove.SceneUpdate",
    SCENE_WHALE: "foxglove.SceneUpdate",
    LOG: "foxglove.Log",
    STATUS: "auvplan.Status",
}

#: ROS 2 bags: topic -> message type (ROS 1 bags: the same without "/msg").
ROS2 = {
    TF: "tf2_msgs/msg/TFMessage",
    POSE: "geometry_msgs/msg/PoseStamped",
    PLAN: "nav_msgs/msg/Path",
    SCENE: "visualization_msgs/msg/MarkerArray",
    SCENE_VEHICLE: "visualization_msgs/msg/MarkerArray",
    SCENE_WHALE: "visualization_msgs/msg/MarkerArray",
    STATUS: "std_msgs/msg/String",
    EVENTS: "std_msgs/msg/String",
}


def ros1_type(msgtype: str) -> str:
    """ "geometry_msgs/msg/PoseStamped" -> "geometry_msgs/PoseStamped"."""
    return msgtype.replace("/msg/", "/")
