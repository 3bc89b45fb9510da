"""Reports of mission runs: figures (matplotlib), the interactive HTML page (plotly) and
summary tables (JSON, Markdown).

Everything here reads a :class:`~auvplan.sim.log.RunLog` only, never the simulator's
insides. The scene's geometry is described once, renderer-neutral, by
:mod:`auvplan.report.scene`; :mod:`~auvplan.report.figures`, :mod:`~auvplan.report.html`
and the Foxglove export draw that description. matplotlib and plotly are imported inside
the drawing functions, so importing this package stays light.

Every file is written atomically: to a temporary file in the target's directory, then moved
over the target with :func:`os.replace`, so an interrupted run leaves no half-written file.
Every JSON text is strict JSON (:func:`json_text`): a float that is not finite is null.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

__all__ = ["atomic_path", "atomic_write_text", "finite", "json_text"]


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside `path`; on success move it over `path`.

    On an exception (KeyboardInterrupt included) the temporary file is removed and `path`
    is left as it was.
    """
    target = Path(path)
    fd, tmp_name = tempfile.mkstemp(
        prefix=f".{target.name}.", suffix=".tmp", dir=target.parent or Path(".")
    )
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; give the file ordinary permissions
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write `text` (UTF-8) to `path` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def finite(value: Any) -> Any:
    """`value` (dicts, lists and tuples walked) with each NaN or infinite float as None."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite(v) for v in value]
    return value


def json_text(value: Any, indent: int | None = None) -> str:
    """Strict JSON (RFC 8259) of `value`: never NaN or Infinity, a non-finite float is null."""
    return json.dumps(finite(value), indent=indent, allow_nan=False)
