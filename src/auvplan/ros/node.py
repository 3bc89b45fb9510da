"""The mission adapter as a ROS 1 node (thesis 2.3.1: LUMA's software runs on ROS).

The node is split by job, one module each (docs/ros.md, "Source"):

- auvplan.ros.config: the parameters (:class:`NodeConfig`) and the pose frame
  (:class:`~auvplan.ros.config.PoseFrame`: grid cells, or metres in ENU or NED);
- auvplan.ros.core: :class:`AdapterCore`, the state and the replanning, sharing the
  executive's task objects and capability check; no rospy;
- auvplan.ros.wiring: :class:`AdapterNode`, the rospy topics and service around a core;
- auvplan.ros.lifecycle: :func:`run_node`, start-up, signals, the main loop, exit codes.

This module gathers their public names, so `from auvplan.ros.node import ...` keeps
working. Importing it imports no rospy.
"""

from __future__ import annotations

from auvplan.ros.config import (
    ALGORITHMS,
    DEFAULT_FRAME_ID,
    DEFAULT_LATENCY_BUDGET_S,
    NodeConfig,
    PoseFrame,
    check_config,
    configured_mission,
    read_params,
)
from auvplan.ros.core import (
    INPUT_TOPICS,
    REASON_CHARS,
    WARN_BURST,
    WARN_PERIOD_S,
    AdapterCore,
    InputStats,
    MarkerSpec,
    Snapshot,
    WarnLimiter,
    check_plan,
    world_markers,
)
from auvplan.ros.lifecycle import NODE_NAME, SignalStop, run_node
from auvplan.ros.wiring import (
    DEBIAN_PACKAGES,
    QUEUE_SIZE,
    STATUS_PERIOD_S,
    AdapterNode,
    Ros,
    RosUnavailable,
    load_ros,
    ros_missing_message,
)

__all__ = [
    "ALGORITHMS",
    "DEBIAN_PACKAGES",
    "DEFAULT_FRAME_ID",
    "DEFAULT_LATENCY_BUDGET_S",
    "INPUT_TOPICS",
    "NODE_NAME",
    "QUEUE_SIZE",
    "REASON_CHARS",
    "STATUS_PERIOD_S",
    "WARN_BURST",
    "WARN_PERIOD_S",
    "AdapterCore",
    "AdapterNode",
    "InputStats",
    "MarkerSpec",
    "NodeConfig",
    "PoseFrame",
    "Ros",
    "RosUnavailable",
    "SignalStop",
    "Snapshot",
    "WarnLimiter",
    "check_config",
    "check_plan",
    "configured_mission",
    "load_ros",
    "read_params",
    "ros_missing_message",
    "run_node",
    "world_markers",
]
