"""The sensors in metres (auvplan.sensors) and their agreement with the grid's camera."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auvplan.sensors import (
    MetricCamera,
    MetricSonar,
    Navigation,
    PipelineView,
    SensorError,
    Visibility,
    VisibilityChange,
    view_cone,
)
from auvplan.world.frames import MapFrame, yaw_of_heading
from auvplan.world.grid import HEADING_VECTORS
from auvplan.world.perception import Camera

OFFSETS = np.stack(np.meshgrid(*(np.arange(-9, 10),) * 3, indexing="ij"), -1).reshape(-1, 3)
CAMERAS = [
    Camera(6.0, 120.0, 1.0),
    Camera(4.5, 90.0, 0.75),
    Camera(6.0, 180.0, 0.5),
    Camera(100.0, 360.0, 1.0),
    Camera(3.0, 10.0, 0.25),
]


def _former_sees(camera: Camera, offset: np.ndarray, heading: int | np.ndarray) -> np.ndarray:
    """The grid camera's view as it was written before the geometry moved to view_cone."""
    t = np.asarray(offset, dtype=np.float64)
    dist = np.sqrt((t**2).sum(-1))
    horiz = np.hypot(t[..., 0], t[..., 1])
    hv = HEADING_VECTORS[np.asarray(heading)]
    dot = t[..., 0] * hv[..., 0] + t[..., 1] * hv[..., 1]
    cos_half = np.cos(np.radians(camera.fov_deg / 2)) - 1e-12
    with np.errstate(invalid="ignore", divide="ignore"):
        inside = np.where(horiz > 0, dot / np.where(horiz > 0, horiz, 1.0) >= cos_half, True)
    return np.asarray((dist <= camera.range_cells) & inside)


@pytest.mark.parametrize("camera", CAMERAS)
def test_grid_camera_is_unchanged(camera: Camera) -> None:
    for h in range(4):
        assert np.array_equal(camera.sees(OFFSETS, h), _former_sees(camera, OFFSETS, h))
    headings = np.arange(len(OFFSETS)) % 4  # broadcast headings too
    assert np.array_equal(camera.sees(OFFSETS, headings), _former_sees(camera, OFFSETS, headings))


@pytest.mark.parametrize("camera", CAMERAS)
@pytest.mark.parametrize("cell_size", [5.0, 2.0, 0.7, 3.3])
def test_metric_camera_sees_what_the_grid_camera_sees_at_cell_centres(
    camera: Camera, cell_size: float
) -> None:
    metric = camera.metric(cell_size)
    assert metric.range_m == pytest.approx(camera.range_cells * cell_size)
    frame = MapFrame(cell_size, (40, 40, 40))
    vehicle = np.array([20, 20, 20])
    centres = frame.cell_centre(vehicle + OFFSETS)
    for h in range(4):
        grid = camera.sees(OFFSETS, h)
        yaw = yaw_of_heading(h)
        assert np.array_equal(metric.sees(centres - frame.cell_centre(vehicle), yaw), grid)
        assert np.array_equal(metric.in_view_many(frame.cell_centre(vehicle), yaw, centres), grid)
        assert np.array_equal(camera.sees_along(OFFSETS, np.cos([yaw, yaw - math.pi / 2])), grid)


def test_view_cone_between_headings() -> None:
    # a yaw of 30 degrees: a target at 80 degrees is 50 degrees off, inside a 120 degree cone
    cam = MetricCamera(10.0, 120.0)
    yaw = math.radians(30.0)
    at = np.array([math.cos(math.radians(80.0)), math.sin(math.radians(80.0)), 0.0]) * 5.0
    assert cam.in_view((0.0, 0.0, 0.0), yaw, at)
    behind = -at
    assert not cam.in_view((0.0, 0.0, 0.0), yaw, behind)
    assert cam.in_view((1.0, 1.0, 1.0), yaw, (1.0, 1.0, 9.0))  # straight below
    assert not cam.in_view((0.0, 0.0, 0.0), yaw, (0.0, 0.0, 10.5))  # beyond range
    assert view_cone(np.array([3.0, 4.0, 0.0]), np.array([0.6, 0.8]), 5.0, 1.0)


def test_perceive_is_a_seeded_bernoulli_draw_in_view_only() -> None:
    cam = MetricCamera(30.0, 120.0, detection_prob=0.5)
    rng, ref = np.random.default_rng(3), np.random.default_rng(3)
    seen = [cam.perceive((0.0, 0.0, 0.0), 0.0, (10.0, 0.0, 0.0), rng) for _ in range(200)]
    assert seen == [bool(ref.random() < 0.5) for _ in range(200)]
    # out of view: no draw is spent
    state = rng.bit_generator.state
    assert not cam.perceive((0.0, 0.0, 0.0), 0.0, (-10.0, 0.0, 0.0), rng)
    assert not cam.perceive((0.0, 0.0, 0.0), 0.0, None, rng)
    assert rng.bit_generator.state == state


def test_camera_parameters_are_checked() -> None:
    with pytest.raises(SensorError, match="range"):
        MetricCamera(-1.0)
    with pytest.raises(SensorError, match="fov_deg"):
        MetricCamera(10.0, 0.0)
    with pytest.raises(SensorError, match="detection_prob"):
        MetricCamera(10.0, 90.0, 1.5)


# ---------------------------------------------------------------- visibility
def test_visibility_steps_and_ramps() -> None:
    vis = Visibility((VisibilityChange(100.0, 0.4), VisibilityChange(50.0, 1.0, ramp_s=0.0)))
    assert [c.at_s for c in vis.changes] == [50.0, 100.0]  # sorted
    assert vis.factor(0.0) == 1.0
    assert vis.factor(99.9) == 1.0
    assert vis.factor(100.0) == 0.4
    ramp = Visibility((VisibilityChange(10.0, 0.2, ramp_s=20.0),)).with_change(
        VisibilityChange(40.0, 1.0, ramp_s=40.0)
    )
    assert ramp.factor(10.0) == pytest.approx(1.0)
    assert ramp.factor(20.0) == pytest.approx(1.0 + (0.2 - 1.0) * 0.5)
    assert ramp.factor(35.0) == pytest.approx(0.2)
    # the second ramp starts from where the first left k (0.2), halfway at t = 60
    assert ramp.factor(60.0) == pytest.approx(0.2 + 0.8 * 0.5)
    assert ramp.factor(1e6) == pytest.approx(1.0)
    # an interrupted ramp: the next change starts from the value reached
    cut = Visibility((VisibilityChange(0.0, 0.0, ramp_s=100.0), VisibilityChange(50.0, 1.0)))
    assert cut.factor(49.0) == pytest.approx(0.51)
    assert cut.factor(50.0) == 1.0
    with pytest.raises(SensorError, match="factor"):
        VisibilityChange(0.0, -0.5)


def test_turbid_water_shrinks_the_camera_range() -> None:
    cam = MetricCamera(30.0, 120.0)
    turbid = Visibility((VisibilityChange(60.0, 0.5),))
    target = (20.0, 0.0, 0.0)
    assert cam.in_view((0.0, 0.0, 0.0), 0.0, target, turbid.factor(0.0))
    assert not cam.in_view((0.0, 0.0, 0.0), 0.0, target, turbid.factor(60.0))
    assert cam.in_view((0.0, 0.0, 0.0), 0.0, (14.9, 0.0, 0.0), turbid.factor(60.0))


# ---------------------------------------------------------------- pipeline view
def test_pipeline_view_geometry() -> None:
    pipe = np.array([[0.0, 0.0, 20.0], [100.0, 0.0, 20.0], [100.0, 50.0, 30.0]])
    view = PipelineView(lateral_range_m=10.0, max_altitude_m=30.0)
    s = view.observe((50.0, 7.0, 10.0), pipe)
    assert s is not None
    assert s.lateral_m == pytest.approx(7.0)
    assert s.signed_lateral_m == pytest.approx(7.0)  # north of an eastward pipe: its left
    assert s.along_m == pytest.approx(50.0) and s.altitude_m == pytest.approx(10.0)
    right = view.observe((50.0, -7.0, 10.0), pipe)
    assert right is not None and right.signed_lateral_m == pytest.approx(-7.0)
    # on the second leg (northwards, sloping down): along = 100 + |leg| * u
    s2 = view.observe((104.0, 25.0, 5.0), pipe)
    assert s2 is not None
    assert s2.lateral_m == pytest.approx(4.0)
    assert s2.along_m == pytest.approx(100.0 + math.hypot(50.0, 10.0) * 0.5)
    assert s2.altitude_m == pytest.approx(25.0 - 5.0)
    assert view.observe((50.0, 12.0, 10.0), pipe) is None  # too far aside
    assert view.observe((50.0, 0.0, 25.0), pipe) is None  # below the pipeline
    assert view.observe((50.0, 0.0, 10.0), pipe, visibility=0.2) is None  # 10 m > 0.2*30
    assert view.observe((50.0, 10.0, 10.0), pipe) is not None  # on the edge


def test_pipeline_view_at_grid_cell_centres() -> None:
    """The thesis's camera images the pipeline up to two cells aside: lateral range 2 s."""
    s = 5.0
    frame = MapFrame(s, (30, 30, 30))
    pipe = frame.cell_centre([[2, 10, 20], [25, 10, 20]])
    view = PipelineView(lateral_range_m=2 * s, max_altitude_m=30.0)
    for dy in range(-4, 5):
        seen = view.observe(frame.cell_centre((12, 10 + dy, 18)), pipe)
        assert (seen is not None) == (abs(dy) <= 2)


# ---------------------------------------------------------------- sonar
def test_sonar_detects_obstacle_boxes_within_range() -> None:
    frame = MapFrame(5.0, (30, 30, 30))
    lo1, hi1 = frame.cell_box_m((10, 10, 5), (11, 12, 6))  # 47.5..57.5 on x
    lo = np.array([lo1, [0.0, 0.0, 0.0], [30.0, 40.0, 20.0]])
    hi = np.array([hi1, [5.0, 5.0, 5.0], [32.0, 42.0, 22.0]])
    sonar = MetricSonar(range_m=20.0)
    contacts = sonar.detect((40.0, 55.0, 27.5), 0.0, lo, hi)
    assert [c.index for c in contacts] == [0, 2]  # nearest first; box 1 is 60 m away
    assert contacts[0].distance_m == pytest.approx(7.5)
    assert contacts[0].nearest_m == pytest.approx((47.5, 55.0, 27.5))
    d2 = math.dist((40.0, 55.0, 27.5), (32.0, 42.0, 22.0))
    assert contacts[1].distance_m == pytest.approx(d2)
    inside = sonar.detect((1.0, 1.0, 1.0), 0.0, lo, hi)
    assert inside[0].index == 1 and inside[0].distance_m == 0.0
    forward_only = MetricSonar(range_m=20.0, fov_deg=90.0)
    assert [c.index for c in forward_only.detect((40.0, 55.0, 27.5), math.pi, lo, hi)] == []
    assert [c.index for c in forward_only.detect((40.0, 55.0, 27.5), 0.0, lo, hi)] == [0]
    with pytest.raises(SensorError, match="lo <= hi"):
        sonar.detect((0.0, 0.0, 0.0), 0.0, hi, lo)


# ---------------------------------------------------------------- navigation
def test_navigation_noise_is_seeded_and_gaussian() -> None:
    pose = (10.0, 20.0, 5.0)
    a = Navigation((0.5, 0.5, 0.1), 0.02, rng=42)
    b = Navigation((0.5, 0.5, 0.1), 0.02, rng=42)
    fa = [a.measure(pose, 0.3, t) for t in range(5)]
    assert fa == [b.measure(pose, 0.3, t) for t in range(5)]
    assert fa != [Navigation((0.5, 0.5, 0.1), 0.02, rng=43).measure(pose, 0.3, t) for t in range(5)]
    # the same draws as the generator's standard normals, scaled by sigma
    ref = np.random.default_rng(42).standard_normal(4)
    assert fa[0].position == pytest.approx(
        tuple(np.array(pose) + np.array([0.5, 0.5, 0.1]) * ref[:3])
    )
    assert fa[0].yaw == pytest.approx(0.3 + 0.02 * ref[3])
    exact = Navigation(rng=np.random.default_rng(0)).measure(pose, 3.0)
    assert exact.position == pose and exact.yaw == pytest.approx(3.0)
    wrapped = Navigation(rng=0).measure(pose, 3 * math.pi / 2)
    assert wrapped.yaw == pytest.approx(-math.pi / 2)
    many = Navigation((0.5, 2.0, 0.0), 0.0, rng=1)
    xs = np.array([many.measure((0.0, 0.0, 0.0), 0.0).position for _ in range(20_000)])
    assert xs.std(axis=0) == pytest.approx([0.5, 2.0, 0.0], rel=0.03, abs=1e-12)
    assert np.abs(xs.mean(axis=0)).max() < 0.05
    with pytest.raises(SensorError, match="sigma_xyz_m"):
        Navigation((-1.0, 0.0, 0.0))
