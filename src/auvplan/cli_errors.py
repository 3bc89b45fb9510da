"""How every `auvplan` command reports a user's mistake: the message on stderr, prefixed
`auvplan: error:`, no traceback, exit code 2. Shared by cli.py and its sub-commands."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator

import typer

from auvplan.errors import AuvplanError

EXIT_USAGE = 2


def error(message: str) -> None:
    """Write `auvplan: error: MESSAGE` to stderr."""
    sys.stderr.write(f"auvplan: error: {message}\n")
    sys.stderr.flush()


@contextlib.contextmanager
def user_errors() -> Iterator[None]:
    """Turn an AuvplanError into its message on stderr and exit code 2."""
    try:
        yield
    except AuvplanError as exc:
        error(str(exc))
        raise typer.Exit(EXIT_USAGE) from None
