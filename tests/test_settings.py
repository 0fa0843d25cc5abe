"""Per-cell searched settings: the tools' defaults, yielding to options given explicitly."""

import json

import pytest

from hazard_sim.clierrors import explicit_options
from hazard_sim.scenario import Scenario
from segway_agent.cli.benchmark import build_parser as bench_parser
from segway_agent.cli.train import main as train_main
from segway_agent.settings import (DEFAULT_SETTINGS, apply_settings, load_settings, merge_files,
                                   NONE)
from segway_agent.training import TrainConfig


def test_the_shipped_file_has_every_benchmark_group():
    groups = load_settings(DEFAULT_SETTINGS)
    assert set(groups) == {(s, d) for s in (32, 64, 128) for d in ("sparse", "dense")}
    assert load_settings(NONE) == {}


def test_a_group_applies_unless_the_option_is_given():
    groups = load_settings(DEFAULT_SETTINGS)
    g = groups[(64, "sparse")]
    cfg = TrainConfig(scenario=Scenario(size=64))
    tuned = apply_settings(cfg, groups)
    assert tuned.learner_config == g["learner_config"]
    assert tuned.scenario.reward_progress == g["rewards"]["reward_progress"]
    mine = apply_settings(cfg, groups, explicit={"alpha", "eps_decay", "reward_progress"})
    assert mine.learner_config.alpha == cfg.learner_config.alpha
    assert mine.learner_config.epsilon.decay == cfg.learner_config.epsilon.decay
    assert mine.learner_config.gamma == g["learner_config"].gamma
    assert mine.scenario.reward_progress == cfg.scenario.reward_progress
    assert apply_settings(TrainConfig(scenario=Scenario(size=16)), groups) == \
        TrainConfig(scenario=Scenario(size=16))


def test_explicit_options_are_what_argv_names():
    ap = bench_parser()
    assert explicit_options(ap, ["--alpha", "0.3", "--eps-decay=0.99", "--sizes", "32"]) == \
        {"alpha", "eps_decay", "sizes"}
    assert explicit_options(ap, []) == set()
    assert ap.parse_args([]).alpha == 0.2  # the parser's defaults are left as they were


def test_train_uses_the_group_and_the_user_wins(tmp_path):
    common = ["--size", "32", "--density", "dense", "--maps", "0", "--iterations", "2",
              "--eval-pairs", "1", "--quiet"]
    assert train_main(common + ["--out", str(tmp_path / "a")]) == 0
    assert train_main(common + ["--out", str(tmp_path / "b"), "--gamma", "0.9"]) == 0
    assert train_main(common + ["--out", str(tmp_path / "c"), "--settings", "none"]) == 0
    g = load_settings(DEFAULT_SETTINGS)[(32, "dense")]["learner_config"]
    lc = {k: json.loads((tmp_path / k / "config.json").read_text())["learner_config"]
          for k in "abc"}
    assert lc["a"]["alpha"] == g.alpha and lc["a"]["gamma"] == g.gamma
    assert lc["b"]["alpha"] == g.alpha and lc["b"]["gamma"] == 0.9
    assert lc["c"]["alpha"] == 0.2


def test_bad_settings_files_are_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "hazard-relocation-settings", "groups": [{"size": 32}]}')
    assert train_main(["--out", str(tmp_path / "x"), "--settings", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "--settings" in err and "bad.json" in err and "Traceback" not in err
    assert train_main(["--out", str(tmp_path / "y"), "--settings", str(tmp_path / "no")]) == 2
    assert "no such settings file" in capsys.readouterr().err  # the one bounded reader


def test_merge_keeps_one_group_per_cell(tmp_path):
    doc = merge_files([DEFAULT_SETTINGS, DEFAULT_SETTINGS])
    assert len(doc["groups"]) == len(load_settings(DEFAULT_SETTINGS))
    out = tmp_path / "m.json"
    out.write_text(json.dumps(doc))
    assert load_settings(out) == load_settings(DEFAULT_SETTINGS)
    with pytest.raises(ValueError, match="m2.json"):
        (tmp_path / "m2.json").write_text("{}")
        merge_files([tmp_path / "m2.json"])
