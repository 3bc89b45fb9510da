"""A campaign on a separate Ray cluster: `ray start --head` on 127.0.0.1 and a free port,
`auvplan campaign run --address 127.0.0.1:PORT`, then the cluster is stopped.

Only loopback addresses: the head listens on 127.0.0.1 (RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0
keeps Ray from swapping 127.0.0.1 for the machine's interface address), and the driver
joins it there. The cluster is stopped by the ids of its own processes (what `ray stop`
does, but `ray stop` would stop every Ray on the machine).

This module runs no Ray in the test process itself, so it can run before or after
test_campaign_ray.py.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import sqlite3
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml

from campaign_helpers import descendants, end, naming


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _ray_env() -> dict[str, str]:
    return dict(
        os.environ,
        RAY_USAGE_STATS_ENABLED="0",
        RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER="0",
    )


def _ray_command() -> list[str]:
    script = Path(sys.executable).with_name("ray")
    if script.exists():
        return [str(script)]
    return [sys.executable, "-c", "from ray.scripts.scripts import main; main()"]


def stop_cluster(temp_dir: str) -> None:
    """Stop the cluster whose temp dir is `temp_dir`: the processes that name it on their
    command line (gcs_server, raylet, ...) and all their descendants, by id."""
    end(descendants(naming(temp_dir)), grace_s=3.0)


@pytest.fixture
def ray_head() -> Iterator[str]:
    """A Ray head started by `ray start --head` on 127.0.0.1 and a free port; stopped at
    the end. Yields its address."""
    temp_dir = tempfile.mkdtemp(prefix="auvray", dir="/tmp")  # short: socket paths
    port = _free_port()
    cmd = [
        *_ray_command(),
        "start",
        "--head",
        "--node-ip-address=127.0.0.1",
        f"--port={port}",
        "--num-cpus=2",
        "--include-dashboard=false",
        "--disable-usage-stats",
        f"--temp-dir={temp_dir}",
    ]
    try:
        started = subprocess.run(cmd, env=_ray_env(), capture_output=True, text=True, timeout=180)
        assert started.returncode == 0, started.stdout + started.stderr
        yield f"127.0.0.1:{port}"
    finally:
        stop_cluster(temp_dir)
        shutil.rmtree(temp_dir, ignore_errors=True)


def test_campaign_on_a_ray_start_head_cluster(tmp_path: Path, ray_head: str) -> None:
    spec = tmp_path / "spec.yaml"
    spec.write_text(
        yaml.safe_dump(
            {
                "name": "on-a-cluster",
                "missions": ["whale-p25"],
                "seeds": {"from": 0, "to": 5},
                "replan": [True, False],
            }
        )
    )
    store = tmp_path / "cluster.sqlite"
    cmd = [
        sys.executable,
        "-c",
        "from auvplan.cli import main; main()",
        "campaign",
        "run",
        str(spec),
        "--store",
        str(store),
        "--address",
        ray_head,
        "--json",
    ]
    res = subprocess.run(cmd, env=_ray_env(), capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    summary = json.loads(res.stdout)
    assert summary["engine"] == "ray"
    assert summary["address"] == ray_head
    assert summary["cluster"] == ray_head
    assert summary["workers"] == 2  # the cluster's CPUs
    assert (summary["planned"], summary["done"], summary["failed"]) == (12, 12, 0)
    con = sqlite3.connect(store)
    try:
        assert con.execute("SELECT count(*) FROM runs WHERE error IS NULL").fetchone()[0] == 12
        engine, address, cluster = con.execute(
            "SELECT engine, address, cluster FROM campaigns"
        ).fetchone()
        assert (engine, address, cluster) == ("ray", ray_head, ray_head)
        hosts = {r[0] for r in con.execute("SELECT DISTINCT host FROM runs")}
        assert hosts == {socket.gethostname()}
    finally:
        con.close()
    # the same command again skips every run
    again = subprocess.run(cmd, env=_ray_env(), capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout)["skipped"] == 12
