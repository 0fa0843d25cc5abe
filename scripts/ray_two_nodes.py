#!/usr/bin/env python3
"""A two-node Ray cluster on this machine, on loopback only, driven by ``benchmark --address``.

    .venv/bin/python scripts/ray_two_nodes.py [--keep OUT]

Starts a head node (``ray start --head --node-ip-address 127.0.0.1``, 1 CPU) and a second node
that joins it (``ray start --address 127.0.0.1:PORT --node-ip-address 127.0.0.1``, 1 CPU), every
port chosen free on 127.0.0.1, no dashboard, no usage statistics, a small object store, a
session folder of its own. Then it checks that every listening socket of the cluster's
processes is on loopback, runs the same small benchmark with ``--backend ray --address`` and
with the process pool, compares ``results.csv`` and ``curves.csv`` byte for byte, prints the
nodes and the wall times, and stops the cluster: only the processes it
started (found by its own session folder), never ``ray stop``, which would end every Ray on the
machine. Exit 0 when the files are identical, both nodes were alive and started workers, and
every socket was on loopback; 1 otherwise. SIGTERM (and Ctrl-C) stop the cluster the same way
before the script exits (143, 130): a killed run leaves no Ray processes behind.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

LOOPBACK = {"127.0.0.1", "::1", "::ffff:127.0.0.1"}
# the nodes: multi-node on (a second node may join); a driver on this machine: off, which keeps
# the cluster's address 127.0.0.1 (segway_agent.backends.RayBackend does it for --address
# 127.0.0.1:PORT). Usage statistics off everywhere.
ENV = {"RAY_USAGE_STATS_ENABLED": "0", "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "1"}
DRIVER_ENV = {"RAY_USAGE_STATS_ENABLED": "0", "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}
# the small benchmark both runs do: 4 training tasks + 4 random baselines on 16x16
BENCH = ["--sizes", "16", "--densities", "sparse", "--floods", "B", "D", "--methods", "double-q",
         "q-learning", "random", "--iterations", "20", "--pairs", "5", "--quiet"]


def free_ports(n: int) -> list[int]:
    """``n`` distinct ports free on 127.0.0.1 now."""
    socks, ports = [], []
    try:
        for _ in range(n):
            s = socket.socket()
            s.bind(("127.0.0.1", 0))
            socks.append(s)
            ports.append(s.getsockname()[1])
    finally:
        for s in socks:
            s.close()
    return ports


# `ray start` with one change: a node address given as 127.0.0.1 stays 127.0.0.1. Ray's CLI
# otherwise replaces it with the machine's network address whenever multi-node clusters are
# enabled (they must be, for a second node to join), and its servers then listen there and
# on all interfaces.
RAY_START = ("import sys; import ray._private.services as s; "
             "s.resolve_ip_for_localhost = lambda host: host; "
             "from ray.scripts.scripts import main; sys.argv[0] = 'ray'; sys.exit(main())")


def ray_start_cmd() -> list[str]:
    import importlib.util
    if importlib.util.find_spec("ray") is None:
        raise SystemExit("Ray is not installed: pip install -r requirements-sweeps.txt")
    return [sys.executable, "-c", RAY_START, "start"]


def node_args(ports: list[int], worker_lo: int) -> list[str]:
    """The per-node ports (all on the node's address, 127.0.0.1) and small resources."""
    nm, om, ma, dl, dg, re = ports
    return ["--node-ip-address", "127.0.0.1", "--num-cpus", "1", "--object-store-memory",
            str(80 * 2**20), "--node-manager-port", str(nm), "--object-manager-port", str(om),
            "--metrics-export-port", str(ma), "--dashboard-agent-listen-port", str(dl),
            "--dashboard-agent-grpc-port", str(dg), "--runtime-env-agent-port", str(re),
            "--min-worker-port", str(worker_lo), "--max-worker-port", str(worker_lo + 40),
            "--disable-usage-stats"]


class Cluster:
    """The two nodes; ``address`` is the head's ``127.0.0.1:PORT``. Use as a context manager."""

    def __init__(self) -> None:
        # a short path: Ray's socket paths must stay under 107 characters
        self.temp = tempfile.mkdtemp(prefix="ray2n-", dir="/tmp")
        self.env = {**os.environ, **ENV}
        self.driver_env = {**os.environ, **DRIVER_ENV}
        ports = free_ports(15)
        self.port = ports[0]
        self.address = f"127.0.0.1:{self.port}"
        # worker ports: two blocks of 41 above a free port, unlikely to be taken meanwhile
        base = 20000 + (os.getpid() % 2000) * 20
        self.head = ["--head", "--port", str(self.port), "--include-dashboard", "false",
                     "--temp-dir", self.temp,
                     *node_args(ports[2:8], base)]
        self.second = ["--address", self.address, *node_args(ports[8:14], base + 50)]

    def start(self) -> "Cluster":
        try:
            for args in (self.head, self.second):
                r = subprocess.run([*ray_start_cmd(), *args], env=self.env, capture_output=True,
                                   text=True, timeout=180)
                if r.returncode != 0:
                    raise RuntimeError(f"ray start {' '.join(args[:2])} failed:\n{r.stdout}\n"
                                       f"{r.stderr}")
        except BaseException:  # a failed start, or SIGTERM / Ctrl-C while a node starts
            self.stop()
            raise
        return self

    def pids(self) -> list[int]:
        """The cluster's processes: those whose command line names its session folder, and
        their descendants."""
        import psutil
        roots = [p for p in psutil.process_iter(["cmdline"])
                 if self.temp in " ".join(p.info["cmdline"] or [])]
        out = {p.pid for p in roots}
        for p in roots:
            try:
                out.update(c.pid for c in p.children(recursive=True))
            except psutil.Error:
                pass
        return sorted(out)

    def listening(self) -> dict:
        """``{ip: [(pid, kind, port), ...]}`` of the cluster's listening sockets."""
        import psutil
        out: dict = {}
        for pid in self.pids():
            try:
                conns = psutil.Process(pid).net_connections(kind="inet")
            except psutil.Error:
                continue
            for c in conns:
                if c.status == psutil.CONN_LISTEN or not c.raddr:
                    out.setdefault(c.laddr.ip, []).append((pid, c.type.name, c.laddr.port))
        return out

    def nodes(self) -> list[dict]:
        """The live nodes, from a short driver on the cluster."""
        code = ("import json, ray; ray.init(address=%r, logging_level='ERROR', "
                "_node_ip_address='127.0.0.1'); "
                "print(json.dumps([{'ip': n['NodeManagerAddress'], 'cpus': n['Resources'].get('CPU'),"
                " 'alive': n['Alive']} for n in ray.nodes()]))" % self.address)
        r = subprocess.run([sys.executable, "-c", code], env=self.driver_env, capture_output=True,
                           text=True, timeout=120, check=True)
        return [n for n in json.loads(r.stdout.strip().splitlines()[-1]) if n["alive"]]

    def workers_per_node(self) -> list[int]:
        """Per raylet (node), how many Ray worker processes it started."""
        import psutil
        out = []
        for p in psutil.process_iter(["cmdline"]):
            cmd = " ".join(p.info["cmdline"] or [])
            if self.temp in cmd and "raylet" in (p.info["cmdline"] or [""])[0]:
                try:
                    out.append(sum(1 for c in p.children()
                                   if " ".join(c.cmdline()).startswith("ray::")))
                except psutil.Error:
                    out.append(0)
        return out

    def stop(self) -> None:
        """End the processes this cluster started (by id), then remove its session folder. A
        SIGTERM meanwhile waits until they are gone."""
        held: list[int] = []
        main = threading.current_thread() is threading.main_thread()
        old = signal.signal(signal.SIGTERM, lambda s, f: held.append(s)) if main else None
        try:
            self._stop()
        finally:
            if main:
                signal.signal(signal.SIGTERM, old)
                if held:
                    signal.raise_signal(signal.SIGTERM)

    def _stop(self) -> None:
        import psutil
        for sig, wait in ((signal.SIGTERM, 10.0), (signal.SIGKILL, 5.0)):
            pids = self.pids()
            if not pids:
                break
            for pid in pids:
                try:
                    os.kill(pid, sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + wait
            while time.monotonic() < deadline and any(psutil.pid_exists(p) and
                                                      psutil.Process(p).status() != "zombie"
                                                      for p in pids if psutil.pid_exists(p)):
                time.sleep(0.2)
        shutil.rmtree(self.temp, ignore_errors=True)

    def __enter__(self) -> "Cluster":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def bench(out: Path, *extra: str, env=None) -> float:
    """Wall time [s] of ``benchmark`` (a new process) into ``out``."""
    cmd = [sys.executable, "-m", "segway_agent.cli.benchmark", *BENCH, "--out", str(out), *extra]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=900)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {r.returncode}:\n{r.stderr[-2000:]}")
    return time.perf_counter() - t0


def _terminated(signum, frame) -> None:
    """SIGTERM: unwind (``Cluster.__exit__`` stops the nodes), exit 143; a second SIGTERM while
    the cluster is being stopped is ignored, so the stop is not cut short."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise SystemExit(128 + signum)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--keep", type=Path, help="keep both benchmark outputs here")
    args = ap.parse_args()
    signal.signal(signal.SIGTERM, _terminated)  # Python's default would skip every `finally`
    work = Path(tempfile.mkdtemp(prefix="ray-two-nodes-"))
    try:
        t0 = time.perf_counter()
        with Cluster() as cl:
            started = time.perf_counter() - t0
            nodes = cl.nodes()
            addrs = cl.listening()
            print(f"cluster at {cl.address}: {len(nodes)} nodes "
                  f"{[(n['ip'], n['cpus']) for n in nodes]}, started in {started:.1f} s, "
                  f"session folder {cl.temp}", flush=True)
            print(f"listening addresses of its {len(cl.pids())} processes: {sorted(addrs)}")
            # the benchmark as a user runs it: nothing but --address tells it about the cluster
            ray_wall = bench(work / "ray", "--backend", "ray", "--address", cl.address)
            workers = cl.workers_per_node()
            for ip, socks in cl.listening().items():  # the workers' sockets too
                addrs.setdefault(ip, []).extend(socks)
        pool_wall = bench(work / "pool", "--backend", "process", "--workers", "2")
        same = all((work / "ray" / n).read_bytes() == (work / "pool" / n).read_bytes()
                   for n in ("results.csv", "curves.csv"))
        loopback = bool(addrs) and set(addrs) <= LOOPBACK
        print(f"benchmark --backend ray --address {cl.address}: {ray_wall:.1f} s; "
              f"process pool, 2 workers: {pool_wall:.1f} s")
        print(f"Ray workers started per node: {workers}")
        print(f"results.csv and curves.csv identical: {same}; two live nodes: "
              f"{len(nodes) == 2}; loopback only: {loopback}")
        if args.keep:
            shutil.copytree(work, args.keep, dirs_exist_ok=True)
        both = len(workers) == 2 and min(workers) > 0
        return 0 if same and len(nodes) == 2 and loopback and both else 1
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        sys.exit(130)
