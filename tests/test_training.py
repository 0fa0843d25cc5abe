import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from segway_agent.evaluation import evaluate, wilson
from segway_agent.policies import LearnedPolicy, make_policy
from segway_agent.qtable import load_learner
from segway_agent.cli.train import main as train_main
from segway_agent.qtable import observation_meta, read_meta
from segway_agent import kernel as kernel_mod, training
from segway_agent.training import TrainConfig, train
from hazard_sim.scenario import Scenario

SMALL = dict(scenario=Scenario(size=16, flood_type="A"), maps=(0, 1), iterations=30, epoch=10)


def test_training_is_deterministic_under_a_seed():
    a = train(TrainConfig(**SMALL, seed=4), progress=False)
    b = train(TrainConfig(**SMALL, seed=4), progress=False)
    c = train(TrainConfig(**SMALL, seed=5), progress=False)
    assert a.learner.tables == b.learner.tables and a.successes == b.successes
    assert a.learner.tables != c.learner.tables
    assert [r["epoch"] for r in a.curve] == [1, 2, 3]
    assert a.curve[-1]["episodes"] == 60


@pytest.mark.parametrize("flood", ["A", "E"])
def test_interrupted_run_resumes_exactly(tmp_path, flood):
    cfg = TrainConfig(**{**SMALL, "scenario": Scenario(size=16, flood_type=flood)}, seed=2)
    whole = train(cfg, tmp_path / "whole", checkpoint_every=5, progress=False)
    part = tmp_path / "part"
    train(cfg, part, checkpoint_every=5, progress=False, stop_after=13)  # "killed" at 13
    assert not (part / "qtable.npz").exists() and (part / "checkpoint.npz").exists()
    resumed = train(cfg, part, checkpoint_every=5, progress=False)
    assert resumed.learner.tables == whole.learner.tables
    assert resumed.successes == whole.successes
    final, meta = load_learner(part / "qtable.npz", expect_observation=observation_meta(cfg.sensors))
    assert final.tables == whole.learner.tables
    assert (part / "curve.csv").read_text() == (tmp_path / "whole" / "curve.csv").read_text()
    assert (part / "curve.png").stat().st_size > 1000


def saves(monkeypatch):
    """Record the file name and training iteration of every learner file train() writes."""
    out = []
    real = training.save_learner

    def spy(learner, path, obs, meta, **kw):
        out.append((os.path.basename(path), meta.get("iteration")))
        return real(learner, path, obs, meta, **kw)

    monkeypatch.setattr(training, "save_learner", spy)
    return out


def test_default_checkpoints_by_the_clock_not_by_count(tmp_path, monkeypatch):
    """A run shorter than the clock interval writes its checkpoint once, at the end (it used to
    write one every 50 iterations: most of a 128x128 run's time went into compressing them)."""
    written = saves(monkeypatch)
    cfg = TrainConfig(**{**SMALL, "iterations": 120})
    train(cfg, tmp_path / "a", progress=False)
    assert written == [("checkpoint.npz", 120), ("qtable.npz", None)]
    import zipfile
    with zipfile.ZipFile(tmp_path / "a" / "checkpoint.npz") as z:  # stored: fast to write
        assert {i.compress_type for i in z.infolist()} == {zipfile.ZIP_STORED}
    with zipfile.ZipFile(tmp_path / "a" / "qtable.npz") as z:      # the artifact: deflated
        assert {i.compress_type for i in z.infolist()} == {zipfile.ZIP_DEFLATED}
    written.clear()
    train(cfg, tmp_path / "b", progress=False, checkpoint_every=50)  # by count, when asked
    assert [it for _, it in written] == [50, 100, 120, None]


def test_clock_checkpoints_fall_by_wall_time_and_change_nothing(tmp_path, monkeypatch):
    cfg = TrainConfig(**{**SMALL, "iterations": 40, "epoch": 10}, seed=3)
    whole = train(cfg, tmp_path / "whole", progress=False, checkpoint_seconds=None)
    clock = iter(np.arange(0.0, 1e6, 10.0))  # every reading of the clock: 10 s later
    monkeypatch.setattr(training, "_clock", lambda: float(next(clock)))
    written = saves(monkeypatch)
    timed = train(cfg, tmp_path / "timed", progress=False, checkpoint_seconds=25.0, kernel=False)
    monkeypatch.undo()
    mid = [it for name, it in written if name == "checkpoint.npz"][:-1]
    # Python path: one iteration per chunk, one clock reading per chunk plus one per checkpoint
    assert mid == list(range(3, 40, 3))
    assert timed.learner.tables == whole.learner.tables and timed.successes == whole.successes


def _interrupt_at(monkeypatch, calls: int, signum=signal.SIGINT, on_kernel=True):
    """Send ``signum`` to this process from inside the ``calls``-th chunk of episodes."""
    count = {"n": 0}
    if on_kernel:
        real = kernel_mod.TrainSession._run

        def run(self, *a):
            count["n"] += 1
            if count["n"] == calls:
                os.kill(os.getpid(), signum)  # held until the chunk is done
            return real(self, *a)

        monkeypatch.setattr(kernel_mod.TrainSession, "_run", run)
    else:
        real_ep = training.run_training_episode

        def episode(world, learner, *a):
            count["n"] += 1
            if count["n"] == calls:
                os.kill(os.getpid(), signum)
            return real_ep(world, learner, *a)

        monkeypatch.setattr(training, "run_training_episode", episode)


@pytest.mark.parametrize("on_kernel", [True, False])
@pytest.mark.parametrize("flood", ["A", "E"])
def test_ctrl_c_finishes_the_chunk_checkpoints_and_resumes_exactly(tmp_path, monkeypatch, flood,
                                                                   on_kernel):
    if on_kernel and kernel_mod.numba is None:
        pytest.skip("numba is not installed")
    cfg = TrainConfig(**{**SMALL, "scenario": Scenario(size=16, flood_type=flood),
                         "iterations": 60, "epoch": 10}, seed=7)
    whole = train(cfg, tmp_path / "whole", progress=False, kernel=on_kernel)
    part = tmp_path / "part"
    # Python's own Ctrl-C handler, as in a terminal (a shell's background job inherits SIGINT
    # ignored, and rclpy installs its own)
    outer = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        _interrupt_at(monkeypatch, 2 if on_kernel else 5, on_kernel=on_kernel)
        with pytest.raises(KeyboardInterrupt):
            train(cfg, part, progress=False, kernel=on_kernel)
        monkeypatch.undo()
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
    finally:
        signal.signal(signal.SIGINT, outer)
    meta = read_meta(part / "checkpoint.npz")["training"]
    # the kernel's 2nd chunk (iterations 10-20) or the Python path's 3rd iteration finished
    assert int(meta["iteration"]) == (20 if on_kernel else 3)
    assert not (part / "qtable.npz").exists()
    resumed = train(cfg, part, progress=False, kernel=on_kernel)
    assert resumed.learner.tables == whole.learner.tables
    assert resumed.successes == whole.successes
    assert (part / "qtable.npz").read_bytes() == (tmp_path / "whole" / "qtable.npz").read_bytes()


def test_sigterm_in_a_cli_checkpoints_and_exits_143(tmp_path, monkeypatch):
    from hazard_sim.clierrors import Terminated, sigterm_as_interrupt
    cfg = TrainConfig(**{**SMALL, "iterations": 20}, seed=1)
    _interrupt_at(monkeypatch, 7, signal.SIGTERM, on_kernel=False)
    with sigterm_as_interrupt(), pytest.raises(Terminated):
        train(cfg, tmp_path, progress=False, kernel=False)
    assert int(read_meta(tmp_path / "checkpoint.npz")["training"]["iteration"]) == 4


def test_train_cli_killed_keeps_a_checkpoint_equal_to_a_run_stopped_there(tmp_path):
    """The real thing: ``train`` in its own process, SIGTERM while it runs; exit 143, and its
    checkpoint holds exactly what a run stopped at the same iteration holds."""
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "segway_agent.cli.train", "--size", "16", "--flood-type", "E",
           "--maps", "0", "1", "--iterations", "1000000", "--out", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not (out / "config.json").exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(2.0)  # into the loop (not a timing assertion: any iteration will do)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143, err
    done = int(read_meta(out / "checkpoint.npz")["training"]["iteration"])
    assert f"holds iteration {done} of 1000000" in err
    assert done > 0
    cfg = TrainConfig.from_dict(json.loads((out / "config.json").read_text()))
    ref = tmp_path / "ref"
    train(cfg, ref, progress=False, stop_after=done)
    a, meta_a = load_learner(out / "checkpoint.npz")
    b, meta_b = load_learner(ref / "checkpoint.npz")
    assert a.tables == b.tables and meta_a["training"] == meta_b["training"]


def test_resume_refuses_a_different_configuration(tmp_path):
    train(TrainConfig(**SMALL), tmp_path, progress=False, stop_after=2)
    with pytest.raises(ValueError, match="different configuration"):
        train(TrainConfig(**{**SMALL, "iterations": 31}), tmp_path, progress=False)


def test_bad_training_config():
    with pytest.raises(ValueError, match="maps must be benchmark map indices"):
        TrainConfig(maps=(10,))
    with pytest.raises(ValueError, match="learner must be one of"):
        TrainConfig(learner="sarsa")
    with pytest.raises(ValueError, match=r"iteration: Extra inputs are not permitted"):
        TrainConfig.from_dict({"iteration": 3})


def test_learning_beats_random_and_evaluation_is_shared():
    sc = Scenario(size=16, flood_type="D")
    res = train(TrainConfig(scenario=sc, maps=(0, 1, 2), iterations=150, epoch=50, seed=1),
                progress=False)
    learned = evaluate(lambda: LearnedPolicy(res.learner), sc, maps=(0, 1, 2), pairs=30)
    rnd = evaluate(lambda: make_policy("random"), sc, maps=(0, 1, 2), pairs=30)
    astar = evaluate(lambda: make_policy("a*"), sc, maps=(0, 1, 2), pairs=30)
    assert learned.episodes == rnd.episodes == astar.episodes == 90
    assert astar.rate == 1.0
    assert learned.rate > rnd.rate + 0.3
    assert res.curve[-1]["success_rate"] > res.curve[0]["success_rate"]


def test_wilson_interval():
    lo, hi = wilson(50, 100)
    assert lo == pytest.approx(0.404, abs=1e-3) and hi == pytest.approx(0.596, abs=1e-3)
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == 1.0


def test_train_cli(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["--size", "16", "--flood-type", "B", "--maps", "0", "--iterations", "20", "--epoch", "10",
            "--out", str(out), "--quiet", "--eval-pairs", "5"]
    assert train_main(argv) == 0
    text = capsys.readouterr().out
    assert "greedy policy on 5 standard pairs" in text
    report = json.loads((out / "evaluation.json").read_text())
    assert report["greedy"]["episodes"] == 5 and report["memory32"]["episodes"] == 5
    # the command compresses its archives while it evaluates: the same bytes as train() writes
    cfg = TrainConfig.from_dict(json.loads((out / "config.json").read_text()))
    ref = train(cfg, tmp_path / "ref", progress=False)
    for name in ("qtable.npz", "checkpoint.npz", "curve.csv", "summary.json"):
        assert (out / name).read_bytes() == (tmp_path / "ref" / name).read_bytes(), name
    assert ref.writes == []
    assert train_main(argv + ["--no-resume"]) == 2
    assert "already holds a run" in capsys.readouterr().err
    assert train_main(["--size", "16", "--out", str(tmp_path / "x"), "--alpha", "3", "--quiet"]) == 2
    assert "argument --alpha: must be in (0, 1]" in capsys.readouterr().err
    assert train_main(argv[:-2] + ["--checkpoint-seconds", "-1"]) == 2
    assert "--checkpoint-seconds: expected a finite number >= 0.0, got '-1'" in capsys.readouterr().err


def test_benchmark_resumes_only_matching_tasks(tmp_path, capsys):
    from segway_agent.cli.benchmark import main as bench
    argv = ["--sizes", "16", "--densities", "sparse", "--floods", "B", "--methods", "double-q", "random",
            "--iterations", "10", "--pairs", "3", "--workers", "1", "--out", str(tmp_path), "--quiet"]
    assert bench(argv) == 0
    assert "2 tasks (0 already done)" in capsys.readouterr().out
    assert bench(argv) == 0
    assert "2 tasks (2 already done)" in capsys.readouterr().out
    changed = [a if a != "10" else "12" for a in argv]  # other iterations: the learner reruns
    assert bench(changed) == 0
    out = capsys.readouterr().out
    assert "2 tasks (1 already done)" in out
    rows = (tmp_path / "results.csv").read_text().splitlines()
    # double-q, double-q+mem (the deployed policy's memory, on by default) and random
    assert rows[0].startswith("size,density,flood,method,success_rate") and len(rows) == 4
    main_table = (tmp_path / "results.md").read_text().split("Training-time")[0]
    assert main_table.count("| 16 | sparse | B |") == 1


def test_benchmark_seeds_split_and_memory(tmp_path, capsys):
    """Several training seeds give one row per seed in results_by_seed.csv and the mean with a
    95 % interval across seeds in results.csv; baselines run once per cell."""
    import csv

    from segway_agent.cli.benchmark import main as bench
    argv = ["--sizes", "16", "--densities", "sparse", "--floods", "B", "--methods", "double-q",
            "random", "--iterations", "60", "--pairs", "5", "--workers", "1", "--seeds", "0", "1",
            "2", "--split", "validation", "--memory", "8", "--out", str(tmp_path), "--quiet"]
    assert bench(argv) == 0
    assert "4 tasks (0 already done)" in capsys.readouterr().out
    rows = {r["method"]: r for r in csv.DictReader(open(tmp_path / "results.csv"))}
    assert set(rows) == {"double-q", "double-q+mem", "random"}
    dq = rows["double-q"]
    assert dq["seeds"] == "3" and dq["split"] == "validation"
    rates = [float(v) for v in dq["per_seed"].split()]
    assert float(dq["success_rate"]) == pytest.approx(sum(rates) / 3, abs=1e-3)
    assert float(dq["ci95_low"]) <= float(dq["success_rate"]) <= float(dq["ci95_high"])
    by_seed = list(csv.DictReader(open(tmp_path / "results_by_seed.csv")))
    assert sorted((r["method"], r["seed"]) for r in by_seed if r["method"] == "double-q") == [
        ("double-q", "0"), ("double-q", "1"), ("double-q", "2")]
    assert (tmp_path / "convergence_16.png").exists()
    md = (tmp_path / "results.md").read_text()
    assert "validation pairs" in md and "3 training seed(s) 0, 1, 2" in md


def test_evaluate_cli(tmp_path, capsys):
    from pathlib import Path

    import segway_agent
    from segway_agent.cli.evaluate import main as evaluate_main
    table = Path(segway_agent.__file__).parent / "data" / "default_qtable.npz"
    out = tmp_path / "ev.json"
    assert evaluate_main(["--qtable", str(table), "--maps", "0", "--pairs", "5", "--json", str(out),
                          "--gif", str(tmp_path / "ep.gif")]) == 0
    text = capsys.readouterr().out
    assert "double_q from" in text and "over 5 episodes" in text and (tmp_path / "ep.gif").exists()
    assert json.loads(out.read_text())["episodes"] == 5
    assert evaluate_main(["--policy", "astar", "--maps", "0", "--pairs", "3", "--flood-type", "D"]) == 0
    assert "success 100.0%" in capsys.readouterr().out
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"nope")
    assert evaluate_main(["--qtable", str(bad)]) == 2
    assert "not a Q-table file" in capsys.readouterr().err
