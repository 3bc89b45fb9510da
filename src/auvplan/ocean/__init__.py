"""The continuous ocean: current fields v_c(x, y, z, t) in m/s on the local frame.

x east, y north, z depth positive down (world/frames.py); t in seconds. See docs/ocean.md.

- fields.py: the fields (uniform, smoothed box, gridded), shear and tide, their sum, and
  the grid strength -> speed rule |V| = strength · cell_size_m / step_seconds;
- files.py: gridded current files (.npz, NetCDF-3), validated;
- spec.py: the pydantic specs (OceanSpec) for mission files.

Imports: numpy, scipy, pydantic and auvplan.errors only.
"""

from auvplan.ocean.errors import OceanError
from auvplan.ocean.fields import (
    DIRECTION_VECTORS,
    STILL_WATER,
    BoxCurrent,
    CurrentField,
    FieldSum,
    GriddedCurrent,
    LinearShear,
    PowerLawShear,
    Tide,
    UniformCurrent,
    smooth_step,
    strength_to_speed,
)
from auvplan.ocean.files import load_current_file, save_netcdf, save_npz
from auvplan.ocean.spec import (
    BoxCurrentSpec,
    GriddedCurrentSpec,
    LinearShearSpec,
    OceanSpec,
    PowerLawShearSpec,
    TideSpec,
    UniformCurrentSpec,
    box_current,
    cell_box_to_metres,
    direction_vector,
    parse_ocean,
)

__all__ = [
    "DIRECTION_VECTORS",
    "STILL_WATER",
    "BoxCurrent",
    "BoxCurrentSpec",
    "CurrentField",
    "FieldSum",
    "GriddedCurrent",
    "GriddedCurrentSpec",
    "LinearShear",
    "LinearShearSpec",
    "OceanError",
    "OceanSpec",
    "PowerLawShear",
    "PowerLawShearSpec",
    "Tide",
    "TideSpec",
    "UniformCurrent",
    "UniformCurrentSpec",
    "box_current",
    "cell_box_to_metres",
    "direction_vector",
    "load_current_file",
    "parse_ocean",
    "save_netcdf",
    "save_npz",
    "smooth_step",
    "strength_to_speed",
]
