"""Issue 9: bad files, bad arguments, OS errors and interruptions give one clear line and a
known exit status (2, or 130 / 143 on Ctrl-C / SIGTERM), never a traceback."""

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from hazard_sim.fileio import atomic_write_text, remove_stale_temporaries

ROOT = Path(__file__).resolve().parents[1]


# --- stale temporary files after kill -9 ---------------------------------------------------------
def test_temporary_file_of_a_killed_writer_is_removed_on_the_next_write(tmp_path):
    target = tmp_path / "config.json"
    code = textwrap.dedent("""
        import os, sys, time
        import hazard_sim.fileio as f
        def hang(fd):
            print("writing", flush=True)
            time.sleep(120)
        f.os.fsync = hang
        f.atomic_write_text(sys.argv[1], "new")
    """)
    proc = subprocess.Popen([sys.executable, "-c", code, str(target)], stdout=subprocess.PIPE,
                            text=True)
    try:
        assert proc.stdout.readline().strip() == "writing"
    finally:
        proc.kill()  # kill -9 in the middle of the write
        proc.wait(timeout=30)
    left = [p.name for p in tmp_path.iterdir()]
    assert len(left) == 1 and left[0].startswith(f".config.json.{proc.pid}.")
    # files that are not ours, and a write in progress (this process is alive), stay
    mine = tmp_path / f".config.json.{os.getpid()}.abcdefgh.tmp"
    keep = [tmp_path / ".config.json.tmp", tmp_path / "notes.tmp", tmp_path / ".x.json.1.a.tmp",
            mine]
    for p in keep:
        p.write_text("keep")
    atomic_write_text(target, "fresh")
    assert target.read_text() == "fresh"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["config.json"] + [p.name for p in keep])
    # the folder-wide clean-up the tools run at start finds the same kind of file
    (tmp_path / f".other.csv.{proc.pid}.zzzzzzzz.tmp").write_text("stale")
    assert [p.name for p in remove_stale_temporaries(tmp_path)] == [f".other.csv.{proc.pid}.zzzzzzzz.tmp"]


def test_full_disk_names_the_file_and_leaves_no_temporary(tmp_path, monkeypatch):
    import errno
    import hazard_sim.fileio as fileio

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(fileio.os, "fsync", full)
    target = tmp_path / "results.csv"
    with pytest.raises(OSError) as err:
        atomic_write_text(target, "x")
    assert err.value.errno == errno.ENOSPC and err.value.filename == str(target)
    assert list(tmp_path.iterdir()) == []


# --- conftest ------------------------------------------------------------------------------------
@pytest.mark.parametrize("given", ["77", None])
def test_conftest_respects_a_callers_ros_domain_id(given):
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    if given is not None:
        env["ROS_DOMAIN_ID"] = given
    code = ("import runpy, os; runpy.run_path(%r); "
            "print(os.environ['ROS_DOMAIN_ID'], os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'])"
            % str(ROOT / "tests" / "conftest.py"))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True).stdout.split()
    assert out[1] == "LOCALHOST"
    if given is not None:
        assert out[0] == given
    else:
        assert 0 <= int(out[0]) <= 232
