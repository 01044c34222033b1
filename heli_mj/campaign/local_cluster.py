"""A Ray cluster of several nodes on this one machine, on loopback: to try `--backend ray
--ray-address` before a real cluster, and for the tests and the bench.

Each node is a `ray start --block` process (the head first, then nodes joining it), 1 CPU
each unless told otherwise, with a private temp dir, so nothing lands in the machine's shared
/tmp/ray. Ray's token authentication uses the token this process would use anyway
(RAY_AUTH_TOKEN_PATH if set, else Ray's default token file, which `ray get-auth-token
--generate` creates if there is none), so this process can connect whether or not it has used
Ray before (a Ray driver keeps the token it first loaded). `stop()` (or leaving the `with`
block) ends exactly the processes it started, by their ids: never `ray stop`, which would end
every Ray process of the user.

    with LocalRayCluster(nodes=2) as c:
        run_campaign(..., backend="ray", ray_address=c.address)

The cluster is a test cluster, and started lean: `TEST_SYSTEM_CONFIG` (given to the head,
which hands it to every node, worker and driver of the cluster) keeps a worker leased to a
campaign for up to a minute while it has rows queued, turns off Ray's metrics and task events,
and no node runs a log monitor (heli_mj's drivers connect with log_to_driver=False; with
`log_monitor=True` a driver can have its workers' output printed). A
cluster started with `ray start` by hand, the one `--ray-address` connects to, keeps Ray's
defaults: nothing here changes it.

Ray gives its nodes the machine's network address even when told `--node-ip-address
127.0.0.1` (it only keeps loopback when it finds no network). To keep a test cluster's traffic
on loopback for certain, run the whole thing (nodes and driver) in a network namespace of its
own that has only `lo`: `loopback_only(cmd)` wraps a command so (`unshare -n`, as root).
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from heli_mj.errors import HeliMjError

_PACKAGE_ROOT = Path(__file__).resolve().parent.parent.parent

# Ray's own defaults, changed for the test cluster only:
# - worker_lease_timeout_milliseconds (Ray: 500): a driver hands a leased worker its next
#   queued task only while the lease is younger than this; a landing takes longer, so with
#   Ray's value every row returned the worker and asked for it again, and on the second node
#   (granted by spillback from the head) that cost ~0.1 s a row, several times a campaign;
# - enable_metrics_collection, task_events_report_interval_ms: the metrics and task events
#   nobody reads here (no dashboard, no state API), sent from every process.
TEST_SYSTEM_CONFIG = {"worker_lease_timeout_milliseconds": 60_000,
                      "enable_metrics_collection": False,
                      "task_events_report_interval_ms": 0}


def loopback_only(cmd: list[str]) -> list[str] | None:
    """`cmd` run in a new network namespace whose only interface is loopback (`unshare -n`,
    then `lo` brought up), or None where that is not possible here (not root, no unshare)."""
    unshare, ip = shutil.which("unshare"), shutil.which("ip") or "/usr/sbin/ip"
    if unshare is None or not Path(ip).exists():
        return None
    probe = subprocess.run([unshare, "-n", ip, "link", "set", "lo", "up"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
    if probe.returncode != 0:
        return None
    return [unshare, "-n", "sh", "-c", f'{ip} link set lo up && exec "$0" "$@"', *cmd]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class LocalRayCluster:
    """`nodes` Ray nodes of `cpus_per_node` CPUs on 127.0.0.1. Workers import heli_mj from the
    same source tree as this process (its folder is put first on their PYTHONPATH).

    address: "127.0.0.1:PORT" for `ray.init(address=...)` / `--ray-address` from this
    machine."""

    def __init__(self, nodes: int = 2, cpus_per_node: int = 1, timeout_s: float = 90.0,
                 system_config: dict | None = None, log_monitor: bool = False):
        """`system_config`: Ray system config given to the head (None: `TEST_SYSTEM_CONFIG`,
        {}: Ray's defaults); `log_monitor`: run Ray's log monitor on each node."""
        if nodes < 1 or cpus_per_node < 1:
            raise HeliMjError(f"LocalRayCluster nodes={nodes}, cpus_per_node={cpus_per_node}: "
                              "both must be >= 1")
        self.system_config = dict(TEST_SYSTEM_CONFIG if system_config is None
                                  else system_config)
        self.log_monitor = bool(log_monitor)
        self.nodes = int(nodes)
        self.cpus_per_node = int(cpus_per_node)
        self.timeout_s = float(timeout_s)
        self.address = ""
        self.env: dict[str, str] = {}
        self._procs: list[subprocess.Popen] = []
        self._tmp: str | None = None
        self._log = None

    # -- lifecycle ---------------------------------------------------------------------------
    def __enter__(self) -> LocalRayCluster:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def start(self) -> None:
        try:
            import ray  # noqa: F401 - the nodes run this interpreter's Ray
        except ImportError:
            raise HeliMjError("LocalRayCluster needs Ray: pip install 'heli-mj[ray]'") from None
        # short path: Ray keeps unix sockets under it
        self._tmp = tempfile.mkdtemp(prefix="hmr", dir="/tmp")
        path = os.pathsep.join(p for p in (str(_PACKAGE_ROOT), os.environ.get("PYTHONPATH"))
                               if p)
        self.env = dict(os.environ, RAY_TMPDIR=self._tmp, RAY_USAGE_STATS_ENABLED="0",
                        PYTHONPATH=path)
        if not os.environ.get("RAY_AUTH_TOKEN_PATH"):
            # Ray's default token, made if there is none (what a local ray.init does too)
            subprocess.run([sys.executable, "-m", "ray.scripts.scripts", "get-auth-token",
                            "--generate"], env=self.env, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL, check=False)
        port = _free_port()
        self.address = f"127.0.0.1:{port}"
        self._log = (Path(self._tmp) / "ray_start.log").open("wb")
        cli = [sys.executable, "-m", "ray.scripts.scripts", "start"]
        head = ["--head", "--port", str(port), "--include-dashboard", "false",
                "--temp-dir", self._tmp]
        if self.system_config:
            head += ["--system-config", json.dumps(self.system_config)]
        try:
            self._spawn(cli + head + self._node_args())
            self._wait_for_port(port)
            for _ in range(self.nodes - 1):
                self.add_node()
            self.wait_for_nodes(self.nodes)
        except BaseException:
            self.stop()
            raise

    def add_node(self) -> None:
        """One more node joining the head."""
        self._spawn([sys.executable, "-m", "ray.scripts.scripts", "start", "--address",
                     self.address, *self._node_args()])

    def wait_for_nodes(self, n: int) -> None:
        """Until n nodes are alive (connects, counts, disconnects)."""
        import ray

        was = ray.is_initialized()
        if not was:
            ray.init(address=self.address, log_to_driver=False)
        try:
            t0 = time.monotonic()
            while len([x for x in ray.nodes() if x["Alive"]]) < n:
                if time.monotonic() - t0 > self.timeout_s:
                    raise HeliMjError(f"local Ray cluster: {n} nodes not up in "
                                      f"{self.timeout_s:.0f} s (log: {self._tmp})")
                time.sleep(0.5)
        finally:
            if not was:
                ray.shutdown()

    def stop(self) -> None:
        """End the nodes this object started (SIGTERM: `ray start --block` then stops its
        node's processes) and remove the temp dir."""
        procs, self._procs = self._procs, []
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
        for p in reversed(procs):
            try:
                p.wait(60)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(10)
        if self._log is not None:
            self._log.close()
            self._log = None
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None

    # -- helpers -----------------------------------------------------------------------------
    def _node_args(self) -> list[str]:
        return ["--node-ip-address", "127.0.0.1", "--num-cpus", str(self.cpus_per_node),
                "--include-log-monitor", str(self.log_monitor).lower(),
                "--disable-usage-stats", "--block"]

    def _spawn(self, cmd: list[str]) -> None:
        self._procs.append(subprocess.Popen(cmd, env=self.env, stdout=self._log,
                                            stderr=subprocess.STDOUT,
                                            stdin=subprocess.DEVNULL))

    def _wait_for_port(self, port: int) -> None:
        t0 = time.monotonic()
        while time.monotonic() - t0 < self.timeout_s:
            if any(p.poll() is not None for p in self._procs):
                raise HeliMjError(f"local Ray cluster: a node ended at start (log in "
                                  f"{self._tmp})")
            try:
                with socket.create_connection(("127.0.0.1", port), timeout=1.0):
                    return
            except OSError:
                time.sleep(0.5)
        raise HeliMjError(f"local Ray cluster: head on 127.0.0.1:{port} not up in "
                          f"{self.timeout_s:.0f} s")
