"""The Foxglove layout shipped with auvplan: `auvplan layout > auvplan.json`.

A layout in the format Foxglove's "Import from file..." reads (``configById`` +
``layout``): the 3D panel on the world frame (the scene topics, the pose, the plan, a
30 m grid at the sea surface), plots of the battery, the depth, each step's energy and the
replans from /status, the executive's primitive and action as state transitions, the log
panel on /log, and the raw /status. It is package data: ``layouts/auvplan.json``.
"""

from __future__ import annotations

import json
from importlib import resources
from typing import Any

__all__ = ["layout", "layout_text"]


def layout_text() -> str:
    """The layout file's text (JSON)."""
    return (resources.files("auvplan.export") / "layouts" / "auvplan.json").read_text("utf-8")


def layout() -> dict[str, Any]:
    """The layout as a dict."""
    data: dict[str, Any] = json.loads(layout_text())
    return data
