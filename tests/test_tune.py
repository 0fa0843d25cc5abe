"""tune: a real Optuna search on validation pairs, on both backends, resumable, and its
settings read back by the benchmark."""

import json
import os

import pytest

from segway_agent.cli.benchmark import main as bench
from segway_agent.cli.tune import main as tune

ARGS = ["--size", "16", "--floods", "B", "--trials", "4", "--iterations", "6", "--pairs", "2",
        "--space", "alpha", "gamma", "--workers", "2"]


def _needs(module):
    import importlib.util
    if importlib.util.find_spec(module) is None:
        if os.environ.get("HAZARD_REQUIRE_SWEEPS") == "1":
            pytest.fail(f"{module} is required here (requirements-sweeps.txt)")
        pytest.skip(f"{module} not installed (pip install -r requirements-sweeps.txt)")


def test_tune_finds_settings_on_validation_pairs_and_the_benchmark_uses_them(tmp_path, capsys):
    _needs("optuna")
    out = tmp_path / "t"
    assert tune(ARGS + ["--out", str(out)]) == 0
    trials = (out / "trials.jsonl").read_text().splitlines()
    assert len(trials) == 1 + 4
    best = json.loads((out / "best.json").read_text())
    g = best["groups"][0]
    assert (g["size"], g["density"]) == (16, "sparse") and 0.05 <= g["learner_config"]["alpha"] <= 1
    # the same command again: every trial is reused, the same best
    assert tune(ARGS + ["--out", str(out)]) == 0
    assert json.loads((out / "best.json").read_text()) == best
    # the benchmark trains with them (its task signature holds the tuned alpha)
    b = tmp_path / "b"
    assert bench(["--sizes", "16", "--densities", "sparse", "--floods", "B", "--methods", "double-q",
                  "--iterations", "6", "--pairs", "2", "--workers", "1", "--quiet",
                  "--settings", str(out / "best.json"), "--out", str(b)]) == 0
    [cell] = (b / "cells").glob("*.json")
    rows = json.loads(cell.read_text())
    assert rows["row"]["method"] == "double-q"
    capsys.readouterr()
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    assert bench(["--sizes", "16", "--methods", "random", "--settings", str(bad),
                  "--out", str(tmp_path / "c"), "--quiet"]) == 2
    assert "--settings" in capsys.readouterr().err


def test_tune_on_ray_gives_the_same_search(tmp_path):
    _needs("optuna")
    _needs("ray")
    assert tune(ARGS + ["--out", str(tmp_path / "p")]) == 0
    assert tune(ARGS + ["--backend", "ray", "--out", str(tmp_path / "r")]) == 0
    p = (tmp_path / "p" / "trials.jsonl").read_text()
    r = (tmp_path / "r" / "trials.jsonl").read_text()
    assert p == r  # batches are told in trial order: the search does not depend on the backend


def test_tune_searches_q_learnings_own_settings_when_asked(tmp_path, capsys):
    """``--learner q``: every trial trains Q-learning; the log and best.json say so, and a
    Double-Q search does not resume from that folder."""
    _needs("optuna")
    out = tmp_path / "q"
    assert tune(ARGS + ["--learner", "q", "--out", str(out)]) == 0
    header = json.loads((out / "trials.jsonl").read_text().splitlines()[0])
    assert header["train"]["learner"] == "q"
    best = json.loads((out / "best.json").read_text())
    assert best["groups"][0]["search"]["learner"] == "q"
    from segway_agent.settings import load_settings
    assert (16, "sparse") in load_settings(out / "best.json")  # a valid settings file
    capsys.readouterr()
    assert tune(ARGS + ["--out", str(out)]) == 2  # double_q (the default) into a q search
    assert "other settings" in capsys.readouterr().err
    assert tune(ARGS + ["--learner", "sarsa", "--out", str(tmp_path / "s")]) == 2
    assert "--learner" in capsys.readouterr().err
