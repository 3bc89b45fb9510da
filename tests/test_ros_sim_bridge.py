"""The simulated vehicle of the ROS node (auvplan.ros.sim_bridge), without ROS: the
continuous simulator flying a mission with an AdapterCore in process as its mission
adapter (CoreLink: the node's own parsers and core, no topics). Over a real roscore the
same is tests/test_ros.py's closed-loop test."""

from __future__ import annotations

import pytest

from auvplan.mission.mission import Mission, load_mission
from auvplan.mission.schema import parse_mission
from auvplan.ros.config import NodeConfig, PoseFrame
from auvplan.ros.core import AdapterCore
from auvplan.ros.messages import PlanMessage
from auvplan.ros.sim_bridge import (
    BridgedSimulation,
    BridgeError,
    CoreLink,
    plan_from_message,
)
from auvplan.sim.log import RunLog
from auvplan.sim.runner import run_mission
from conftest import TINY_WHALE


def _link(mission: Mission, frame_id: str = "map") -> CoreLink:
    config = NodeConfig(mission.name, latency_budget_s=30.0, frame_id=frame_id)
    return CoreLink(AdapterCore(mission, config))


def _bridged(mission: Mission, frame_id: str = "map") -> tuple[RunLog, BridgedSimulation]:
    sim = BridgedSimulation(mission, _link(mission, frame_id))
    return sim.run(), sim


@pytest.mark.parametrize(
    ("name", "frame_id"),
    [
        ("pipeline-current", "map"),
        ("pipeline-current", "odom_ned"),
        ("pipeline-sensor-loss", "map"),
        ("pipeline-obstacle", "map_ned"),
        ("pipeline-camera-loss", "map"),
        ("pipeline-thruster-fails", "map"),  # the speed factor reaches the node
        ("pipeline-turbid", "odom_ned"),  # turbid water: the sonar takes over
    ],
)
def test_a_mission_flown_with_the_nodes_plans_is_the_in_process_run(
    name: str, frame_id: str, continuous_log: RunLog
) -> None:
    """Every plan from the node's core, over its metric messages (poses, drifts with the
    current felt, obstacles, faults, in ENU or NED): the run is the in-process run, step
    for step (the same cells, replans, outcome and reason)."""
    mission = load_mission(name)
    ref = (
        continuous_log
        if name == "pipeline-current"
        else run_mission(mission, dynamics="continuous")
    )
    log, sim = _bridged(mission, frame_id)
    assert (log.outcome, log.reason) == (ref.outcome, ref.reason)
    assert log.trajectory == ref.trajectory
    assert [r.cause for r in log.replans] == [r.cause for r in ref.replans]
    assert log.energy_used_wh == pytest.approx(ref.energy_used_wh, rel=1e-9)
    assert [p.seq for p in sim.node_adapter.plans] == sorted(
        {p.seq for p in sim.node_adapter.plans}
    )
    assert len(sim.node_adapter.plans) == len(log.adapter_calls)
    core = sim.node_adapter.link.core  # type: ignore[attr-defined]
    assert core.vehicle.cell == log.trajectory[-1]  # the node followed the vehicle
    # and knows its health: the capabilities and the speed factor the events left
    assert core.vehicle.capabilities == sim.vehicle.capabilities
    assert core.vehicle.speed_factor == sim.vehicle.speed_factor


def test_the_node_learns_the_current_the_vehicle_felt(continuous_log: RunLog) -> None:
    """The node's world model holds the counter flow the vehicle felt, as strong as the
    in-process world model believed it (the drift's current read back as push and
    strength)."""
    mission = load_mission("pipeline-current")
    _, sim = _bridged(mission)
    node_model = sim.node_adapter.link.core.model  # type: ignore[attr-defined]
    assert [(c.direction, c.cells) for c in node_model.currents] == [
        (c.direction, c.cells) for c in sim.model.currents
    ]
    for mine, theirs in zip(node_model.currents, sim.model.currents, strict=True):
        assert mine.pushes == pytest.approx(theirs.pushes, rel=1e-9)
        assert mine.visits == theirs.visits
    assert any(c.direction == (-1, 0, 0) for c in node_model.currents)  # the counter flow


def test_a_plan_read_from_its_waypoints_is_the_adapters_plan() -> None:
    mission = load_mission("pipeline-current")
    for frame_id in ("map", "map_ned"):
        core = AdapterCore(mission, NodeConfig(mission.name, frame_id=frame_id))
        msg = PlanMessage.from_json(core.initial_plan().to_json())
        plan = plan_from_message(msg, PoseFrame.of(mission, frame_id))
        assert core.plan is not None
        assert plan.describe() == core.plan.describe()
        assert [p.steps for p in plan.primitives] == [p.steps for p in core.plan.primitives]
        assert [p.sensor for p in plan.primitives] == [p.sensor for p in core.plan.primitives]


def test_the_bridge_needs_a_metric_frame_and_a_pipeline_mission() -> None:
    mission = load_mission("pipeline-nominal")
    with pytest.raises(BridgeError, match="frame 'grid' is in cells"):
        BridgedSimulation(mission, _link(mission, "grid"))
    whale = Mission(parse_mission(TINY_WHALE, "test"), "test")
    with pytest.raises(BridgeError, match="pipeline missions only"):
        BridgedSimulation(whale, _link(whale))
