"""The continuous ocean (auvplan.ocean): fields, files and specs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.io import netcdf_file

from auvplan.ocean import (
    BoxCurrent,
    FieldSum,
    GriddedCurrent,
    LinearShear,
    OceanError,
    PowerLawShear,
    Tide,
    UniformCurrent,
    box_current,
    cell_box_to_metres,
    direction_vector,
    load_current_file,
    parse_ocean,
    save_netcdf,
    save_npz,
    smooth_step,
    strength_to_speed,
)
from auvplan.world.frames import MapFrame
from auvplan.world.objects import Current

S = 5.0  # cell size, m
DT = 10.0  # step, s
RNG = np.random.default_rng(7)


# ---------------------------------------------------------------- strength -> speed
def test_strength_to_speed_is_expected_drift_per_step() -> None:
    # one cell of 5 m per 10 s step with probability p: p * 0.5 m/s
    assert strength_to_speed(1.0, S, DT) == 0.5
    assert strength_to_speed(0.8, S, DT) == pytest.approx(0.4)
    assert strength_to_speed(0.5, 2.0, 10.0) == pytest.approx(0.1)
    for bad in (-0.1, 1.5):
        with pytest.raises(OceanError, match="strength"):
            strength_to_speed(bad, S, DT)
    with pytest.raises(OceanError, match="> 0"):
        strength_to_speed(0.5, 0.0, DT)


# ---------------------------------------------------------------- box
def _grid_box() -> BoxCurrent:
    """The bundled tidal flow's box: cells (10, 2, 22)..(14, 8, 29), -x, strength 0.8."""
    return box_current((10, 2, 22), (14, 8, 29), "-x", cell_size_m=S, step_seconds=DT, strength=0.8)


def test_box_from_cells_covers_the_cells_and_maps_strength() -> None:
    box = _grid_box()
    assert box.lo_m == (47.5, 7.5, 107.5) and box.hi_m == (72.5, 42.5, 147.5)
    assert box.edge_width_m == S
    assert box.velocity_mps == pytest.approx((-0.4, 0.0, 0.0))
    lo, hi = MapFrame(S, (30, 30, 30)).cell_box_m((10, 2, 22), (14, 8, 29))
    assert cell_box_to_metres((10, 2, 22), (14, 8, 29), S) == (tuple(lo), tuple(hi))


def test_a_grid_current_object_converts_as_it_is() -> None:
    """world.objects.Current (box of cells, direction as a cell vector, strength)."""
    grid = Current(lo=(10, 2, 22), hi=(14, 8, 29), direction=(-1, 0, 0), strength=0.8)
    box = box_current(
        grid.lo, grid.hi, grid.direction, cell_size_m=S, step_seconds=DT, strength=grid.strength
    )
    assert box == _grid_box()
    down = box_current(
        (0, 0, 0), (1, 1, 1), (0, 0, 1), cell_size_m=S, step_seconds=DT, strength=1.0
    )
    assert down.velocity_mps == (0.0, 0.0, 0.5)  # grid +z is deeper, the frame's +z too


def test_box_at_cell_centres_matches_the_grid() -> None:
    box = _grid_box()
    cells = np.stack(np.meshgrid(*(np.arange(30),) * 3, indexing="ij"), -1).reshape(-1, 3)
    m = box.mask(cells * S)
    inside = np.all((cells >= (10, 2, 22)) & (cells <= (14, 8, 29)), axis=-1)
    assert np.array_equal(m[inside], np.ones(inside.sum()))
    assert np.array_equal(m[~inside], np.zeros((~inside).sum()))


def test_box_deep_inside_far_outside_and_on_the_face() -> None:
    box = _grid_box()
    assert box.velocity_at(60.0, 25.0, 125.0) == pytest.approx((-0.4, 0.0, 0.0))
    assert box.velocity_at(0.0, 0.0, 0.0) == (0.0, 0.0, 0.0)
    assert box.velocity_at(44.9, 25.0, 125.0) == (0.0, 0.0, 0.0)  # beyond e/2 outside
    # on a face, one ramp is at S(1/2) = 1/2
    assert box.velocity_at(47.5, 25.0, 125.0) == pytest.approx((-0.2, 0.0, 0.0))
    # at a corner, three ramps: (1/2)^3
    assert box.mask1(47.5, 7.5, 107.5) == pytest.approx(0.125)


def test_box_is_continuous_across_its_edge() -> None:
    box = _grid_box()
    x = np.linspace(30.0, 90.0, 60_001)  # 1 mm apart, across both x faces
    pts = np.stack([x, np.full_like(x, 25.0), np.full_like(x, 125.0)], -1)
    u = box.velocity(pts)[:, 0]
    h = x[1] - x[0]
    # |dm/dx| <= max S' / e = 1.5 / e, so neighbours differ by at most 1.5 h / e * |V|
    assert np.max(np.abs(np.diff(u))) <= 1.5 * h / S * 0.4 * (1 + 1e-9)
    assert u[0] == 0.0 and u[-1] == 0.0 and np.min(u) == pytest.approx(-0.4)


def test_sharp_box() -> None:
    b = BoxCurrent((1.0, 0.0, 0.0), lo_m=(0.0, 0.0, 0.0), hi_m=(1.0, 1.0, 1.0))
    assert b.velocity_at(1.0, 1.0, 1.0) == (1.0, 0.0, 0.0)
    assert b.velocity_at(1.0 + 1e-12, 0.5, 0.5) == (0.0, 0.0, 0.0)
    assert b.mask(np.array([[0.5, 0.5, 0.5], [2.0, 0.5, 0.5]])).tolist() == [1.0, 0.0]


def test_smooth_step() -> None:
    assert smooth_step(np.array([-1.0, 0.0, 0.25, 0.5, 1.0, 2.0])).tolist() == [
        0.0,
        0.0,
        3 * 0.25**2 - 2 * 0.25**3,
        0.5,
        1.0,
        1.0,
    ]


def test_bad_boxes() -> None:
    with pytest.raises(OceanError, match="must not exceed"):
        BoxCurrent((1.0, 0.0, 0.0), lo_m=(1.0, 0.0, 0.0), hi_m=(0.0, 1.0, 1.0))
    with pytest.raises(OceanError, match="edge_width_m"):
        BoxCurrent((1.0, 0.0, 0.0), hi_m=(1.0, 1.0, 1.0), edge_width_m=-1.0)
    with pytest.raises(OceanError, match="velocity_mps"):
        BoxCurrent((math.nan, 0.0, 0.0))
    with pytest.raises(OceanError, match="exactly one"):
        box_current((0, 0, 0), (1, 1, 1), "+x", cell_size_m=S, step_seconds=DT)
    with pytest.raises(OceanError, match="speed_mps"):
        box_current((0, 0, 0), (1, 1, 1), "+x", cell_size_m=S, step_seconds=DT, speed_mps=11.0)


def test_directions() -> None:
    assert direction_vector("up") == (0.0, 0.0, -1.0)  # towards the surface: depth falls
    assert direction_vector((3.0, 4.0, 0.0)) == pytest.approx((0.6, 0.8, 0.0))
    with pytest.raises(OceanError, match="direction"):
        direction_vector((0.0, 0.0, 0.0))
    with pytest.raises(OceanError, match="direction"):
        direction_vector("north")


@settings(max_examples=50, deadline=None)
@given(
    st.floats(-20.0, 180.0),
    st.floats(-20.0, 60.0),
    st.floats(-20.0, 160.0),
    st.floats(0.0, 50_000.0),
)
def test_one_point_path_equals_the_vectorised_one(x: float, y: float, z: float, t: float) -> None:
    fields = FieldSum(
        (
            box_current(
                (10, 2, 22),
                (14, 8, 29),
                (1.0, 2.0, 0.5),
                cell_size_m=S,
                step_seconds=DT,
                speed_mps=1.2,
                shear=LinearShear(-0.002, 100.0),
                tide=Tide(3600.0, 0.4, 100.0, 1.0),
            ),
            UniformCurrent((0.1, -0.05, 0.0), shear=PowerLawShear(150.0, 0.0)),
        )
    )
    vec = fields.velocity(np.array([[x, y, z]]), t)[0]
    assert fields.velocity_at(x, y, z, t) == pytest.approx(tuple(vec), abs=1e-15)


# ---------------------------------------------------------------- superposition
def test_fields_superpose() -> None:
    a = _grid_box()
    b = UniformCurrent((0.0, 0.1, 0.0))
    c = UniformCurrent((0.05, 0.0, 0.01), tide=Tide(100.0))
    total = FieldSum((a,)) + b + FieldSum((c,))
    assert len(total.fields) == 3
    pts = RNG.uniform(0.0, 150.0, (200, 3))
    expect = a.velocity(pts, 30.0) + b.velocity(pts, 30.0) + c.velocity(pts, 30.0)
    assert np.allclose(total.velocity(pts, 30.0), expect, rtol=0, atol=1e-15)
    assert FieldSum().velocity_at(1.0, 2.0, 3.0) == (0.0, 0.0, 0.0)
    assert FieldSum().velocity(pts).shape == (200, 3)


# ---------------------------------------------------------------- shear and tide
def test_linear_shear_closed_form() -> None:
    f = UniformCurrent((0.5, 0.0, 0.0), shear=LinearShear(slope_per_m=-0.01, z_ref_m=10.0))
    for z in (0.0, 10.0, 50.0, 110.0, 200.0):
        g = max(0.0, 1.0 - 0.01 * (z - 10.0))
        assert f.velocity_at(0.0, 0.0, z)[0] == pytest.approx(0.5 * g)
    # below 110 m the line would reverse the flow; it stops at zero instead
    assert f.velocity(np.array([[0.0, 0.0, 150.0]]))[0, 0] == 0.0


def test_power_law_shear_closed_form() -> None:
    f = UniformCurrent((0.0, 1.0, 0.0), shear=PowerLawShear(100.0, z_ref_m=20.0, exponent=1 / 7))
    for z in (0.0, 20.0, 60.0, 99.0):
        g = ((100.0 - z) / 80.0) ** (1 / 7)
        assert f.velocity_at(3.0, 4.0, z)[1] == pytest.approx(g)
        assert f.velocity(np.array([[3.0, 4.0, z]]))[0, 1] == pytest.approx(g)
    assert f.velocity_at(0.0, 0.0, 100.0)[1] == 0.0  # on the seabed
    assert f.velocity_at(0.0, 0.0, 120.0)[1] == 0.0  # below it
    with pytest.raises(OceanError, match="deeper"):
        PowerLawShear(10.0, z_ref_m=10.0)


def test_tide_closed_form() -> None:
    T = 44_712.0
    f = UniformCurrent((0.8, 0.0, 0.0), tide=Tide(period_s=T, amplitude=1.0, phase_s=0.0))
    assert f.velocity_at(0, 0, 0, 0.0)[0] == pytest.approx(0.8)  # flood
    assert f.velocity_at(0, 0, 0, T / 4)[0] == pytest.approx(0.0, abs=1e-12)  # slack
    assert f.velocity_at(0, 0, 0, T / 2)[0] == pytest.approx(-0.8)  # ebb
    g = UniformCurrent((0.0, 0.5, 0.0), tide=Tide(600.0, amplitude=0.2, phase_s=150.0, mean=1.0))
    ts = np.linspace(0.0, 1200.0, 13)
    pts = np.zeros((13, 3))
    expect = 0.5 * (1.0 + 0.2 * np.cos(2 * np.pi * (ts - 150.0) / 600.0))
    assert np.allclose(g.velocity(pts, ts)[:, 1], expect)
    with pytest.raises(OceanError, match="period_s"):
        Tide(period_s=0.0)


def test_box_with_shear_and_tide_multiplies() -> None:
    box = box_current(
        (0, 0, 0),
        (9, 9, 9),
        "+y",
        cell_size_m=S,
        step_seconds=DT,
        speed_mps=0.6,
        shear=LinearShear(-0.01, 0.0),
        tide=Tide(1000.0, 1.0, 0.0, 0.0),
    )
    v = box.velocity_at(20.0, 20.0, 30.0, 250.0 / 2)
    expect = 0.6 * (1.0 - 0.3) * math.cos(2 * math.pi * 125.0 / 1000.0)
    assert v == pytest.approx((0.0, expect, 0.0))


# ---------------------------------------------------------------- gridded fields
def _linear_field(with_time: bool) -> tuple[GriddedCurrent, np.ndarray, np.ndarray]:
    """A field linear in each coordinate, v = a + B p (+ c t), sampled on an uneven grid."""
    x = np.array([0.0, 10.0, 25.0, 60.0, 100.0])
    y = np.array([-20.0, 0.0, 40.0])
    z = np.array([0.0, 5.0, 30.0, 50.0])
    t = np.array([0.0, 500.0, 2000.0])
    a = np.array([0.1, -0.2, 0.01])
    B = np.array([[0.003, -0.001, 0.0005], [0.002, 0.004, -0.001], [0.0, 0.0001, 0.0002]])
    c = np.array([1e-4, -2e-4, 0.0]) if with_time else np.zeros(3)
    axes = (x, y, z, t) if with_time else (x, y, z)
    mesh = np.stack(np.meshgrid(*axes, indexing="ij"), -1)
    vals = a + mesh[..., :3] @ B.T
    if with_time:
        vals = vals + mesh[..., 3:4] * c
    return GriddedCurrent(axes, vals), B, c


def _analytic(p: np.ndarray, t: np.ndarray, B: np.ndarray, c: np.ndarray) -> np.ndarray:
    return np.array([0.1, -0.2, 0.01]) + p @ B.T + t[:, None] * c


@pytest.mark.parametrize("with_time", [False, True])
def test_gridded_linear_field_is_reproduced_exactly(with_time: bool) -> None:
    g, B, c = _linear_field(with_time)
    p = RNG.uniform([0.0, -20.0, 0.0], [100.0, 40.0, 50.0], (500, 3))
    t = RNG.uniform(0.0, 2000.0, 500)
    expect = _analytic(p, t, B, c)
    assert np.allclose(g.velocity(p, t), expect, rtol=0, atol=1e-12)
    one = np.array([g.velocity_at(q[0], q[1], q[2], tq) for q, tq in zip(p, t, strict=True)])
    assert np.allclose(one, expect, rtol=0, atol=1e-12)
    # on the grid's own nodes too, upper faces included
    assert g.velocity_at(100.0, 40.0, 50.0, 2000.0) == pytest.approx(
        tuple(_analytic(np.array([[100.0, 40.0, 50.0]]), np.array([2000.0]), B, c)[0])
    )


def test_gridded_outside_zero_or_clamp() -> None:
    g, B, c = _linear_field(True)
    clamp = GriddedCurrent(g.axes, g.values, outside="clamp")
    out = np.array([[120.0, 10.0, 20.0], [50.0, -30.0, 20.0], [50.0, 10.0, 70.0]])
    assert np.array_equal(g.velocity(out, 100.0), np.zeros((3, 3)))
    assert all(g.velocity_at(q[0], q[1], q[2], 100.0) == (0.0, 0.0, 0.0) for q in out)
    clipped = np.clip(out, [0.0, -20.0, 0.0], [100.0, 40.0, 50.0])
    expect = _analytic(clipped, np.full(3, 100.0), B, c)
    assert np.allclose(clamp.velocity(out, 100.0), expect, atol=1e-12)
    one = [clamp.velocity_at(q[0], q[1], q[2], 100.0) for q in out]
    assert np.allclose(one, expect, atol=1e-12)
    # a time beyond the samples is clamped in both modes
    inside = np.array([[50.0, 10.0, 20.0]])
    last = _analytic(inside, np.array([2000.0]), B, c)
    assert np.allclose(g.velocity(inside, 9000.0), last, atol=1e-12)
    assert g.velocity_at(50.0, 10.0, 20.0, -5.0) == pytest.approx(
        tuple(_analytic(inside, np.array([0.0]), B, c)[0])
    )


def test_gridded_single_layer_is_constant_along_that_axis() -> None:
    x = np.array([0.0, 100.0])
    y = np.array([0.0, 100.0])
    z = np.array([0.0])
    vals = np.zeros((2, 2, 1, 3))
    vals[1, :, 0, 0] = 1.0  # u = x / 100
    g = GriddedCurrent((x, y, z), vals, outside="clamp")
    assert g.velocity_at(25.0, 50.0, 80.0) == pytest.approx((0.25, 0.0, 0.0))
    assert g.velocity(np.array([[25.0, 50.0, 80.0]]))[0].tolist() == pytest.approx([0.25, 0.0, 0.0])
    one_point = GriddedCurrent((z, z, z), np.ones((1, 1, 1, 3)), outside="clamp")
    assert one_point.velocity(np.zeros((2, 3))).tolist() == [[1.0] * 3] * 2


def test_gridded_refuses_bad_arrays() -> None:
    x = np.array([0.0, 1.0])
    with pytest.raises(OceanError, match="shape"):
        GriddedCurrent((x, x, x), np.zeros((2, 2, 3, 3)))
    with pytest.raises(OceanError, match="strictly increasing"):
        GriddedCurrent((x, np.array([1.0, 0.0]), x), np.zeros((2, 2, 2, 3)))
    bad = np.zeros((2, 2, 2, 3))
    bad[0, 0, 0, 1] = np.inf
    with pytest.raises(OceanError, match="finite"):
        GriddedCurrent((x, x, x), bad)


# ---------------------------------------------------------------- files
def test_npz_round_trip(tmp_path: Path) -> None:
    g, _, _ = _linear_field(True)
    path = tmp_path / "flow.npz"
    save_npz(path, g)
    back = load_current_file(path)
    assert back.has_time and all(
        np.array_equal(a, b) for a, b in zip(back.axes, g.axes, strict=True)
    )
    assert np.array_equal(back.values, g.values)
    back3 = load_current_file(path, outside="clamp")
    assert back3.outside == "clamp"


def test_netcdf_round_trip_with_cf_order_and_renamed_variables(tmp_path: Path) -> None:
    g, B, c = _linear_field(True)
    names = {"x": "east", "y": "north", "z": "depth", "t": "time", "u": "ue", "v": "vn"}
    path = tmp_path / "flow.nc"
    save_netcdf(path, g, names)
    with netcdf_file(str(path), "r", mmap=False) as nc:
        assert nc.variables["ue"].dimensions == ("time", "depth", "north", "east")
    back = load_current_file(path, variables=names)
    assert np.allclose(back.values, g.values, rtol=0, atol=0)
    p = RNG.uniform([0.0, -20.0, 0.0], [100.0, 40.0, 50.0], (50, 3))
    assert np.allclose(back.velocity(p, 700.0), _analytic(p, np.full(50, 700.0), B, c))


def test_netcdf_packed_values_are_unpacked(tmp_path: Path) -> None:
    path = tmp_path / "packed.nc"
    with netcdf_file(str(path), "w") as nc:
        for k, n in (("x", 2), ("y", 2), ("z", 2)):
            nc.createDimension(k, n)
            nc.createVariable(k, "d", (k,))[:] = [0.0, 10.0]
        for k in "uvw":
            v = nc.createVariable(k, "h", ("x", "y", "z"))
            v[:] = np.full((2, 2, 2), 100, dtype=np.int16)
            v.scale_factor = 0.01
            v.add_offset = 0.5
    g = load_current_file(path)
    assert g.velocity_at(5.0, 5.0, 5.0) == pytest.approx((1.5, 1.5, 1.5))


def _npz(path: Path, **arrays: np.ndarray) -> Path:
    np.savez(path, **arrays)  # type: ignore[arg-type]
    return path


def _good_arrays() -> dict[str, np.ndarray]:
    x = np.array([0.0, 1.0])
    return {"x": x, "y": x, "z": x, **{k: np.zeros((2, 2, 2)) for k in "uvw"}}


def test_bad_files_are_refused_with_the_field_and_the_file(tmp_path: Path) -> None:
    where = "ocean.currents[0].path"
    with pytest.raises(OceanError, match=r"ocean.currents\[0\].path: file .*nope.npz.* not exist"):
        load_current_file(tmp_path / "nope.npz", where=where)
    with pytest.raises(OceanError, match="not a regular file"):
        load_current_file(tmp_path, fmt="npz", where=where)
    with pytest.raises(OceanError, match="suffix"):
        load_current_file(tmp_path / "flow.txt", where=where)
    good = _npz(tmp_path / "good.npz", **_good_arrays())
    with pytest.raises(OceanError, match="over 100"):
        load_current_file(good, where=where, max_bytes=100)
    arrays = _good_arrays()
    del arrays["w"]
    with pytest.raises(OceanError, match=r"lacks the arrays \['w'\]"):
        load_current_file(_npz(tmp_path / "now.npz", **arrays), where=where)
    arrays = _good_arrays()
    arrays["u"] = np.zeros((2, 2, 3))
    with pytest.raises(OceanError, match=r"'u' has shape \(2, 2, 3\)"):
        load_current_file(_npz(tmp_path / "shape.npz", **arrays), where=where)
    arrays = _good_arrays()
    arrays["v"] = np.full((2, 2, 2), np.nan)
    with pytest.raises(OceanError, match=r"bad.npz: 'v' has NaN"):
        load_current_file(_npz(tmp_path / "bad.npz", **arrays), where=where)
    arrays = _good_arrays()
    arrays["y"] = np.array([1.0, 1.0])
    with pytest.raises(OceanError, match="axis 'y' must be strictly increasing"):
        load_current_file(_npz(tmp_path / "axis.npz", **arrays), where=where)
    arrays = _good_arrays()
    arrays["u"] = np.array(["a"] * 8).reshape(2, 2, 2)
    with pytest.raises(OceanError, match="'u' is not numeric"):
        load_current_file(_npz(tmp_path / "str.npz", **arrays), where=where)
    pickled = tmp_path / "obj.npz"
    arrays = _good_arrays()
    arrays["u"] = np.array([{"a": 1}] * 8, dtype=object).reshape(2, 2, 2)
    _npz(pickled, **arrays)
    with pytest.raises(OceanError, match=r"currents\[0\].path: cannot read .*obj.npz.*pickle"):
        load_current_file(pickled, where=where)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(OceanError, match=r"is not an \.npz file"):
        load_current_file(junk, where=where)
    junk_nc = tmp_path / "junk.nc"
    junk_nc.write_bytes(b"CDF junk")
    with pytest.raises(OceanError, match="is not a NetCDF-3 file"):
        load_current_file(junk_nc, where=where)


def test_netcdf_missing_variables_and_fill_values(tmp_path: Path) -> None:
    path = tmp_path / "holes.nc"
    with netcdf_file(str(path), "w") as nc:
        for k in "xyz":
            nc.createDimension(k, 2)
            nc.createVariable(k, "d", (k,))[:] = [0.0, 1.0]
        for k in "uv":
            v = nc.createVariable(k, "d", ("x", "y", "z"))
            v[:] = np.zeros((2, 2, 2))
            v._FillValue = -999.0
        nc.variables["u"][0, 0, 0] = -999.0
    with pytest.raises(OceanError, match=r"lacks the variables \['w'\]"):
        load_current_file(path)
    with pytest.raises(OceanError, match="'u' has missing values"):
        load_current_file(path, variables={"w": "v"})


# ---------------------------------------------------------------- specs
def test_ocean_spec_builds_the_fields(tmp_path: Path) -> None:
    g, _, _ = _linear_field(False)
    save_npz(tmp_path / "survey.npz", g)
    spec = parse_ocean(
        {
            "currents": [
                {
                    "kind": "box",
                    "lo": [10, 2, 22],
                    "hi": [14, 8, 29],
                    "direction": "-x",
                    "strength": 0.8,
                },
                {"kind": "uniform", "velocity_mps": [0.0, 0.1, 0.0], "tide": {"period_s": 600}},
                {"kind": "grid", "path": "survey.npz", "outside": "clamp"},
                {
                    "kind": "box",
                    "lo": [0.0, 0.0, 0.0],
                    "hi": [20.0, 20.0, 20.0],
                    "direction": [0, 1, 0],
                    "speed_mps": 0.9,
                    "edge_width_m": 2.0,
                    "shear": {"kind": "power_law", "seabed_depth_m": 40.0},
                },
            ]
        }
    )
    ocean = spec.build(cell_size_m=S, step_seconds=DT, units="cells", base_dir=tmp_path)
    box, uni, grid, box_m = ocean.fields
    assert box == _grid_box()
    assert isinstance(uni, UniformCurrent) and uni.tide == Tide(600.0)
    assert isinstance(grid, GriddedCurrent) and grid.outside == "clamp"
    assert isinstance(box_m, BoxCurrent) and box_m.lo_m == (-2.5, -2.5, -2.5)  # cells here
    metres = spec.build(cell_size_m=S, step_seconds=DT, units="m", base_dir=tmp_path)
    assert metres.fields[3].lo_m == (0.0, 0.0, 0.0)  # type: ignore[attr-defined]
    assert metres.fields[3].velocity_mps == pytest.approx((0.0, 0.9, 0.0))  # type: ignore[attr-defined]


def test_ocean_spec_errors_name_the_field() -> None:
    base = {"kind": "box", "lo": [0, 0, 0], "hi": [1, 1, 1], "direction": "+x"}
    cases = [
        ({**base}, "exactly one of strength and speed_mps"),
        ({**base, "strength": 0.5, "speed_mps": 1.0}, "exactly one"),
        ({**base, "speed_mps": 12.0}, r"ocean.currents.0.box.speed_mps"),
        ({**base, "strength": True}, r"strength"),
        ({**base, "strength": 0.5, "colour": "red"}, r"colour"),
        ({**base, "lo": [2, 0, 0], "strength": 0.5}, "must not exceed"),
        ({**base, "direction": [0, 0, 0], "strength": 0.5}, "must not be zero"),
        ({"kind": "uniform", "velocity_mps": [math.nan, 0, 0]}, "velocity_mps"),
        ({"kind": "grid", "path": ""}, "path"),
        ({"kind": "swirl"}, "kind"),
    ]
    for current, message in cases:
        with pytest.raises(OceanError, match=message):
            parse_ocean({"currents": [current]})


def test_ocean_spec_file_errors_name_the_current(tmp_path: Path) -> None:
    spec = parse_ocean({"currents": [{"kind": "grid", "path": "missing.nc"}]})
    with pytest.raises(OceanError, match=r"ocean.currents\[0\].path: file .*missing.nc"):
        spec.build(S, DT, base_dir=tmp_path)
