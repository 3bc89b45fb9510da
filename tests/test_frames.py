"""The local metric frame and the map (world/frames.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from auvplan.world.frames import (
    DEFAULT_CELL_SIZE_M,
    DEFAULT_CRUISE_SPEED_MPS,
    DEFAULT_STEP_SECONDS,
    FrameError,
    MapFrame,
    forward_vector,
    heading_of_yaw,
    to_enu,
    to_ned,
    wrap_angle,
    yaw_of_heading,
    yaw_to_ned,
)
from auvplan.world.grid import HEADING_NAMES, HEADING_VECTORS, Grid, heading_index

FRAME = MapFrame(5.0, (30, 20, 10))


def test_default_cell_is_a_step_at_cruise_speed() -> None:
    assert DEFAULT_CELL_SIZE_M == DEFAULT_CRUISE_SPEED_MPS * DEFAULT_STEP_SECONDS
    assert MapFrame().cell_size_m == DEFAULT_CELL_SIZE_M


def test_cell_centres_are_cell_times_size() -> None:
    assert FRAME.cell_centre((3, 4, 0)).tolist() == [15.0, 20.0, 0.0]
    assert FRAME.cell_centre(np.array([[0, 0, 0], [29, 19, 9]])).tolist() == [
        [0.0, 0.0, 0.0],
        [145.0, 95.0, 45.0],
    ]


@given(
    st.integers(0, 29),
    st.integers(0, 19),
    st.integers(0, 9),
    st.floats(-0.4999, 0.4999),
    st.floats(-0.4999, 0.4999),
    st.floats(-0.4999, 0.4999),
)
def test_every_point_of_a_cell_maps_back_to_it(
    i: int, j: int, k: int, a: float, b: float, c: float
) -> None:
    p = FRAME.cell_centre((i, j, k)) + np.array([a, b, c]) * FRAME.cell_size_m
    assert FRAME.cell_of(p) == (i, j, k)
    assert FRAME.containing_cell(p).tolist() == [i, j, k]


def test_cell_faces_belong_to_the_upper_cell() -> None:
    # cell i covers [(i - 1/2) s, (i + 1/2) s): the face at 2.5 m is cell 1's
    assert FRAME.containing_cell((2.5, -2.5, 7.5)).tolist() == [1, 0, 2]


def test_bounds_and_off_map_points() -> None:
    assert FRAME.lower_m.tolist() == [-2.5, -2.5, -2.5]
    assert FRAME.upper_m.tolist() == [147.5, 97.5, 47.5]
    assert FRAME.contains_point((-2.5, 0.0, 0.0))
    assert not FRAME.contains_point((147.5, 0.0, 0.0))
    assert FRAME.contains_point(np.array([[0.0, 0, 0], [0, 98, 0]])).tolist() == [True, False]
    with pytest.raises(FrameError, match=r"vehicle: \[0.0, 98.0, 0.0\] m is off the map"):
        FRAME.cell_of((0.0, 98.0, 0.0), "vehicle")
    with pytest.raises(FrameError, match="three finite"):
        FRAME.cell_of((0.0, math.nan, 0.0))
    assert FRAME.contains_cell((29, 19, 9)) and not FRAME.contains_cell((30, 0, 0))
    assert FRAME.clip_cell((-3, 40, 5)).tolist() == [0, 19, 5]


def test_cell_box_in_metres() -> None:
    lo, hi = FRAME.cell_box_m((10, 2, 0), (14, 8, 9))
    assert lo.tolist() == [47.5, 7.5, -2.5] and hi.tolist() == [72.5, 42.5, 47.5]


def test_units() -> None:
    assert FRAME.to_metres((2, 2, 0), "cells").tolist() == [10.0, 10.0, 0.0]
    assert FRAME.to_metres((2.0, 3.5, 1.0), "m").tolist() == [2.0, 3.5, 1.0]
    assert FRAME.to_cells((12.5, 10.0, 0.0)).tolist() == [2.5, 2.0, 0.0]
    with pytest.raises(FrameError, match="units"):
        FRAME.to_metres((0, 0, 0), "ft")  # type: ignore[arg-type]


def test_bad_frames() -> None:
    for size in (0.0, -1.0, math.inf, math.nan, True, 1e9):
        with pytest.raises(FrameError, match="cell_size_m"):
            MapFrame(size, (2, 2, 2))
    with pytest.raises(FrameError, match="shape"):
        MapFrame(1.0, (2, 0, 2))
    assert MapFrame.from_grid(Grid(4, 5, 6), 2.0) == MapFrame(2.0, (4, 5, 6))


def test_yaw_of_each_heading_faces_its_vector() -> None:
    assert yaw_of_heading(heading_index("E")) == 0.0
    assert yaw_of_heading(heading_index("N")) == pytest.approx(math.pi / 2)
    assert yaw_of_heading(heading_index("W")) == pytest.approx(math.pi)
    assert yaw_of_heading(heading_index("S")) == pytest.approx(-math.pi / 2)
    for h in range(4):
        f = forward_vector(yaw_of_heading(h))
        assert np.allclose(f, HEADING_VECTORS[h], atol=1e-15), HEADING_NAMES[h]
        assert heading_of_yaw(yaw_of_heading(h)) == h
        # any yaw within 45 degrees of the heading rounds to it
        for d in (-0.78, 0.3, 0.78):
            assert heading_of_yaw(yaw_of_heading(h) + d + 2 * math.pi) == h
    assert heading_of_yaw(np.array([0.0, math.pi / 2])).tolist() == [1, 0]


def test_angles_and_ros_frames() -> None:
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)  # (-π, π]
    assert wrap_angle(np.array([0.1, 2 * math.pi + 0.1])) == pytest.approx([0.1, 0.1])
    p = np.array([1.0, 2.0, 3.0])
    assert to_enu(p).tolist() == [1.0, 2.0, -3.0]
    assert to_ned(p).tolist() == [2.0, 1.0, 3.0]
    # east (0) is 90 degrees in NED (from north, clockwise); north is 0
    assert yaw_to_ned(0.0) == pytest.approx(math.pi / 2)
    assert yaw_to_ned(math.pi / 2) == pytest.approx(0.0)
    assert p.tolist() == [1.0, 2.0, 3.0]  # inputs untouched
