"""A campaign on a real 2-node Ray cluster started on this machine gives the rows of the local
backend. The cluster (`heli_mj.campaign.local_cluster`) is two `ray start --block` processes,
head and worker node of 1 CPU each, with their own temp dir, stopped by their ids afterwards.
Nodes and driver run in a network namespace whose only interface is loopback (Ray would
otherwise give its nodes the machine's network address), so all of the cluster's traffic is
on 127.0.0.1. The cluster is started lean (`TEST_SYSTEM_CONFIG`, no log monitor), and its
driver is handed that config by the head."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from _campaign_helpers import reference_campaign, stable

from heli_mj.campaign import load_rows

ROOT = Path(__file__).resolve().parent.parent
TESTS = Path(__file__).resolve().parent

# nodes and driver, inside the namespace: start the cluster, fly the reference campaign's rows
# on it, report what the cluster was
CLUSTER_CAMPAIGN = """
import json, os, sys
sys.path.insert(0, sys.argv[2])
import ray
from ray._private.state import state
from _campaign_helpers import FAST
from heli_mj.campaign import run_campaign
from heli_mj.campaign.local_cluster import LocalRayCluster
with LocalRayCluster(nodes=2, cpus_per_node=1) as cluster:
    ray.init(address=cluster.address, log_to_driver=False)
    nodes = [n["NodeManagerAddress"] for n in ray.nodes() if n["Alive"]]
    config = state.get_system_config()
    ray.shutdown()
    log_monitors = 0
    for d in os.listdir("/proc"):
        try:
            cmd = open(f"/proc/{d}/cmdline", "rb").read()
        except OSError:
            continue
        log_monitors += b"log_monitor.py" in cmd and cluster._tmp.encode() in cmd
    s = run_campaign(4, workers=2, out_dir=sys.argv[1], backend="ray",
                     ray_address=cluster.address, **FAST)
    left = ray.is_initialized()
print(json.dumps({"address": cluster.address, "nodes": nodes, "safe": s["safe"],
                  "backend": s["backend"], "driver_pid": os.getpid(), "left_connected": left,
                  "procs_left": len(cluster._procs), "config": config,
                  "log_monitors": log_monitors}))
"""


def test_campaign_on_two_ray_nodes_matches_local(tmp_path_factory):
    pytest.importorskip("ray", reason="ray is an optional extra (pip install ray)")
    from heli_mj.campaign.local_cluster import loopback_only

    _out, s1, rows1 = reference_campaign(tmp_path_factory)
    out = tmp_path_factory.mktemp("ray_cluster")
    cmd = [sys.executable, "-c", CLUSTER_CAMPAIGN, str(out), str(TESTS)]
    wrapped = loopback_only(cmd)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p))
    r = subprocess.run(wrapped or cmd, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    info = json.loads(r.stdout.strip().splitlines()[-1])
    assert len(info["nodes"]) == 2
    if wrapped is not None:  # only loopback exists in the namespace
        assert info["address"].startswith("127.0.0.1:")
        assert set(info["nodes"]) == {"127.0.0.1"}
    # the lean test cluster: the head's system config reaches the driver, no log monitor
    from heli_mj.campaign.local_cluster import TEST_SYSTEM_CONFIG

    assert all(info["config"].get(k) == v for k, v in TEST_SYSTEM_CONFIG.items())
    assert info["log_monitors"] == 0
    rows = load_rows(out / "results.jsonl")
    assert stable(rows) == stable(rows1)
    assert info["safe"] == s1["safe"] and info["backend"] == "ray"
    # flown by the cluster's workers, not in the driver; nothing left running or connected
    assert all(r["timing"]["worker"].split(":")[1] != str(info["driver_pid"]) for r in rows)
    assert not info["left_connected"] and info["procs_left"] == 0
