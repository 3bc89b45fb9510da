"""Pydantic specs of the continuous ocean, for the mission schema to embed (``ocean:``).

Every model forbids unknown keys and every number has a finite physical range (no NaN, no
infinity, no boolean as a number), stated in the field's description. A spec is turned into
a field with :meth:`OceanSpec.build`, given the map's cell size, the step length and the
units the mission file uses for points:

* ``units: cells`` (the default of mission files): a box's ``lo``/``hi`` are the inclusive
  box of cells, covering the metres (lo·s - s/2) .. (hi·s + s/2) (world/frames.py's rule:
  cell c's centre is c·s);
* ``units: m``: ``lo``/``hi`` are the box's corners in metres.

A box current's speed is either ``speed_mps`` (m/s, direct) or ``strength`` (the grid's
push probability per step, mapped by |V| = strength · s / Δt, see
:func:`~auvplan.ocean.fields.strength_to_speed`); use ``speed_mps`` for a current that must
outrun the vehicle (the grid's strength 1 only equals the cruise speed).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, Strict, ValidationError, model_validator

from auvplan.ocean.errors import OceanError
from auvplan.ocean.fields import (
    DIRECTION_VECTORS,
    BoxCurrent,
    CurrentField,
    DepthProfile,
    FieldSum,
    LinearShear,
    PowerLawShear,
    Tide,
    UniformCurrent,
    Vec3,
    strength_to_speed,
)
from auvplan.ocean.files import MAX_FILE_BYTES, load_current_file

MAX_SPEED_MPS = 10.0  # the strongest tidal races run at about 5 m/s
MAX_DEPTH_M = 11_000.0  # the deepest ocean
MAX_EXTENT_M = 1e6  # |coordinate| of a box corner, metres (or cells)
MAX_CURRENTS = 1000

Real = Annotated[float, Strict()]  # an int or a float; no booleans or strings
Coordinate = Annotated[float, Strict(), Field(ge=-MAX_EXTENT_M, le=MAX_EXTENT_M)]
Point = tuple[Coordinate, Coordinate, Coordinate]
Direction = Literal["+x", "-x", "+y", "-y", "up", "down"]
Units = Literal["cells", "m"]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class LinearShearSpec(_Strict):
    """g(z) = max(0, 1 + slope_per_m · (z - z_ref_m)) (fields.LinearShear)."""

    kind: Literal["linear"]
    slope_per_m: Real = Field(ge=-10.0, le=10.0, description="1/m; in [-10, 10]")
    z_ref_m: Real = Field(
        default=0.0, ge=0.0, le=MAX_DEPTH_M, description="depth of g = 1, m; in [0, 11000]"
    )

    def build(self) -> LinearShear:
        return LinearShear(self.slope_per_m, self.z_ref_m)


class PowerLawShearSpec(_Strict):
    """g(z) = ((seabed - z) / (seabed - z_ref))^exponent, 0 below the seabed
    (fields.PowerLawShear)."""

    kind: Literal["power_law"]
    seabed_depth_m: Real = Field(gt=0.0, le=MAX_DEPTH_M, description="m; in (0, 11000]")
    z_ref_m: Real = Field(
        default=0.0, ge=0.0, le=MAX_DEPTH_M, description="depth of g = 1, m; above the seabed"
    )
    exponent: Real = Field(default=1.0 / 7.0, ge=0.0, le=2.0, description="in [0, 2]")

    @model_validator(mode="after")
    def _above_seabed(self) -> PowerLawShearSpec:
        if self.z_ref_m >= self.seabed_depth_m:
            raise ValueError(
                f"z_ref_m {self.z_ref_m} must be shallower than seabed_depth_m "
                f"{self.seabed_depth_m}"
            )
        return self

    def build(self) -> PowerLawShear:
        return PowerLawShear(self.seabed_depth_m, self.z_ref_m, self.exponent)


ShearSpec = Annotated[LinearShearSpec | PowerLawShearSpec, Field(discriminator="kind")]


class TideSpec(_Strict):
    """τ(t) = mean + amplitude · cos(2π (t - phase_s) / period_s) (fields.Tide)."""

    period_s: Real = Field(
        default=44_712.0, gt=0.0, le=1e7, description="s; in (0, 1e7]; M2 is 44,712 s"
    )
    amplitude: Real = Field(default=1.0, ge=0.0, le=10.0, description="in [0, 10]")
    phase_s: Real = Field(default=0.0, ge=-1e7, le=1e7, description="s; in [-1e7, 1e7]")
    mean: Real = Field(default=0.0, ge=-10.0, le=10.0, description="in [-10, 10]")

    def build(self) -> Tide:
        return Tide(self.period_s, self.amplitude, self.phase_s, self.mean)


class _Modulation(_Strict):
    shear: ShearSpec | None = None
    tide: TideSpec | None = None
    name: str = Field(default="current", max_length=200, description="at most 200 characters")

    def _mods(self) -> tuple[DepthProfile | None, Tide | None]:
        return (
            None if self.shear is None else self.shear.build(),
            None if self.tide is None else self.tide.build(),
        )


def direction_vector(direction: str | Sequence[float]) -> Vec3:
    """The unit vector of a direction: a grid direction name (``+x``, ``-x``, ``+y``, ``-y``,
    ``up`` = -z, ``down`` = +z) or any non-zero 3-vector, normalised: d / |d|."""
    if isinstance(direction, str):
        if direction not in DIRECTION_VECTORS:
            raise OceanError(
                f"direction: must be one of {sorted(DIRECTION_VECTORS)}, got {direction!r}"
            )
        return DIRECTION_VECTORS[direction]
    d = [float(c) for c in direction]
    n = math.sqrt(sum(c * c for c in d))
    if len(d) != 3 or not math.isfinite(n) or n == 0.0:
        raise OceanError(f"direction: must be a finite non-zero 3-vector, got {direction!r}")
    return (d[0] / n, d[1] / n, d[2] / n)


def cell_box_to_metres(
    lo: Sequence[float], hi: Sequence[float], cell_size_m: float
) -> tuple[Vec3, Vec3]:
    """The metric box of the inclusive cell box lo..hi: (lo·s - s/2, hi·s + s/2), the rule
    of world/frames.py's MapFrame (cell c centred at c·s)."""
    s = float(cell_size_m)
    a = tuple(float(c) * s - 0.5 * s for c in lo)
    b = tuple(float(c) * s + 0.5 * s for c in hi)
    return (a[0], a[1], a[2]), (b[0], b[1], b[2])


def box_current(
    lo: Sequence[float],
    hi: Sequence[float],
    direction: str | Sequence[float],
    *,
    cell_size_m: float,
    step_seconds: float,
    strength: float | None = None,
    speed_mps: float | None = None,
    units: Units = "cells",
    edge_width_m: float | None = None,
    shear: DepthProfile | None = None,
    tide: Tide | None = None,
) -> BoxCurrent:
    """A :class:`BoxCurrent` from a grid current's terms: box lo..hi (in `units`), a
    direction, and either `strength` (|V| = strength · s / Δt) or `speed_mps`; the edge width
    defaults to the cell size s (full speed at the box's cell centres, none at the others').
    This is how a mission's ``currents:`` (CurrentSpec) enter the continuous ocean."""
    if (strength is None) == (speed_mps is None):
        raise OceanError("a box current needs exactly one of strength and speed_mps")
    speed = (
        strength_to_speed(strength, cell_size_m, step_seconds)
        if strength is not None
        else float(speed_mps)  # type: ignore[arg-type]
    )
    if not (math.isfinite(speed) and 0.0 <= speed <= MAX_SPEED_MPS):
        raise OceanError(f"speed_mps: must be in [0, {MAX_SPEED_MPS:g}] m/s, got {speed!r}")
    d = direction_vector(direction)
    if units == "cells":
        lo_m, hi_m = cell_box_to_metres(lo, hi, cell_size_m)
    elif units == "m":
        lo_m = (float(lo[0]), float(lo[1]), float(lo[2]))
        hi_m = (float(hi[0]), float(hi[1]), float(hi[2]))
    else:
        raise OceanError(f"units: must be 'cells' or 'm', got {units!r}")
    return BoxCurrent(
        velocity_mps=(d[0] * speed, d[1] * speed, d[2] * speed),
        shear=shear,
        tide=tide,
        lo_m=lo_m,
        hi_m=hi_m,
        edge_width_m=float(cell_size_m) if edge_width_m is None else edge_width_m,
    )


class BoxCurrentSpec(_Modulation):
    """A uniform flow in a box with smoothed edges (fields.BoxCurrent)."""

    kind: Literal["box"]
    lo: Point = Field(description="the box's low corner: cells or metres (the file's units)")
    hi: Point = Field(description="the box's high corner, >= lo: cells or metres")
    direction: Direction | tuple[Real, Real, Real] = Field(
        description="+x, -x, +y, -y, up (-z), down (+z), or a non-zero 3-vector (normalised)"
    )
    strength: Annotated[float, Strict(), Field(ge=0.0, le=1.0)] | None = Field(
        default=None, description="push probability per step, speed = strength·s/Δt; in [0, 1]"
    )
    speed_mps: Annotated[float, Strict(), Field(ge=0.0, le=MAX_SPEED_MPS)] | None = Field(
        default=None, description="m/s, instead of strength; in [0, 10]"
    )
    edge_width_m: Annotated[float, Strict(), Field(ge=0.0, le=1000.0)] | None = Field(
        default=None, description="m, the edge's smooth ramp; default the cell size; [0, 1000]"
    )

    @model_validator(mode="after")
    def _check(self) -> BoxCurrentSpec:
        for axis in range(3):
            if self.lo[axis] > self.hi[axis]:
                raise ValueError(f"lo {list(self.lo)} must not exceed hi {list(self.hi)}")
        if (self.strength is None) == (self.speed_mps is None):
            raise ValueError("give exactly one of strength and speed_mps")
        if not isinstance(self.direction, str):
            if math.hypot(*self.direction) == 0.0:
                raise ValueError("direction: the vector must not be zero")
        return self

    def build(self, cell_size_m: float, step_seconds: float, units: Units = "cells") -> BoxCurrent:
        shear, tide = self._mods()
        return box_current(
            self.lo,
            self.hi,
            self.direction,
            cell_size_m=cell_size_m,
            step_seconds=step_seconds,
            strength=self.strength,
            speed_mps=self.speed_mps,
            units=units,
            edge_width_m=self.edge_width_m,
            shear=shear,
            tide=tide,
        )


class UniformCurrentSpec(_Modulation):
    """The same flow everywhere (fields.UniformCurrent)."""

    kind: Literal["uniform"]
    velocity_mps: tuple[
        Annotated[float, Strict(), Field(ge=-MAX_SPEED_MPS, le=MAX_SPEED_MPS)],
        Annotated[float, Strict(), Field(ge=-MAX_SPEED_MPS, le=MAX_SPEED_MPS)],
        Annotated[float, Strict(), Field(ge=-MAX_SPEED_MPS, le=MAX_SPEED_MPS)],
    ] = Field(description="(east, north, down) m/s; each in [-10, 10]")

    def build(self) -> UniformCurrent:
        shear, tide = self._mods()
        return UniformCurrent(self.velocity_mps, shear=shear, tide=tide)


VariableKey = Literal["x", "y", "z", "t", "u", "v", "w"]


class GriddedCurrentSpec(_Strict):
    """A current field read from a file (ocean/files.py), interpolated multilinearly."""

    kind: Literal["grid"]
    path: str = Field(
        min_length=1,
        max_length=4096,
        description="the .npz or NetCDF-3 file; relative to the mission file's folder",
    )
    format: Literal["npz", "netcdf"] | None = Field(
        default=None, description="npz or netcdf; default from the suffix"
    )
    variables: dict[VariableKey, Annotated[str, Field(min_length=1, max_length=256)]] = Field(
        default_factory=dict, description="NetCDF variable names for x, y, z, t, u, v, w"
    )
    outside: Literal["zero", "clamp"] = Field(
        default="zero", description="outside the grid: still water, or the nearest face's value"
    )
    name: str = Field(default="current", max_length=200, description="at most 200 characters")

    def build(
        self,
        base_dir: str | Path | None = None,
        where: str = "path",
        max_bytes: int = MAX_FILE_BYTES,
    ) -> CurrentField:
        return load_current_file(
            self.path,
            fmt=self.format,
            variables={str(k): v for k, v in self.variables.items()},
            outside=self.outside,
            where=where,
            base_dir=base_dir,
            max_bytes=max_bytes,
        )


CurrentFieldSpec = Annotated[
    BoxCurrentSpec | UniformCurrentSpec | GriddedCurrentSpec, Field(discriminator="kind")
]


class OceanSpec(_Strict):
    """The ocean: superposed current fields (v_c = Σ v_i)."""

    currents: list[CurrentFieldSpec] = Field(
        default_factory=list, max_length=MAX_CURRENTS, description="at most 1,000 fields"
    )

    def build(
        self,
        cell_size_m: float,
        step_seconds: float,
        units: Units = "cells",
        base_dir: str | Path | None = None,
        where: str = "ocean",
    ) -> FieldSum:
        """The :class:`FieldSum` of the currents; file errors name
        ``{where}.currents[i].path``."""
        fields: list[CurrentField] = []
        for i, c in enumerate(self.currents):
            if isinstance(c, BoxCurrentSpec):
                fields.append(c.build(cell_size_m, step_seconds, units))
            elif isinstance(c, UniformCurrentSpec):
                fields.append(c.build())
            else:
                fields.append(c.build(base_dir, where=f"{where}.currents[{i}].path"))
        return FieldSum(tuple(fields))


def parse_ocean(data: Any, where: str = "ocean") -> OceanSpec:
    """Validate a mapping as an :class:`OceanSpec`; every problem becomes one
    :class:`OceanError` naming the field path (``ocean.currents.0.speed_mps``) and the
    value."""
    try:
        return OceanSpec.model_validate(data)
    except ValidationError as exc:
        lines = []
        for e in exc.errors()[:20]:
            loc = ".".join(str(p) for p in (where, *e["loc"]))
            lines.append(f"{loc}: {e['msg']} (got {e.get('input')!r:.80})")
        raise OceanError("; ".join(lines)) from None
