"""Gridded current files: ``.npz`` and NetCDF-3, read into a :class:`GriddedCurrent`.

Formats (coordinates on the local frame: x east, y north, z depth down, metres; t seconds
from the mission's start; u, v, w in m/s along x, y, z):

* ``.npz`` (numpy's zip of arrays, ``numpy.savez``): 1-D arrays ``x``, ``y``, ``z`` and
  optionally ``t``; arrays ``u``, ``v``, ``w`` of shape (len(x), len(y), len(z)) or
  (len(x), len(y), len(z), len(t)). Pickled objects are refused.
* NetCDF-3 (classic or 64-bit offset; read with :class:`scipy.io.netcdf_file`): coordinate
  variables and velocity variables whose names the spec gives (defaults ``x``, ``y``, ``z``,
  ``t``, ``u``, ``v``, ``w``; ``t`` is optional). Each velocity variable's dimensions must be
  those of the coordinate variables, in any order (CF files store (t, z, y, x)); they are
  transposed to (x, y, z, t). ``scale_factor`` and ``add_offset`` attributes are applied; a
  value equal to ``_FillValue`` or ``missing_value`` is refused (a current field has no
  holes: fill them before).

Checks, each failing with an :class:`OceanError` naming the spec field (`where`), the file
and the value: the file exists and is a regular file; its size (and, for ``.npz``, the
uncompressed size of its members) is at most `max_bytes`; the arrays are present, numeric,
finite, of consistent shapes; each axis strictly increasing; at most `max_samples` grid
points.
"""

from __future__ import annotations

import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.io import netcdf_file

from auvplan.ocean.errors import OceanError
from auvplan.ocean.fields import GriddedCurrent, Outside

MAX_FILE_BYTES = 256 << 20  # 256 MiB
MAX_SAMPLES = 20_000_000  # grid points (x·y·z·t)
AXIS_KEYS = ("x", "y", "z", "t")
VALUE_KEYS = ("u", "v", "w")
DEFAULT_VARIABLES: dict[str, str] = {k: k for k in (*AXIS_KEYS, *VALUE_KEYS)}


def _check_file(path: Path, where: str, max_bytes: int) -> None:
    if not path.exists():
        raise OceanError(f"{where}: file {str(path)!r} does not exist")
    if not path.is_file():
        raise OceanError(f"{where}: {str(path)!r} is not a regular file")
    size = path.stat().st_size
    if size > max_bytes:
        raise OceanError(f"{where}: file {str(path)!r} has {size:,} bytes, over {max_bytes:,}")


def _axis(a: Any, label: str, where: str, path: Path) -> NDArray[np.float64]:
    arr = np.asarray(a)
    if arr.dtype.kind not in "iuf":
        raise OceanError(f"{where}: {path.name}: axis {label!r} is not numeric ({arr.dtype})")
    arr = arr.astype(np.float64)
    if arr.ndim != 1 or arr.size == 0:
        raise OceanError(
            f"{where}: {path.name}: axis {label!r} must be 1-D and non-empty, got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise OceanError(f"{where}: {path.name}: axis {label!r} has NaN or infinite values")
    if arr.size > 1 and not np.all(np.diff(arr) > 0):
        raise OceanError(f"{where}: {path.name}: axis {label!r} must be strictly increasing")
    return arr


def _assemble(
    axes: list[NDArray[np.float64]],
    comps: list[NDArray[np.float64]],
    where: str,
    path: Path,
    outside: Outside,
    max_samples: int,
) -> GriddedCurrent:
    shape = tuple(a.size for a in axes)
    n = int(np.prod(shape))
    if n > max_samples:
        raise OceanError(f"{where}: {path.name}: {n:,} grid points, over {max_samples:,}")
    for key, c in zip(VALUE_KEYS, comps, strict=True):
        if c.shape != shape:
            raise OceanError(
                f"{where}: {path.name}: {key!r} has shape {c.shape}, the axes "
                f"{''.join(AXIS_KEYS[: len(axes)])} need {shape}"
            )
        if not np.all(np.isfinite(c)):
            raise OceanError(f"{where}: {path.name}: {key!r} has NaN or infinite values")
    return GriddedCurrent(
        tuple(axes), np.stack(comps, axis=-1), outside=outside, name=f"{where} ({path.name})"
    )


def _load_npz(
    path: Path, where: str, outside: Outside, max_bytes: int, max_samples: int
) -> GriddedCurrent:
    try:
        with zipfile.ZipFile(path) as z:
            unpacked = sum(i.file_size for i in z.infolist())
    except (zipfile.BadZipFile, OSError) as exc:
        raise OceanError(f"{where}: {str(path)!r} is not an .npz file ({exc})") from None
    if unpacked > max_bytes:
        raise OceanError(
            f"{where}: {str(path)!r} unpacks to {unpacked:,} bytes, over {max_bytes:,}"
        )
    try:
        with np.load(path, allow_pickle=False) as data:
            names = set(data.files)
            missing = [k for k in ("x", "y", "z", *VALUE_KEYS) if k not in names]
            if missing:
                raise OceanError(
                    f"{where}: {path.name} lacks the arrays {missing} (has {sorted(names)})"
                )
            keys = [k for k in AXIS_KEYS if k in names]
            axes = [_axis(data[k], k, where, path) for k in keys]
            comps = []
            for k in VALUE_KEYS:
                c = np.asarray(data[k])
                if c.dtype.kind not in "iuf":
                    raise OceanError(f"{where}: {path.name}: {k!r} is not numeric ({c.dtype})")
                comps.append(c.astype(np.float64))
    except (ValueError, OSError) as exc:
        if isinstance(exc, OceanError):
            raise
        raise OceanError(f"{where}: cannot read {str(path)!r}: {exc}") from None
    return _assemble(axes, comps, where, path, outside, max_samples)


def _load_netcdf(
    path: Path,
    where: str,
    outside: Outside,
    variables: Mapping[str, str],
    max_samples: int,
) -> GriddedCurrent:
    names = {**DEFAULT_VARIABLES, **dict(variables)}
    try:
        nc = netcdf_file(str(path), "r", mmap=False)
    except Exception as exc:  # scipy raises TypeError/ValueError/OSError on a bad file
        raise OceanError(f"{where}: {str(path)!r} is not a NetCDF-3 file ({exc})") from None
    try:
        var = nc.variables
        need = [names[k] for k in ("x", "y", "z", *VALUE_KEYS)]
        missing = [n for n in need if n not in var]
        if missing:
            raise OceanError(
                f"{where}: {path.name} lacks the variables {missing} (has {sorted(var)})"
            )
        keys = ["x", "y", "z"] + (["t"] if names["t"] in var else [])
        axes, dims = [], []
        for k in keys:
            v = var[names[k]]
            if len(v.dimensions) != 1:
                raise OceanError(
                    f"{where}: {path.name}: coordinate {names[k]!r} must have one dimension, "
                    f"has {v.dimensions}"
                )
            axes.append(_axis(v[:].copy(), names[k], where, path))
            dims.append(v.dimensions[0])
        comps = []
        for k in VALUE_KEYS:
            v = var[names[k]]
            if sorted(v.dimensions) != sorted(dims):
                raise OceanError(
                    f"{where}: {path.name}: {names[k]!r} has dimensions {v.dimensions}, "
                    f"expected those of {[names[a] for a in keys]}: {tuple(dims)}"
                )
            raw = np.asarray(v[:]).copy()
            if raw.dtype.kind not in "iuf":
                raise OceanError(f"{where}: {path.name}: {names[k]!r} is not numeric")
            for attr in ("_FillValue", "missing_value"):
                fill = getattr(v, attr, None)
                if fill is not None and np.any(raw == np.asarray(fill).astype(raw.dtype)):
                    raise OceanError(
                        f"{where}: {path.name}: {names[k]!r} has missing values ({attr})"
                    )
            arr = raw.astype(np.float64) * float(getattr(v, "scale_factor", 1.0))
            arr = arr + float(getattr(v, "add_offset", 0.0))
            order = [v.dimensions.index(d) for d in dims]
            comps.append(np.transpose(arr, order))
    finally:
        nc.close()
    return _assemble(axes, comps, where, path, outside, max_samples)


def load_current_file(
    path: str | Path,
    *,
    fmt: str | None = None,
    variables: Mapping[str, str] | None = None,
    outside: Outside = "zero",
    where: str = "path",
    base_dir: str | Path | None = None,
    max_bytes: int = MAX_FILE_BYTES,
    max_samples: int = MAX_SAMPLES,
) -> GriddedCurrent:
    """Read a gridded current file (see the module's docstring) into a
    :class:`GriddedCurrent`.

    `fmt` is ``"npz"`` or ``"netcdf"``; None picks it from the suffix (``.npz``; ``.nc``,
    ``.cdf``, ``.nc3``). A relative `path` is taken from `base_dir` (the mission file's
    folder) when given. `variables` renames the NetCDF variables (keys x, y, z, t, u, v,
    w). `where` is the spec field the errors name."""
    p = Path(path)
    if base_dir is not None and not p.is_absolute():
        p = Path(base_dir) / p
    if fmt is None:
        suffix = p.suffix.lower()
        fmt = "npz" if suffix == ".npz" else "netcdf" if suffix in (".nc", ".cdf", ".nc3") else ""
        if not fmt:
            raise OceanError(
                f"{where}: cannot tell the format of {str(p)!r} from its suffix "
                "(.npz, .nc, .cdf, .nc3); give the format"
            )
    _check_file(p, where, max_bytes)
    if fmt == "npz":
        return _load_npz(p, where, outside, max_bytes, max_samples)
    if fmt == "netcdf":
        return _load_netcdf(p, where, outside, variables or {}, max_samples)
    raise OceanError(f"{where}: format must be 'npz' or 'netcdf', got {fmt!r}")


def save_npz(path: str | Path, field: GriddedCurrent) -> None:
    """Write a gridded current as the ``.npz`` format above (load_current_file's inverse)."""
    arrays = {k: a for k, a in zip(AXIS_KEYS, field.axes, strict=False)}
    for i, k in enumerate(VALUE_KEYS):
        arrays[k] = field.values[..., i]
    np.savez(Path(path), **arrays)  # type: ignore[arg-type]


def save_netcdf(
    path: str | Path, field: GriddedCurrent, variables: Mapping[str, str] | None = None
) -> None:
    """Write a gridded current as NetCDF-3 (classic), the velocity variables stored in CF
    order (t, z, y, x) to show the transposition on reading; `variables` renames them."""
    names = {**DEFAULT_VARIABLES, **dict(variables or {})}
    keys = list(AXIS_KEYS[: len(field.axes)])
    with netcdf_file(str(path), "w") as nc:
        for k, a in zip(keys, field.axes, strict=True):
            nc.createDimension(names[k], a.size)
            v = nc.createVariable(names[k], "d", (names[k],))
            v[:] = a
            v.units = "s" if k == "t" else "m"
        cf = [names[k] for k in reversed(keys)]
        for i, k in enumerate(VALUE_KEYS):
            v = nc.createVariable(names[k], "d", tuple(cf))
            v[:] = np.transpose(field.values[..., i], tuple(reversed(range(len(keys)))))
            v.units = "m s-1"
