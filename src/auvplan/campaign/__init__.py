"""Campaigns: thousands of missions over seeds and parameters, on Ray, stored in SQLite,
resumable, with statistics (`auvplan campaign`; docs/campaigns.md).

* :mod:`~auvplan.campaign.spec`: the campaign spec (YAML, pydantic), its expansion into
  runs (missions x override grid x seeds x replan x repeats) and the run keys;
* :mod:`~auvplan.campaign.runs`: one run in a worker, and the row it becomes;
* :mod:`~auvplan.campaign.engine`: the one implementation of "run many missions", on Ray
  (a local Ray started here, or a cluster) or in this process; :func:`run_campaign`;
* :mod:`~auvplan.campaign.store`: the SQLite store (WAL, one writer);
* :mod:`~auvplan.campaign.stats`: Wilson intervals, t intervals, percentiles, grouping;
* :mod:`~auvplan.campaign.report`: tables, figures, Markdown, JSON, HTML, CSV/Parquet.

The layer sits above the simulator (`sim/`) and below the CLI and the demo. Importing this
package is light: the names below load their module on first use.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "CampaignError",
    "CampaignSpec",
    "InlineEngine",
    "RayEngine",
    "RunResult",
    "RunSpec",
    "Store",
    "execute",
    "execute_run",
    "expand",
    "load_campaign",
    "make_run",
    "run_campaign",
    "write_report",
]

_WHERE = {
    "CampaignError": "spec",
    "CampaignSpec": "spec",
    "RunSpec": "spec",
    "expand": "spec",
    "load_campaign": "spec",
    "make_run": "spec",
    "RunResult": "runs",
    "execute_run": "runs",
    "InlineEngine": "engine",
    "RayEngine": "engine",
    "execute": "engine",
    "run_campaign": "engine",
    "Store": "store",
    "write_report": "report",
}


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(f"auvplan.campaign.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'auvplan.campaign' has no attribute {name!r}")
