"""The ocean's user errors: one :class:`~auvplan.errors.AuvplanError` subclass."""

from __future__ import annotations

from auvplan.errors import AuvplanError


class OceanError(AuvplanError):
    """An ocean spec, field or current file is invalid; the message names the field, the
    file and the value."""
