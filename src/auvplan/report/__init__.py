"""Reports of mission runs: figures (matplotlib) and summary tables (JSON, Markdown).

Everything here reads a :class:`~auvplan.sim.log.RunLog` only, never the simulator's
insides. matplotlib is imported inside the plotting functions, so importing this package
stays light.

Every file is written atomically: to a temporary file in the target's directory, then moved
over the target with :func:`os.replace`, so an interrupted run leaves no half-written file.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_path", "atomic_write_text"]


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
