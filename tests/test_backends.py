"""The sweep backends: same results everywhere, original errors, prompt cancellation, and a
local Ray that listens on loopback only (real Ray, 2 CPUs, bounded in time)."""

import json
import math
import os
import time

import pytest

from segway_agent.backends import (InlineBackend, ProcessPoolBackend, TaskFailed, make_backend)

TASKS = list(range(12))
EXPECTED = {i: math.factorial(t) for i, t in enumerate(TASKS)}


def _ray_or_skip():
    import importlib.util
    if importlib.util.find_spec("ray") is None:  # not imported: the backend sets Ray's env first
        if os.environ.get("HAZARD_REQUIRE_SWEEPS") == "1":
            pytest.fail("Ray is required here (scripts/test.sh installs requirements-sweeps.txt)")
        pytest.skip("Ray not installed (pip install -r requirements-sweeps.txt)")


@pytest.mark.parametrize("make", [lambda: InlineBackend(1), lambda: ProcessPoolBackend(2)])
def test_local_backends_give_every_result_once(make):
    with make() as be:
        got = dict(be.imap(math.factorial, TASKS))
    assert got == EXPECTED


@pytest.mark.parametrize("make", [lambda: InlineBackend(1), lambda: ProcessPoolBackend(2)])
def test_a_failing_task_surfaces_its_own_error(make):
    with pytest.raises(TaskFailed) as info:
        with make() as be:
            list(be.imap(math.sqrt, [4.0, -1.0]))
    assert info.value.index == 1 and isinstance(info.value.error, ValueError)
    assert "math domain error" in str(info.value)


def test_leaving_early_stops_the_pool_workers():
    be = ProcessPoolBackend(2)
    with pytest.raises(KeyboardInterrupt):
        with be:
            it = be.imap(time.sleep, [0.0, 30.0, 30.0, 30.0])
            next(it)
            procs = list(be._pool._processes.values())
            raise KeyboardInterrupt  # what Ctrl-C does in the driver
    t0 = time.monotonic()
    while any(p.is_alive() for p in procs) and time.monotonic() - t0 < 10:
        time.sleep(0.05)
    assert not any(p.is_alive() for p in procs)


def test_bad_backend_arguments():
    with pytest.raises(ValueError, match="backend must be one of process, ray"):
        make_backend("dask", 2)
    with pytest.raises(ValueError, match="--address joins a Ray cluster"):
        make_backend("process", 2, address="127.0.0.1:6379")
    with pytest.raises(ValueError, match="workers must be an int >= 1"):
        make_backend("process", 0)


def _listening_addresses(pids):
    import psutil
    out = {}
    for pid in pids:
        try:
            conns = psutil.Process(pid).net_connections(kind="inet")
        except psutil.Error:
            continue
        for c in conns:
            if c.status == psutil.CONN_LISTEN or not c.raddr:  # servers and unconnected UDP
                out.setdefault(c.laddr.ip, []).append((pid, c.type.name, c.laddr.port))
    return out


def test_local_ray_gives_the_same_results_and_listens_on_loopback_only():
    _ray_or_skip()
    import psutil
    with make_backend("ray", 2) as be:
        got = dict(be.imap(math.factorial, TASKS))
        with pytest.raises(TaskFailed) as info:
            list(be.imap(math.sqrt, [-1.0]))
        me = psutil.Process()
        ray_pids = [p.pid for p in psutil.process_iter(["cmdline"])
                    if any(k in " ".join(p.info["cmdline"] or [])
                           for k in ("gcs_server", "raylet", "ray::"))]
        addrs = _listening_addresses(ray_pids + [me.pid])
    assert got == EXPECTED
    assert isinstance(info.value.error, ValueError)
    assert ray_pids, "no Ray processes found"
    assert addrs and set(addrs) <= {"127.0.0.1", "::1", "::ffff:127.0.0.1"}, addrs
    import ray
    assert not ray.is_initialized()  # the backend shut down the Ray it started


def _bench(tmp_path, name, *extra):
    from segway_agent.cli.benchmark import main as bench
    out = tmp_path / name
    argv = ["--sizes", "16", "--densities", "sparse", "--floods", "B", "D", "--methods", "double-q",
            "random", "--iterations", "10", "--pairs", "3", "--workers", "2", "--quiet",
            "--out", str(out), *extra]
    assert bench(argv) == 0
    return out


def test_benchmark_results_are_bit_identical_on_every_backend(tmp_path):
    _ray_or_skip()
    pool = _bench(tmp_path, "pool")
    inline = _bench(tmp_path, "inline", "--workers", "1")
    ray_out = _bench(tmp_path, "ray", "--backend", "ray")
    for name in ("results.csv", "curves.csv"):
        ref = (pool / name).read_bytes()
        assert (inline / name).read_bytes() == ref and (ray_out / name).read_bytes() == ref, name
    # every task's result was written on the driver, one file per task
    assert len(list((ray_out / "cells").glob("*.json"))) == 4


def test_benchmark_on_ray_stops_on_ctrl_c_keeps_finished_tasks_and_resumes(tmp_path):
    """A terminal's Ctrl-C (SIGINT to the whole process group, Ray's processes included)."""
    import re
    import signal
    import subprocess
    import sys

    from test_errors import BENCH, _env, _wait_for, assert_resumes_one_done
    _ray_or_skip()
    cmd = [sys.executable, "-m", "segway_agent.cli.benchmark", *BENCH, "--backend", "ray",
           "--out", str(tmp_path)]
    cells = tmp_path / "cells"
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=_env(), start_new_session=True)
    _wait_for(lambda: (cells / "32-sparse-A-random.json").exists(), proc)
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err, err
    assert sorted(p.name for p in cells.glob("*.json")) == ["32-sparse-A-random.json"]
    m = re.search(r"interrupted: (\d+) of 2 tasks are finished and kept", err)
    assert m and int(m.group(1)) == 1, err
    assert_resumes_one_done(cmd)


def test_curves_csv_does_not_depend_on_the_order_tasks_finish(tmp_path):
    """Workers finish tasks in any order; every output, curves.csv included, is sorted."""
    from segway_agent.cli.benchmark import write_outputs
    out = _bench(tmp_path, "once", "--workers", "1")
    results = [json.loads(p.read_text()) for p in sorted((out / "cells").glob("*.json"))]
    meta = json.loads((out / "benchmark.json").read_text())
    for order, name in ((results, "a"), (results[::-1], "b")):
        (tmp_path / name).mkdir()
        write_outputs(tmp_path / name, order, meta, {})
    for f in ("results.csv", "curves.csv", "results_by_seed.csv"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f


def test_two_node_ray_cluster_on_loopback_gives_the_process_pool_results():
    """scripts/ray_two_nodes.py: a head and a second node started with `ray start` on
    127.0.0.1, `benchmark --backend ray --address` on it, the same results.csv / curves.csv as
    the process pool byte for byte, every socket on loopback, both nodes used, then stopped."""
    _ray_or_skip()
    import subprocess
    import sys
    from pathlib import Path
    script = Path(__file__).resolve().parent.parent / "scripts" / "ray_two_nodes.py"
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr[-3000:]
    assert "results.csv and curves.csv identical: True; two live nodes: True; loopback only: True" \
        in r.stdout
    import psutil
    folder = r.stdout.split("session folder ", 1)[1].split()[0]
    left = [p.pid for p in psutil.process_iter(["cmdline"])
            if folder in " ".join(p.info["cmdline"] or [])]
    assert not left, f"cluster processes left running: {left}"


def test_two_node_ray_script_stops_its_cluster_on_sigterm():
    """A SIGTERM to scripts/ray_two_nodes.py while its cluster runs stops both nodes (it used
    to exit at once and leave them running) and exits 143."""
    _ray_or_skip()
    import signal
    import subprocess
    import sys
    from pathlib import Path
    import psutil
    script = Path(__file__).resolve().parent.parent / "scripts" / "ray_two_nodes.py"
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()  # printed once both nodes are up
        assert "session folder " in line, line + proc.stderr.read()[-3000:]
        folder = line.split("session folder ", 1)[1].split()[0]

        def cluster():
            return [p.pid for p in psutil.process_iter(["cmdline"])
                    if folder in " ".join(p.info["cmdline"] or [])]

        assert cluster(), "no cluster processes found while the script runs"
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=120) == 143, proc.stderr.read()[-3000:]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert not cluster(), f"cluster processes left running: {cluster()}"
    assert not Path(folder).exists()
