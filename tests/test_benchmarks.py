"""The benchmark scripts run (they print figures; nothing here checks a speed)."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parent.parent / "benchmarks"


def test_city_scale_runs_and_checks_the_three_astar_modes_agree():
    """city_scale.py had stopped running (it called Scenario methods that moved to
    hazard_sim.build); its A* rows assert that the compiled episodes, the compiled planner in
    the Python loop and the Python reference give the same outcomes."""
    r = subprocess.run([sys.executable, str(BENCH / "city_scale.py"), "--sizes", "16",
                        "--astar-only", "--astar-pairs", "3", "--minigrid-steps", "50"],
                       capture_output=True, text=True, timeout=600, cwd=BENCH)
    assert r.returncode == 0, r.stdout + r.stderr[-3000:]
    for name in ("a*", "a*-now"):
        assert f"[16] evaluate {name}, flood A, 6 episodes" in r.stdout, r.stdout
    assert r.stdout.count("in every mode (same outcomes)") == 2, r.stdout


def test_city_scale_many_maps_separates_the_map_data_from_the_learning():
    """The many-maps rows docs/speed.md quotes: the ten maps repeated to more worlds must play
    the same episodes as the ten (the same table entries), so the only difference is the map
    data (distinct maps give the learner other states: over 2000 episodes, more of them)."""
    r = subprocess.run([sys.executable, str(BENCH / "city_scale.py"), "--sizes", "16",
                        "--many-maps", "20", "--many-maps-only", "--iterations", "3",
                        "--flood", "A", "--minigrid-steps", "50"],
                       capture_output=True, text=True, timeout=600, cwd=BENCH)
    assert r.returncode == 0, r.stdout + r.stderr[-3000:]
    found = dict(re.findall(r"(10 maps|repeated to 20 worlds|; 20 maps) [\d,]+ steps/s \(\d+%; ([\d,]+) entries",
                            r.stdout))
    assert len(found) == 3, r.stdout
    assert found["10 maps"] == found["repeated to 20 worlds"], r.stdout
    for n in ("5", "10"):  # ten would be compared with itself
        bad = subprocess.run([sys.executable, str(BENCH / "city_scale.py"), "--many-maps", n],
                             capture_output=True, text=True, timeout=60, cwd=BENCH)
        assert bad.returncode == 2 and "--many-maps" in bad.stderr and f"not {n}" in bad.stderr, bad.stderr


def test_ros_graph_as_three_processes_prints_its_rate():
    """ros_graph.py --processes starts the installed world, station and agent executables as
    ros2 launch does and prints the steady-state ticks/s row (no speed is checked)."""
    pytest.importorskip("rclpy")
    r = subprocess.run([sys.executable, str(BENCH / "ros_graph.py"), "--processes", "--sizes", "32",
                        "--episodes", "1", "--timeout", "120"], capture_output=True, text=True, timeout=450,
                       cwd=BENCH)
    assert r.returncode == 0, r.stdout + r.stderr[-3000:]
    rows = [line.split() for line in r.stdout.splitlines() if line.split()[:2] == ["32", "1"]]
    assert len(rows) == 1 and int(rows[0][2]) > 10 and float(rows[0][3]) > 0, r.stdout


def test_kernel_ab_refuses_what_it_cannot_compare(tmp_path):
    """kernel_ab.py (the paired A/B of two kernel versions docs/speed.md quotes) names a
    revision that does not exist, and too few pairs for quartiles, before starting a worker."""
    for a, b in (("no-such-revision", "HEAD"), ("HEAD", "no-such-revision")):
        # a hang guard, not a speed check: refusing takes well under a second, while a worker
        # started first (as before 8dc8924) compiles for about a minute before it can be stopped
        r = subprocess.run([sys.executable, str(BENCH / "kernel_ab.py"), "--a", a, "--b", b],
                           capture_output=True, text=True, timeout=30, cwd=tmp_path)
        assert r.returncode != 0 and "'no-such-revision' is neither a file nor a revision" in r.stderr
    r = subprocess.run([sys.executable, str(BENCH / "kernel_ab.py"), "--a", "HEAD", "--b", "HEAD",
                        "--rounds", "1"], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert r.returncode == 2 and "--rounds 1: need at least 2" in r.stderr
