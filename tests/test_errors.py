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


# --- one error path for the command-line tools: one line, exit 2 ----------------------------------
def _table():
    import segway_agent
    return Path(segway_agent.__file__).parent / "data" / "default_qtable.npz"


def _cli(name):
    if name == "hazard_sim":
        from hazard_sim.cli import main
    elif name == "train":
        from segway_agent.cli.train import main
    elif name == "evaluate":
        from segway_agent.cli.evaluate import main
    else:
        from segway_agent.cli.benchmark import main
    return main


def _one_line_error(capsys, text):
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err
    last = err.splitlines()[-1]
    assert text in last, err
    return last


BAD_ARGUMENTS = [
    ("evaluate", ["--policy", "random", "--pairs", "0"], "argument --pairs: must be in [1, 100], got 0"),
    ("evaluate", ["--policy", "random", "--pairs", "101"], "argument --pairs: must be in [1, 100]"),
    ("evaluate", ["--policy", "random", "--maps", "10"], "argument --maps: must be in [0, 9], got 10"),
    ("evaluate", ["--policy", "random", "--seed", "-5"], "argument --seed: must be in [0, 2147483647], got -5"),
    ("train", ["--out", "x", "--checkpoint-every", "-1"], "argument --checkpoint-every: expected an integer >= 0"),
    ("train", ["--out", "x", "--eval-pairs", "101"],
     "argument --eval-pairs: must be in [0, 100], got 101"),
    ("train", ["--out", "x", "--seed", "-5"], "argument --seed: must be in [0, 2147483647], got -5"),
    ("train", ["--out", "x", "--iterations", "0"], "argument --iterations: must be >= 1, got 0"),
    ("train", ["--out", "x", "--alpha", "3"], "argument --alpha: must be in (0, 1], got 3.0"),
    ("train", ["--out", "x", "--flood-speed", "-1"],
     "argument --flood-speed: must be in [0, 100] [cells/tick], got -1.0"),
    ("train", ["--out", "x", "--size", "7"], "argument --size: must be in [8, 1024] [cells], got 7"),
    ("train", ["--out", "x", "--window", "2.5"], "argument --window: must be an integer [cells], got '2.5'"),
    ("benchmark", ["--iterations", "0"], "argument --iterations: must be >= 1, got 0"),
    ("benchmark", ["--pairs", "0"], "argument --pairs: must be in [1, 100], got 0"),
    ("benchmark", ["--pairs", "-1"], "argument --pairs: must be in [1, 100], got -1"),
    ("benchmark", ["--sizes", "7"], "argument --sizes: must be in [8, 1024] [cells], got 7"),
    ("benchmark", ["--workers", "0"], "argument --workers: expected an integer in [1, 256], got '0'"),
    ("benchmark", ["--seed", "-5"], "argument --seed: must be in [0, 2147483647], got -5"),
    ("hazard_sim", ["show", "--tick", "-1"], "argument --tick: expected an integer in [0, 100000]"),
    ("hazard_sim", ["show", "--flood-speed", "-1"], "argument --flood-speed: must be in [0, 100]"),
    ("hazard_sim", ["replay", "--fps", "0"], "argument --fps: expected a finite number in (0, 1000]"),
    ("hazard_sim", ["generate", "--seed", "-5"], "argument --seed: must be in [0, 2147483647], got -5"),
]


# if a check were missing, these make the run short and keep it in tmp_path
SAFE = {"train": ["--size", "16", "--maps", "0", "--iterations", "2", "--epoch", "1",
                  "--eval-pairs", "0", "--quiet"],
        "benchmark": ["--sizes", "16", "--densities", "sparse", "--floods", "A", "--methods",
                      "random", "--workers", "1", "--iterations", "2", "--pairs", "1", "--quiet"],
        "evaluate": ["--maps", "0", "--pairs", "1"], "hazard_sim": []}


@pytest.mark.parametrize("tool, argv, text", BAD_ARGUMENTS)
def test_bad_arguments_are_one_argparse_line_and_exit_2(tmp_path, capsys, tool, argv, text):
    argv = [str(tmp_path / "out") if a == "x" else a for a in argv]
    if tool == "benchmark":
        argv += ["--out", str(tmp_path / "out")]
    sub = argv[:1] if tool == "hazard_sim" else []
    assert _cli(tool)(sub + SAFE[tool] + argv[len(sub):]) == 2
    _one_line_error(capsys, f"error: {text}")


def test_bad_files_and_os_errors_are_one_line_naming_the_path(tmp_path, capsys, monkeypatch):
    show = _cli("hazard_sim")
    assert show(["show", "--map-file", str(tmp_path)]) == 2
    _one_line_error(capsys, f"error: {tmp_path}: is a folder, not a map file")
    walled = tmp_path / "walled.map"
    walled.write_text("S@...\nS@...\n")
    assert show(["show", "--map-file", str(walled)]) == 2
    _one_line_error(capsys, f"error: {walled}: the safe zone cannot be reached from any start cell")
    full = tmp_path / "full.map"
    full.write_text("SS\nSS\n")
    assert show(["replay", "--map-file", str(full)]) == 2
    _one_line_error(capsys, f"error: {full}: no open start cell")

    train = _cli("train")
    afile = tmp_path / "afile"
    afile.write_text("x")
    small = ["--size", "16", "--maps", "0", "--iterations", "4", "--epoch", "2", "--quiet",
             "--eval-pairs", "0"]
    assert train(small + ["--out", str(afile)]) == 2
    _one_line_error(capsys, f"error: --out {afile}: {afile} is a file, not a folder")
    assert train(small + ["--out", str(afile / "run")]) == 2
    _one_line_error(capsys, f"{afile} is a file, not a folder")

    evaluate = _cli("evaluate")
    assert evaluate(["--policy", "random", "--maps", "0", "--pairs", "1", "--json", str(tmp_path)]) == 2
    _one_line_error(capsys, f"error: --json {tmp_path}: is a folder; give a file name")
    assert evaluate(["--qtable", str(tmp_path)]) == 2
    _one_line_error(capsys, f"error: {tmp_path}: is a folder, not a Q-table file")

    # a read-only folder and a full disk (simulated: root may write anywhere)
    import errno
    import hazard_sim.fileio as fileio
    real_mkstemp = fileio.tempfile.mkstemp

    def read_only(*a, **k):
        raise PermissionError(errno.EACCES, "Permission denied", "/x/.tmp")
    monkeypatch.setattr(fileio.tempfile, "mkstemp", read_only)
    ro = tmp_path / "ro"
    assert train(small + ["--out", str(ro)]) == 2
    _one_line_error(capsys, f"error: {ro}: permission denied")
    monkeypatch.setattr(fileio.tempfile, "mkstemp", real_mkstemp)

    def no_space(fd):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(fileio.os, "fsync", no_space)
    assert train(small + ["--out", str(tmp_path / "run")]) == 2
    _one_line_error(capsys, f"error: {tmp_path / 'run' / 'config.json'}: no space left on the device")
    assert evaluate(["--policy", "random", "--maps", "0", "--pairs", "1",
                     "--json", str(tmp_path / "ev.json")]) == 2
    _one_line_error(capsys, f"error: {tmp_path / 'ev.json'}: no space left on the device")
    assert not list(tmp_path.glob("**/.*.tmp"))


def test_a_failed_worker_task_is_one_line_naming_the_task(tmp_path, capsys):
    bench = _cli("benchmark")
    argv = ["--sizes", "16", "--densities", "sparse", "--floods", "B", "--methods", "double-q",
            "random", "--iterations", "4", "--pairs", "1", "--out", str(tmp_path), "--quiet"]
    assert bench(argv + ["--workers", "1"]) == 0
    capsys.readouterr()
    (tmp_path / "cells" / "16-sparse-B-double-q-s0.json").unlink()
    (tmp_path / "cells" / "16-sparse-B-random.json").unlink()
    [ck] = tmp_path.glob("runs/*/checkpoint.npz")
    ck.write_bytes(b"broken")
    assert bench(argv + ["--workers", "2"]) == 2  # the QTableError is raised inside a worker
    last = _one_line_error(capsys, "error: task 16-sparse-B-double-q-s0: ")
    assert f"{ck}: not a Q-table file" in last and "tasks finished and kept" in last


# --- interruptions: a real process, a real signal ------------------------------------------------
def _env():
    env = dict(os.environ)
    env.setdefault("MPLBACKEND", "Agg")
    return env


def _default_sigint():
    """In the child: Python's own Ctrl-C handling even if this suite was started with SIGINT
    ignored (a background job), as a terminal would give it."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _wait_for(pred, proc, timeout=180.0):
    import time
    end = time.monotonic() + timeout
    while not pred():
        if proc.poll() is not None:
            out, err = proc.communicate()
            raise AssertionError(f"exited early ({proc.returncode}): {out}\n{err}")
        if time.monotonic() > end:
            proc.kill()
            raise AssertionError("timed out waiting")
        time.sleep(0.1)


BENCH = ["--sizes", "32", "--densities", "sparse", "--floods", "A", "--methods", "random",
         "double-q", "--iterations", "100000", "--pairs", "2", "--workers", "2", "--quiet"]


@pytest.mark.parametrize("how", ["SIGINT to the group", "SIGINT to the driver", "SIGTERM to the group"])
def test_benchmark_stops_on_a_signal_keeps_finished_tasks_and_resumes(tmp_path, how):
    import re
    cmd = [sys.executable, "-m", "segway_agent.cli.benchmark", *BENCH, "--out", str(tmp_path)]
    cells = tmp_path / "cells"
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=_env(), start_new_session=True)
    # the baseline finishes in seconds; the learner (100000 iterations) is still training
    _wait_for(lambda: (cells / "32-sparse-A-random.json").exists(), proc)
    sig = signal.SIGTERM if "SIGTERM" in how else signal.SIGINT
    if "group" in how:
        os.killpg(proc.pid, sig)
    else:
        os.kill(proc.pid, sig)
    out, err = proc.communicate(timeout=120)  # bounded; a hang fails here
    assert proc.returncode == (143 if sig == signal.SIGTERM else 130), err
    assert "Traceback" not in err and "leaked" not in err, err
    kept = sorted(p.name for p in cells.glob("*.json"))
    assert kept == ["32-sparse-A-random.json"]
    m = re.search(r"interrupted: (\d+) of 2 tasks are finished and kept", err)
    assert m and int(m.group(1)) == len(kept), err  # it says what is on disk
    assert "re-run the same command to resume" in err
    assert_resumes_one_done(cmd)


def assert_resumes_one_done(cmd):
    """The same command resumes: its start line reuses the one finished task (then Ctrl-C)."""
    again = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env=_env(), start_new_session=True)
    first = again.stdout.readline()
    os.killpg(again.pid, signal.SIGINT)
    _, err2 = again.communicate(timeout=120)
    assert "2 tasks (1 already done)" in first, first + err2
    assert again.returncode == 130 and "Traceback" not in err2, err2


@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_train_stops_on_a_signal_and_says_which_checkpoint_it_kept(tmp_path, sig, status):
    from segway_agent.qtable import read_meta
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "segway_agent.cli.train", "--size", "16", "--maps", "0",
           "--iterations", "1000000", "--checkpoint-every", "5", "--quiet", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=_env(), start_new_session=True)
    _wait_for(lambda: (out / "checkpoint.npz").exists(), proc)
    os.killpg(proc.pid, sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == status and "Traceback" not in err, err
    done = read_meta(out / "checkpoint.npz")["training"]["iteration"]
    assert f"checkpoint.npz holds iteration {done} of 1000000; re-run the same command" in err


def test_benchmark_refuses_a_bad_report_file_before_any_work(tmp_path, capsys):
    bench = _cli("benchmark")
    argv = ["--sizes", "16", "--densities", "sparse", "--floods", "A", "--methods", "random",
            "--pairs", "1", "--workers", "1", "--quiet", "--out", str(tmp_path / "out")]
    assert bench(argv + ["--reported", str(tmp_path / "missing.csv")]) == 2
    _one_line_error(capsys, f"error: --reported {tmp_path / 'missing.csv'}: no such file")
    assert bench(argv + ["--reported", str(tmp_path)]) == 2
    _one_line_error(capsys, f"error: {tmp_path}: is a folder, not a file")
    bad = tmp_path / "rep.csv"
    bad.write_text("size,density,flood,reported_success,kind,report_says\n32,sparse,A,abc,x,y\n")
    assert bench(argv + ["--reported", str(bad)]) == 2
    _one_line_error(capsys, f"error: {bad}: not a report success-rate table")
    assert not (tmp_path / "out" / "cells").exists() or not list((tmp_path / "out" / "cells").iterdir())


def test_every_numeric_setting_is_checked_at_parse_time():
    import argparse
    from hazard_sim.scenario import SETTINGS, arg_type
    for name, s in SETTINGS.items():
        parse = arg_type(name)
        if s.kind is str:
            assert parse("x") == "x" if s.choices is None else True
            continue
        if s.kind is bool:
            assert parse("true") is True and parse("0") is False
            continue
        assert parse(str(s.default)) == s.default
        for bad in (str(s.low - 1), str(s.high * 2 + 1), "nan", "abc"):
            with pytest.raises(argparse.ArgumentTypeError, match="must be"):
                parse(bad)


@pytest.mark.parametrize("numba_cache", ["warm", "cold"])
def test_evaluate_stops_on_ctrl_c_and_writes_nothing(tmp_path, numba_cache):
    """Cold: a fresh numba cache, so the Ctrl-C lands while the A* compiles (numba then turns
    the KeyboardInterrupt into a RuntimeError; a fresh clone's first run did exactly that)."""
    out = tmp_path / "ev.json"
    cmd = [sys.executable, "-c", "import sys; from segway_agent.cli.evaluate import main; "
           "print('go', flush=True); sys.exit(main(sys.argv[1:]))",
           "--policy", "astar", "--size", "128", "--pairs", "100", "--json", str(out)]
    env = _env()
    if numba_cache == "cold":
        env["NUMBA_CACHE_DIR"] = str(tmp_path / "numba-cache")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, start_new_session=True, preexec_fn=_default_sigint)
    assert proc.stdout.readline().strip() == "go"
    import time
    time.sleep(0.5)  # inside main: the maps, the compiled code's load (or compile), the episodes
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "Traceback" not in err, err
    assert "interrupted: nothing written" in err and not out.exists()


def test_a_ctrl_c_a_library_turns_into_another_error_still_stops_as_interrupted(capsys):
    """numba catches a KeyboardInterrupt that lands inside its compiler and raises a
    RuntimeError instead; the tool must still stop as interrupted (130), not with a traceback."""
    from hazard_sim.clierrors import run

    def body():
        try:
            signal.raise_signal(signal.SIGINT)
        except KeyboardInterrupt:
            raise RuntimeError("no compiled object yet") from None
        return 0

    outer = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        assert run(body) == 130
    finally:
        signal.signal(signal.SIGINT, outer)
    assert "interrupted" in capsys.readouterr().err


@pytest.mark.parametrize("tool", ["tune", "flood_speed"])
def test_tune_and_flood_speed_take_the_one_error_path(tmp_path, capsys, tool):
    """Both went around hazard_sim.clierrors.main: an --out that is a file was an OS error's
    traceback, a count of 0 was taken (tune: --trials 0 ran nothing), and SIGTERM had no
    status of its own."""
    import importlib
    main = importlib.import_module(f"segway_agent.cli.{tool}").main
    a_file = tmp_path / "a-file"
    a_file.write_text("x")
    short = ["--size", "16", "--floods", "A", "--iterations", "1", "--pairs", "1"]
    short += ["--trials", "1", "--workers", "1"] if tool == "tune" else [
        "--speeds", "0.5", "--methods", "a*"]
    assert main(short + ["--out", str(a_file)]) == 2
    _one_line_error(capsys, f"error: --out {a_file}: {a_file} is a file, not a folder")
    assert main(short + ["--iterations", "0", "--out", str(tmp_path / "o")]) == 2
    _one_line_error(capsys, "error: argument --iterations: must be >= 1, got 0")
    if tool == "flood_speed":
        assert main(short + ["--speeds", "-1", "--out", str(tmp_path / "o")]) == 2
        _one_line_error(capsys, "error: argument --speeds: expected a finite number in (0.0, 100.0]")
    assert main(["--help"]) == 0


def test_every_tool_main_takes_the_one_error_path():
    """Each segway_agent.cli tool's main runs through hazard_sim.clierrors.main (the demo
    parses ROS arguments first, the transfer tool is another branch's)."""
    import inspect
    import pkgutil

    import segway_agent.cli
    for m in pkgutil.iter_modules(segway_agent.cli.__path__):
        if m.name in ("options", "demo", "__init__"):
            continue
        mod = __import__(f"segway_agent.cli.{m.name}", fromlist=["main"])
        assert "cli_main(" in inspect.getsource(mod.main), m.name


def test_a_ctrl_c_lost_in_a_ctypes_callback_still_stops_the_tool(capsys):
    """A Ctrl-C whose KeyboardInterrupt is raised inside a ctypes callback (numba's compiler
    calls back into Python) cannot propagate; it used to be dropped, so a compile that went on
    succeeded and the tool ran to its end (exit 0, outputs written: a cold-cache `evaluate`
    did). It is raised again once the callback returns."""
    import ctypes
    import time
    from hazard_sim.clierrors import run

    callback = ctypes.CFUNCTYPE(None)(lambda: signal.raise_signal(signal.SIGINT))
    after = []

    def body():
        callback()  # the handler raises in the callback; ctypes can only report it
        for _ in range(1000):  # a second of work after it: the interrupt lands in it
            after.append(1)
            time.sleep(0.001)
        return 0

    outer = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        assert run(body) == 130
    finally:
        signal.signal(signal.SIGINT, outer)
    err = capsys.readouterr().err
    assert "interrupted" in err and "Traceback" not in err and "Exception ignored" not in err
    assert len(after) < 1000


def test_atomic_write_csv_writes_a_header_and_refuses_an_empty_list(tmp_path):
    from hazard_sim.fileio import atomic_write_csv
    out = atomic_write_csv(tmp_path / "sub" / "rows.csv", [{"a": 1, "b": "x,y"}, {"a": 2, "b": ""}])
    assert out.read_text() == 'a,b\n1,"x,y"\n2,\n'
    with pytest.raises(ValueError, match="no rows"):
        atomic_write_csv(tmp_path / "empty.csv", [])
    assert not (tmp_path / "empty.csv").exists()
