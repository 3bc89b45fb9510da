"""Continuous mode's sensors in metres, against geometry computed by hand: the imaging
sonar detects a blocked cell when the nearest point of its cube lies within range · s of
the vehicle's true position (MetricSonar), not by cells; the pipeline is inspected, and a
leg done, by the down-looking PipelineView's lateral distance and altitude, not by the
grid's Chebyshev cell rule. On the map's cells s = 5 m."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auvplan.adapter.adapter import MissionAdapter
from auvplan.mission.mission import Mission, load_mission
from auvplan.mission.primitives import PlannedStep, make_primitive
from auvplan.mission.schema import parse_mission
from auvplan.sim.continuous import ContinuousStepper
from auvplan.sim.stepper import WorldStepper
from auvplan.tasks.pipeline_tracking import PipelineTracking
from auvplan.world.grid import SimpleAction

S = 5.0


def _mission(**vehicle: object) -> Mission:
    """pipeline-nominal with one charted obstacle cell at (4, 4, 2) and a sonar of range 2
    cells (10 m)."""
    base = load_mission("pipeline-nominal")
    data = base.spec.model_dump(mode="json", exclude_none=True)
    data["world"]["obstacles"] = [{"lo": [4, 4, 2], "hi": [4, 4, 2]}]
    data["vehicle"]["sensors"]["imaging_sonar"] = {"range": 2}
    data["vehicle"].update(vehicle)
    return Mission(parse_mission(data, "metric-sensing"), base.source)


@pytest.mark.parametrize(
    ("pose", "detected"),
    [
        # cell (2, 2, 2)'s centre: the cube's nearest corner (17.5, 17.5, 10) is
        # 7.5·√2 = 10.61 m away: out of range, though Chebyshev(cells) = 2 = range
        ((10.0, 10.0, 10.0), False),
        # 0.8 m nearer on both axes: 6.7·√2 = 9.48 m, in range
        ((10.8, 10.8, 10.0), True),
        # straight west of the cell, 10.1 m from its face x = 17.5 ...
        ((7.4, 20.0, 10.0), False),
        # ... and 9.9 m
        ((7.6, 20.0, 10.0), True),
    ],
)
def test_the_continuous_sonar_detects_by_metres(
    pose: tuple[float, float, float], detected: bool
) -> None:
    mission = _mission()
    sonar = mission.sonar
    assert sonar is not None
    st = ContinuousStepper.for_mission(mission, (*pose, 0.0))
    vehicle = mission.new_vehicle()
    found = st.sonar_contacts(sonar, vehicle)
    assert found == ({(4, 4, 2)} if detected else set())
    # the distances the cases rest on, from the cube [17.5, 22.5]^2 x [7.5, 12.5]
    q = np.clip(pose, (17.5, 17.5, 7.5), (22.5, 22.5, 12.5))
    assert (float(np.linalg.norm(q - np.asarray(pose))) <= 10.0) == detected


def test_the_grid_sonar_still_detects_by_cells() -> None:
    """From cell (2, 2, 2) the grid's sonar (Chebyshev 2) detects (4, 4, 2), which the
    metric sonar, 10.61 m away, does not."""
    mission = _mission()
    sonar = mission.sonar
    assert sonar is not None
    grid = WorldStepper.for_mission(mission)
    vehicle = mission.new_vehicle()
    vehicle.cell = (2, 2, 2)
    assert grid.sonar_contacts(sonar, vehicle) == {(4, 4, 2)}


def test_a_move_updates_the_sonar_pose() -> None:
    """The sonar looks from the true pose after the step: flying east from the centre of
    (2, 2, 2) brings the cube within 10 m."""
    mission = _mission()
    sonar = mission.sonar
    assert sonar is not None
    st = ContinuousStepper.for_mission(mission, (10.0, 10.0, 10.0, math.pi / 4))
    vehicle = mission.new_vehicle()
    vehicle.cell = (2, 2, 2)
    assert st.sonar_contacts(sonar, vehicle) == set()
    st.move(vehicle, SimpleAction.HOVER, 0, np.random.default_rng(0), PlannedStep(6, (3, 3, 2), 0))
    nav = st.model.nav()
    q = np.clip((nav.x, nav.y, nav.z), (17.5, 17.5, 7.5), (22.5, 22.5, 12.5))
    near = float(np.linalg.norm(q - np.array([nav.x, nav.y, nav.z]))) <= 10.0
    assert near  # station keeping moved it to (15, 15, 10): 3.5·√2 = 4.95 m
    assert st.sonar_contacts(sonar, vehicle) == {(4, 4, 2)}


# --------------------------------------------------------------------------- the pipeline
# pipeline-nominal's first leg runs from (25, 25, 135) to (100, 25, 135) m (cells
# (5, 5, 27) to (20, 5, 27)); its cells' centres lie 5 m apart along y = 25, z = 135.


def _task() -> tuple[PipelineTracking, Mission]:
    mission = load_mission("pipeline-nominal")
    task = PipelineTracking(mission, MissionAdapter(mission), lambda record, kind: None)
    return task, mission


def _track(task: PipelineTracking, mission: Mission, pose: tuple[float, ...], k: float = 1.0):
    vehicle = mission.new_vehicle()
    vehicle.cell = (10, 5, 27)
    vehicle.sensor_pose_m = (*pose, 0.0)
    vehicle.camera_range_factor = k
    prim = make_primitive(
        "trackPipeline", {"to": (20, 5, 27)}, [PlannedStep(0, (11, 5, 27), 0)], "camera"
    )
    task.progress(vehicle, prim)
    return {mission.pipeline.cells[i] for i in task.inspected}  # type: ignore[union-attr]


#: straight above or below cell (10, 5, 27): the centres 0, 5 and 10 m along the leg to
#: either side lie within the 10 m lateral range
FIVE = {(x, 5, 27) for x in range(8, 13)}


@pytest.mark.parametrize(
    ("pose", "k", "imaged"),
    [
        # 9.9 m to the side of cell (10, 5, 27)'s centre: within the 10 m lateral range;
        # its neighbours are √(5² + 9.9²) = 11.1 m away: only that cell (Chebyshev 2 would
        # image five: x = 8..12)
        ((50.0, 34.9, 135.0), 1.0, {(10, 5, 27)}),
        ((50.0, 35.1, 135.0), 1.0, set()),
        # above it: 10.0 m of altitude (2 cells) is in view, 10.2 m is not
        ((50.0, 25.0, 125.0), 1.0, FIVE),
        ((50.0, 25.0, 124.8), 1.0, set()),
        # a pipeline up to half a cell above the camera still counts (the vehicle's cell)
        ((50.0, 25.0, 137.4), 1.0, FIVE),
        ((50.0, 25.0, 137.6), 1.0, set()),
        # turbid water (k = 0.5): 5 m of altitude reach, 6 m above is out of view
        ((50.0, 25.0, 129.0), 0.5, set()),
        ((50.0, 25.0, 131.0), 0.5, FIVE),
    ],
)
def test_pipeline_inspection_by_lateral_distance(
    pose: tuple[float, float, float], k: float, imaged: set[tuple[int, int, int]]
) -> None:
    task, mission = _task()
    task._phase = 1
    assert _track(task, mission, pose, k) == imaged


@pytest.mark.parametrize(("x", "phase"), [(97.6, 2), (97.4, 1)])
def test_a_leg_is_done_within_half_a_cell_of_its_end(x: float, phase: int) -> None:
    """Leg 1 (75 m long) is done when the view sees it with the nearest point's along-leg
    distance >= 75 - 2.5 m: at x = 97.6 m (72.6 m along), not at 97.4 m (72.4 m)."""
    task, mission = _task()
    task._phase = 1
    _track(task, mission, (x, 25.0, 135.0))
    assert task.phase == phase
    task2, _ = _task()
    task2._phase = 1
    _track(task2, mission, (x, 35.5, 135.0))  # 10.5 m to the side: the leg is not seen
    assert task2.phase == 1
