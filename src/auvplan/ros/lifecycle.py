"""The node's process lifecycle: start-up, the main loop, signals and exit codes.

:func:`run_node` loads ROS (auvplan.ros.wiring.load_ros), checks the master, starts rospy
with its own signal handlers off, reads the configuration (auvplan.ros.config), builds the
core (auvplan.ros.core) and its wiring, then waits in the main thread for SIGINT, SIGTERM
or ROS's shutdown, publishing the ~status that inputs left pending. :func:`fly_mission`
runs the simulated vehicle of auvplan.ros.sim_bridge against a running node
(``auvplan ros-sim``). Exit code 0 when the
node was stopped, 2 when ROS, the master or the configuration is missing or wrong (the
message says which, without a traceback). The node starts no thread of its own. The
reference is docs/ros.md.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from typing import Any

from auvplan.errors import AuvplanError
from auvplan.ros.config import configured_mission, read_params
from auvplan.ros.core import AdapterCore
from auvplan.ros.sim_bridge import BridgeError, run_bridged
from auvplan.ros.wiring import LINK_TIMEOUT_S, AdapterNode, RosNodeLink, RosUnavailable, load_ros
from auvplan.sim.log import RunLog

NODE_NAME = "auvplan_adapter"


def _fail(message: str, rospy: Any = None) -> int:
    if rospy is not None:
        rospy.logfatal(message)
    else:
        sys.stderr.write(f"auvplan: error: {message}\n")
        sys.stderr.flush()
    return 2


class SignalStop:
    """SIGINT and SIGTERM handling that cannot deadlock rospy.

    rospy's own handler runs the node's shutdown (XML-RPC calls to the master) inside the
    signal handler; when the signal lands while the main thread is itself in an XML-RPC
    call (publishing a latched topic, logging to /rosout, registering a topic) both wait on
    the same connection and the node hangs. So rospy's handlers are disabled and this one
    only records the signal: the main thread shuts rospy down when it next looks, within
    POLL_S. In the pure computation of start-up (loading the mission, compiling the solver's
    kernels), where no rospy call is in flight, it interrupts at once.
    """

    POLL_S = 0.1

    def __init__(self) -> None:
        self.signum: int | None = None
        self._interruptible = False
        self._old: dict[int, Any] = {}

    def install(self) -> None:
        if threading.current_thread() is not threading.main_thread():
            return  # signals go to the main thread's owner
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._old[sig] = signal.signal(sig, self._handler)

    def restore(self) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old.clear()

    def _handler(self, signum: int, _frame: Any) -> None:
        self.signum = signum
        if self._interruptible:
            self._interruptible = False
            raise KeyboardInterrupt

    @contextlib.contextmanager
    def interruptible(self) -> Iterator[None]:
        if self.signum is not None:
            raise KeyboardInterrupt
        self._interruptible = True
        try:
            yield
        finally:
            self._interruptible = False

    @property
    def requested(self) -> bool:
        return self.signum is not None


def run_node(
    mission: str | None = None,
    ros_args: Sequence[str] = (),
    node_name: str = NODE_NAME,
) -> int:
    """Run the node until SIGINT, SIGTERM or ROS shuts it down: exit code 0; 2 when ROS,
    the master or the configuration is missing or wrong (the message says which)."""
    stop = SignalStop()
    stop.install()
    try:
        return _run(stop, mission, ros_args, node_name)
    finally:
        stop.restore()


def _run(stop: SignalStop, mission: str | None, ros_args: Sequence[str], node_name: str) -> int:
    try:
        ros = load_ros()
    except RosUnavailable as exc:
        return _fail(str(exc))
    rospy = ros.rospy
    import rosgraph

    if not rosgraph.is_master_online():
        uri = rosgraph.get_master_uri()
        return _fail(f"no ROS master at {uri}: start roscore, or set ROS_MASTER_URI")
    argv = [sys.argv[0] if sys.argv else "auvplan", *ros_args]

    def shutdown() -> int:
        if not rospy.is_shutdown():
            name = signal.Signals(stop.signum).name if stop.signum is not None else "request"
            rospy.signal_shutdown(name)
        return 0

    try:
        try:
            rospy.init_node(node_name, argv=argv, disable_signals=True)
        except rospy.exceptions.ROSInitException as exc:
            return shutdown() if stop.requested else _fail(f"rospy.init_node failed: {exc}")
        config = read_params(rospy.has_param, rospy.get_param, rospy.set_param, mission)
        rospy.set_param("~latency_budget_s", config.latency_budget_s)
        rospy.set_param("~frame_id", config.frame_id)
        with stop.interruptible():
            core_mission = configured_mission(config)
            core = AdapterCore(core_mission, config)
        rospy.set_param("~algorithm", core_mission.spec.adapter.algorithm)
        if stop.requested:
            return shutdown()
        node = AdapterNode(core, ros)
        first = node.start()
        rospy.loginfo(
            f"mission adapter ready: mission {core_mission.name}, algorithm "
            f"{core_mission.spec.adapter.algorithm}, initial plan {first.seq}"
        )
        while not stop.requested and not rospy.is_shutdown():
            time.sleep(stop.POLL_S)
            node.tick()
        return shutdown()
    except KeyboardInterrupt:
        return shutdown()
    except AuvplanError as exc:
        code = _fail(str(exc), rospy)
        shutdown()
        return code
    except Exception:
        if rospy.is_shutdown() or stop.requested:
            return shutdown()
        raise


# ---------------------------------------------------------------------- a simulated vehicle
SIM_NODE_NAME = "auvplan_sim"


def fly_mission(
    mission: str | None = None,
    node: str = f"/{NODE_NAME}",
    timeout_s: float = LINK_TIMEOUT_S,
    seed: int | None = None,
) -> RunLog:
    """Fly a pipeline mission with the continuous simulator against the running node
    `node` (auvplan.ros.sim_bridge; `auvplan ros-sim`), as the anonymous ROS node
    ``auvplan_sim``, and return the run log. The node's frame is its ``~frame_id``
    parameter; the mission is `mission` or, by default, the node's ``~mission``, and must
    be the node's. AuvplanError when ROS, the master or the node is missing, the missions
    differ, or the node stops answering (each wait: `timeout_s`)."""
    from auvplan.mission.mission import load_mission

    ros = load_ros()
    rospy = ros.rospy
    import rosgraph

    if not rosgraph.is_master_online():
        uri = rosgraph.get_master_uri()
        raise AuvplanError(f"no ROS master at {uri}: start roscore, or set ROS_MASTER_URI")
    name = "/" + node.strip("/")
    rospy.init_node(SIM_NODE_NAME, anonymous=True, disable_signals=True)
    try:
        if not rospy.has_param(f"{name}/frame_id") or not rospy.has_param(f"{name}/mission"):
            raise BridgeError(
                f"no mission adapter node {name}: its ~frame_id and ~mission parameters are "
                "not on the parameter server (start `auvplan ros-adapter` first, or name the "
                "node with --node)"
            )
        theirs = load_mission(str(rospy.get_param(f"{name}/mission")))
        flown = theirs if mission is None else load_mission(mission)
        if flown.name != theirs.name:
            raise BridgeError(
                f"--mission {mission!r} is mission {flown.name!r}, but the node {name} plans "
                f"for {theirs.name!r}"
            )
        link = RosNodeLink(ros, name, str(rospy.get_param(f"{name}/frame_id")), timeout_s)
        try:
            return run_bridged(flown, link, seed)
        finally:
            link.close()
    finally:
        rospy.signal_shutdown("simulated mission done")
