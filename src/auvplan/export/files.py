"""Output targets of the exports: checked before a run, written atomically.

A file is written to a temporary name in its own directory and renamed over the target
(`os.replace`) only when complete; a bag directory is built inside a temporary directory
beside the target and renamed into place. On any failure, Ctrl-C included, the temporary
is removed, so no partial file or directory is ever left behind.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from auvplan.errors import AuvplanError

__all__ = ["atomic_dir", "atomic_file", "check_dir_target", "check_file_target"]


def _check_parent(path: Path, option: str) -> None:
    parent = path.parent
    if not parent.exists():
        raise AuvplanError(f"{option}: directory '{parent}' does not exist")
    if not parent.is_dir():
        raise AuvplanError(f"{option}: '{parent}' is not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise AuvplanError(f"{option}: cannot write to directory '{parent}' (permission denied)")


def check_file_target(path: Path, option: str) -> None:
    """A file the export will write: not a directory, in a writable directory that exists
    (an existing file is replaced)."""
    if path.is_dir():
        raise AuvplanError(f"{option}: '{path}' is a directory; give the path of a file")
    _check_parent(path, option)
    if path.exists() and not os.access(path, os.W_OK):
        raise AuvplanError(f"{option}: cannot replace '{path}' (permission denied)")


def check_dir_target(path: Path, option: str) -> None:
    """A bag directory the export will create: it must not exist yet (as `ros2 bag
    record -o` wants), in a writable directory that exists."""
    if path.exists() or path.is_symlink():
        raise AuvplanError(
            f"{option}: '{path}' exists; a ROS 2 bag is a new directory, remove it or pick "
            "another name"
        )
    _check_parent(path, option)


def _write_error(option: str, path: Path, exc: OSError) -> AuvplanError:
    return AuvplanError(f"{option}: cannot write '{path}' ({exc.strerror or exc})")


@contextlib.contextmanager
def atomic_file(path: Path, option: str) -> Iterator[Path]:
    """Yield a path that does not exist yet, in a fresh temporary directory beside `path`;
    on success the file written there replaces `path`."""
    try:
        tmpdir = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    except OSError as exc:
        raise _write_error(option, path, exc) from None
    try:
        tmp = tmpdir / path.name
        yield tmp
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except OSError as exc:
        raise _write_error(option, path, exc) from None
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)


@contextlib.contextmanager
def atomic_dir(path: Path, option: str) -> Iterator[Path]:
    """Yield a directory path (not created) inside a temporary directory beside `path`,
    with `path`'s name; on success it is renamed to `path`, which must not exist."""
    try:
        tmpdir = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    except OSError as exc:
        raise _write_error(option, path, exc) from None
    try:
        tmp = tmpdir / path.name
        yield tmp
        for sub in [tmp, *tmp.rglob("*")]:
            os.chmod(sub, 0o755 if sub.is_dir() else 0o644)
        if path.exists():
            raise AuvplanError(f"{option}: '{path}' appeared while the bag was written")
        os.rename(tmp, path)
    except OSError as exc:
        raise _write_error(option, path, exc) from None
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)
