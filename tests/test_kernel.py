"""The compiled episode kernel against the Python reference: same seeds, same everything.

Each comparison trains with ``kernel=False`` (the readable learner and world) and
``kernel=True`` on a few hundred episodes and compares the Q-tables entry by entry, the
successes, the curves, the counters, the RNG state, the greedy and memory evaluations and the
saved files byte for byte.
"""

from __future__ import annotations

import json
import os
import random
from dataclasses import replace

import numpy as np
import pytest

from hazard_sim.scenario import Scenario
from segway_agent import kernel
from segway_agent.evaluation import evaluate
from segway_agent.learners import DoubleQLearner, EpsilonSchedule, LearnerConfig
from segway_agent.policies import LearnedPolicy
from segway_agent.training import DEFAULT_LEARNER, TrainConfig, train, use_kernel

pytestmark = pytest.mark.skipif(kernel.numba is None, reason="numba is not installed")


def _run(cfg: TrainConfig, on: bool, out=None, **kw):
    res = train(cfg, out, progress=False, kernel=on, **kw)
    lr = res.learner
    evals = [evaluate(lambda: LearnedPolicy(lr, memory=m), cfg.scenario, maps=cfg.maps, pairs=20,
                      kernel=on).to_dict() for m in (0, 8)]
    return {"successes": res.successes, "curve": res.curve, "tables": lr.tables,
            "state": lr.get_state(), "stats": lr.stats(), "evals": evals}


def _assert_same(cfg: TrainConfig, tmp_path=None, **kw):
    outs = [None, None] if tmp_path is None else [tmp_path / "py", tmp_path / "kernel"]
    a = _run(cfg, False, outs[0], **kw)
    b = _run(cfg, True, outs[1], **kw)
    for k in a:  # (evals as json: a NaN mean over no successes equals itself)
        same = json.dumps(a[k]) == json.dumps(b[k]) if k == "evals" else a[k] == b[k]
        assert same, f"{k} differs between the Python reference and the kernel"
    assert sum(len(t) for t in a["tables"]) > 0
    if tmp_path is not None:
        for name in ("qtable.npz", "checkpoint.npz", "curve.csv"):
            assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes(), name


def test_mt19937_is_cpythons_random():
    rng = random.Random(12345)
    rng.random()  # start mid-block
    mt = kernel.mt_state(rng)
    want = [rng.random() for _ in range(2000)]  # crosses several 624-word refills
    got = [kernel._rand(mt) for _ in range(2000)]
    assert got == want
    back = random.Random()
    kernel.set_mt_state(back, mt)
    assert back.getstate() == rng.getstate()


LEARNERS = ("double_q", "q")
FLOODS = ("A", "B", "C", "D", "E")


def _flood_case(flood: str, learner: str) -> TrainConfig:
    # 300 training episodes (30 iterations x 10 maps) and 2 x 200 evaluation episodes
    return TrainConfig(scenario=Scenario(size=32, flood_type=flood), iterations=30, epoch=10,
                       learner=learner, seed=3)


@pytest.mark.parametrize("learner", LEARNERS)
@pytest.mark.parametrize("flood", FLOODS)
def test_kernel_equals_python_per_flood_type_and_learner(flood, learner):
    _assert_same(_flood_case(flood, learner))


VARIANTS = {
    "plain tabular, station, alternate": dict(
        scenario=dict(station=True), learner=dict(backoff="none", update_rule="alternate")),
    "layout+near, failure penalty": dict(
        scenario=dict(reward_failure=-1.0, reward_progress=0.0),
        learner=dict(backoff="layout+near")),
    "layout, potential shaping": dict(
        scenario=dict(reward_potential=0.05, reward_potential_gamma=0.9, reward_progress=0.0),
        learner=dict(backoff="layout", gamma=0.9)),
    "bounded, rewards in [0, 1]": dict(
        scenario=dict(reward_progress=0.0, reward_step=0.01), learner=dict(bounded=True)),
    "odd window, 3x3 station, E with onset": dict(
        scenario=dict(window=5, regions=3, station=True, flood_type="E", flood_onset=4,
                      ping_rate=0.2)),
    "E geodesic (a field per episode)": dict(
        scenario=dict(flood_type="E", spread="geodesic", station=True)),
    "D from the top, geodesic": dict(scenario=dict(flood_type="D", flood_edge="top",
                                                   spread="geodesic", flood_speed=0.75)),
    "route+near (the transfer key), flood E": dict(
        scenario=dict(flood_type="E", ping_rate=0.2), learner=dict(backoff="route+near")),
    "plan+near (the local-plan key), dense maps, flood D": dict(
        scenario=dict(flood_type="D", density="dense"), learner=dict(backoff="plan+near")),
    "plan, window 5": dict(scenario=dict(window=5), learner=dict(backoff="plan")),
    "plan+heading, flood A": dict(learner=dict(backoff="plan+heading")),
    "home+near (the map prior), dense maps, flood E": dict(
        scenario=dict(home=True, density="dense", flood_type="E", ping_rate=0.2),
        learner=dict(backoff="home+near")),
    "home+compass with the station, window 5, no shaping, flood D": dict(
        scenario=dict(home=True, station=True, window=5, flood_type="D", reward_progress=0.0),
        learner=dict(backoff="home+compass")),
    "home, exact key too, flood C": dict(scenario=dict(home=True, flood_type="C"),
                                         learner=dict(backoff="home")),
    "home+compass with recall (the memory of water), dense maps, flood A": dict(
        scenario=dict(home=True, recall=True, density="dense"),
        learner=dict(backoff="home+compass")),
    "home+compass with recall, progress on the prior's distances, dense, flood A": dict(
        scenario=dict(home=True, recall=True, density="dense", reward_progress=0.0,
                      reward_progress_prior=0.1), learner=dict(backoff="home+compass")),
    "progress on the prior's distances without the prior (the static ones), flood D": dict(
        scenario=dict(flood_type="D", reward_progress=0.01, reward_progress_prior=0.05)),
    "home+near with recall, flood E": dict(
        scenario=dict(home=True, recall=True, flood_type="E", ping_rate=0.3),
        learner=dict(backoff="home+near")),
    "home+compass with recall and a margin round the water seen, progress on the prior, E":
        dict(scenario=dict(home=True, recall=True, recall_margin=3, recall_margin_cost=3,
                           density="dense", flood_type="E", ping_rate=0.3, reward_progress=0.0,
                           reward_progress_prior=0.1), learner=dict(backoff="home+compass")),
    "the prior's straight tie-break with recall and a margin, dense, flood D": dict(
        scenario=dict(home=True, recall=True, recall_margin=4, recall_margin_cost=6,
                      home_straight=True, density="dense", flood_type="D"),
        learner=dict(backoff="home+compass")),
    "the prior's straight tie-break without recall, flood E": dict(
        scenario=dict(home=True, home_straight=True, flood_type="E", ping_rate=0.3),
        learner=dict(backoff="home+near")),
    "recall with a margin, flood A": dict(
        scenario=dict(home=True, recall=True, recall_margin=1, recall_margin_cost=10),
        learner=dict(backoff="home+compass")),
    "route, sonar range 3, odd window": dict(
        scenario=dict(window=7, sonar_range=3), learner=dict(backoff="route")),
    "q_init, fast decay, blocked penalty": dict(
        scenario=dict(reward_blocked=-0.05), learner=dict(q_init=0.1, epsilon=EpsilonSchedule(
            start=0.5, decay=0.9, floor=0.01))),
    "short episodes: timeouts, their reward, another success reward, alpha": dict(
        scenario=dict(max_steps=20, reward_timeout=-0.25, reward_success=0.5),
        learner=dict(alpha=0.5)),
    "dense, short sonar, bounded E pings, short forecast": dict(
        scenario=dict(density="dense", sonar_range=3, flood_type="E", max_radius=3.0,
                      ping_rate=0.3, station=True, forecast=3)),
}


def _variant_cases(name: str) -> list[TrainConfig]:
    v = VARIANTS[name]
    sc = Scenario(size=16, **{"flood_type": "A", **v.get("scenario", {})})
    lc = replace(DEFAULT_LEARNER, **v.get("learner", {}))
    return [TrainConfig(scenario=sc, maps=(0, 1, 2), iterations=40, epoch=10, learner=learner,
                        learner_config=lc, seed=1) for learner in LEARNERS]


@pytest.mark.parametrize("name", list(VARIANTS))
def test_kernel_equals_python_on_variants(name):
    for cfg in _variant_cases(name):
        _assert_same(cfg)


def test_the_variants_end_in_every_outcome():
    """The step-limit variant does reach its limit (so reward_timeout is compared)."""
    cfg = _variant_cases("short episodes: timeouts, their reward, another success reward, "
                         "alpha")[0]
    ev = evaluate(lambda: LearnedPolicy(train(cfg, progress=False, kernel=True).learner),
                  cfg.scenario, maps=cfg.maps, pairs=20, kernel=True).to_dict()
    assert ev["outcomes"]["timed_out"] > 0, ev["outcomes"]


def test_kernel_equals_python_on_map_files_with_edge_bands(tmp_path):
    """Map files (MovingAI, no safe zone: bands from safe_edge / start_edge) train and
    evaluate identically on both paths."""
    from hazard_sim.generator import generate_map
    from hazard_sim.mapformats import to_movingai
    from segway_agent.training import map_cases
    files = []
    for s in (5, 6):
        p = tmp_path / f"m{s}.map"
        p.write_text(to_movingai(generate_map(24, 24, "sparse", s)))
        files.append(str(p))
    for learner in LEARNERS:
        cfg = TrainConfig(scenario=Scenario(flood_type="C", safe_edge="north", start_edge="south"),
                          map_files=tuple(files), iterations=30, epoch=10, learner=learner, seed=2)
        runs = []
        for on in (False, True):
            res = train(cfg, None, progress=False, kernel=on)
            ev = evaluate(lambda: LearnedPolicy(res.learner, memory=8), cfg.scenario,
                          maps=map_cases(cfg), pairs=20, kernel=on).to_dict()
            runs.append((res.successes, res.curve, res.learner.tables, json.dumps(ev)))
        assert runs[0] == runs[1]
        assert sum(len(t) for t in runs[0][2]) > 0


# --- every setting: a parity case, or the reason there is none -------------------------------
# Scenario settings and learner fields (``epsilon.<field>``) that no parity case moves, and why.
NO_PARITY = {
    "map_index": "training and evaluation play the benchmark maps TrainConfig.maps; map_index "
                 "picks a single world's map (nodes, tools), which the kernel does not play",
    "map_file": "as map_index: a single world's map; TrainConfig.map_files is the training "
                "map set (test_kernel_equals_python_on_map_files_with_edge_bands)",
    "safe_edge": "map building (edge bands of a map file), before any world: "
                 "test_kernel_equals_python_on_map_files_with_edge_bands plays such maps",
    "start_edge": "as safe_edge",
    "alpha_visits": "outside the kernel's gate (LEARNER_SETTINGS: 0 only): the reference runs it",
    "epsilon.decay_every": "outside the kernel's gate (episode only): the reference runs it",
}


def _parity_cases() -> list[TrainConfig]:
    """Every configuration a parity test above compares the kernel and the reference on."""
    cases = [_flood_case(f, lr) for f in FLOODS for lr in LEARNERS]
    return cases + [c for name in VARIANTS for c in _variant_cases(name)]


def test_every_setting_has_a_parity_case_or_a_stated_exclusion():
    """MiniGrid's "every registered id", applied to settings: each scenario setting and each
    learner field takes two or more values over the parity cases, or NO_PARITY says why not.
    A new setting fails here until it has one."""
    from hazard_sim.scenario import SETTINGS

    values: dict[str, set] = {}
    for cfg in _parity_cases():
        # every field (to_dict leaves the later settings out at their defaults)
        seen = {**kernel.settings_of(cfg.scenario), **kernel.settings_of(cfg.learner_config),
                "learner": cfg.learner}
        for k, v in seen.items():
            values.setdefault(k, set()).add(repr(v))
    declared = [*SETTINGS, *kernel.settings_of(LearnerConfig()), "learner"]
    missing = [n for n in declared if len(values.get(n, ())) < 2 and n not in NO_PARITY]
    assert missing == [], f"no parity case moves {missing}: add one above or say why in NO_PARITY"
    assert set(NO_PARITY) <= set(declared), "NO_PARITY names a setting that does not exist"
    moved = [n for n in NO_PARITY if len(values.get(n, ())) >= 2]
    assert moved == [], f"{moved} have parity cases now: drop them from NO_PARITY"


def test_the_gate_lists_every_engine_and_learner_setting():
    """The gate is a whitelist over exactly the configs' fields: a field added to FloodConfig,
    SensorConfig, Rewards or LearnerConfig turns the kernel off until it is listed here."""
    from hazard_sim import FloodConfig, HazardWorld, benchmark_map

    world = HazardWorld(benchmark_map(16, "sparse", 0).map, FloodConfig("A"))
    assert set(kernel.world_settings(world)) == set(kernel.WORLD_SETTINGS)
    assert set(kernel.settings_of(LearnerConfig())) == set(kernel.LEARNER_SETTINGS)
    lr = DoubleQLearner(8, replace(DEFAULT_LEARNER, backoff="none"))
    assert kernel.applies(lr, [world])
    # the learner restrictions NO_PARITY names: outside them, the reference runs
    for name, cfg in {"alpha_visits": LearnerConfig(alpha_visits=0.8),
                      "epsilon.decay_every": LearnerConfig(
                          epsilon=EpsilonSchedule(decay_every="step"))}.items():
        assert name in NO_PARITY and not kernel.applies(DoubleQLearner(8, cfg), [world])


def test_a_setting_outside_the_gate_runs_the_reference(monkeypatch):
    """A world setting the gate does not list turns the kernel off (the old gate read the
    learner alone, so a new scenario or reward field was silently ignored)."""
    cfg = TrainConfig(scenario=Scenario(size=16, reward_timeout=-0.5, max_steps=20),
                      maps=(0, 1), iterations=10, seed=4)
    gate = dict(kernel.WORLD_SETTINGS)
    del gate["rewards.timeout"]
    monkeypatch.setattr(kernel, "WORLD_SETTINGS", gate)
    lr = DoubleQLearner(8, replace(DEFAULT_LEARNER, backoff="none"))
    from segway_agent.training import make_worlds
    worlds = [w for _, w in make_worlds(cfg)]
    assert not kernel.applies(lr, worlds) and not use_kernel(lr, None, worlds)
    with pytest.raises(ValueError, match="kernel"):
        train(cfg, progress=False, kernel=True)
    res = train(cfg, progress=False)  # kernel=None: the gate sends it to the reference
    assert getattr(res.learner, "_kernel_tables", None) is None  # no kernel copy was made
    assert len(res.successes) == 20


def test_kernel_files_and_resume_match_python(tmp_path):
    cfg = TrainConfig(scenario=Scenario(size=32, flood_type="E", station=True), iterations=20,
                      epoch=5, seed=2)
    _assert_same(cfg, tmp_path, checkpoint_every=5)
    # interrupted on the kernel, resumed on the kernel: the same files as never stopped
    part = tmp_path / "part"
    train(cfg, part, checkpoint_every=5, progress=False, kernel=True, stop_after=7)
    train(cfg, part, checkpoint_every=5, progress=False, kernel=True)
    assert (part / "qtable.npz").read_bytes() == (tmp_path / "py" / "qtable.npz").read_bytes()


def test_tables_grow_and_convert_both_ways():
    cfg = TrainConfig(scenario=Scenario(size=32), iterations=20, seed=0)
    res = train(cfg, progress=False, kernel=True)
    lr = res.learner
    kt = kernel.KernelTables.from_learner(lr, kernel.key_width(cfg.sensors))
    assert kt.n == sum(len(set(lr.tables[2 * lv]) | set(lr.tables[2 * lv + 1]))
                       for lv in range(lr.n_levels))
    assert kt.capacity >= kt.n and kt.index.size == 2 * kt.capacity
    copy = DoubleQLearner(8, lr.config, abstraction=lr.abstraction)
    kt.to_learner(copy)
    assert copy.tables == lr.tables
    kt.reserve(4 * kt.capacity)  # a regrowth keeps every entry findable
    again = DoubleQLearner(8, lr.config, abstraction=lr.abstraction)
    kt.to_learner(again)
    assert again.tables == lr.tables


def test_the_switch(monkeypatch):
    lr = DoubleQLearner(8, replace(DEFAULT_LEARNER, backoff="none"))
    assert use_kernel(lr, None) and use_kernel(lr, True) and not use_kernel(lr, False)
    monkeypatch.setenv("HAZARD_KERNEL", "0")
    assert not use_kernel(lr, None) and use_kernel(lr, True)
    monkeypatch.delenv("HAZARD_KERNEL")
    visits = DoubleQLearner(8, LearnerConfig(alpha_visits=0.8))
    assert not use_kernel(visits, None)  # not a configuration the kernel runs: Python
    with pytest.raises(ValueError, match="kernel"):
        use_kernel(visits, True)


def test_no_kernel_option_gives_the_same_run(tmp_path, capsys):
    from segway_agent.cli.train import main as train_main
    common = ["--size", "16", "--maps", "0", "1", "--iterations", "10", "--eval-pairs", "5",
              "--quiet"]
    assert train_main(common + ["--out", str(tmp_path / "a")]) == 0
    assert train_main(common + ["--out", str(tmp_path / "b"), "--no-kernel"]) == 0
    assert (tmp_path / "a" / "qtable.npz").read_bytes() == \
        (tmp_path / "b" / "qtable.npz").read_bytes()
    assert (tmp_path / "a" / "evaluation.json").read_text() == \
        (tmp_path / "b" / "evaluation.json").read_text()


def test_warm_up_reports_the_compile_or_the_cache():
    w = kernel.warm_up()
    assert w["seconds"] >= 0 and w["cached"] in (True, False, None)
    assert np.isfinite(w["seconds"])


@pytest.mark.parametrize("flood", ["A", "E"])
def test_python_drawn_pairs_and_pings_give_the_same_run(flood, monkeypatch):
    """Where numba's NumPy draws could differ, Python draws them; both give one run."""
    assert kernel.draws_match()  # the kernel draws them itself here
    cfg = TrainConfig(scenario=Scenario(size=16, flood_type=flood, station=True), maps=(0, 1),
                      iterations=20, seed=5)
    a = train(cfg, progress=False, kernel=True)
    monkeypatch.setattr(kernel, "_DRAWS_MATCH", False)
    b = train(cfg, progress=False, kernel=True)
    assert a.successes == b.successes and a.learner.tables == b.learner.tables
    assert a.learner.rng.getstate() == b.learner.rng.getstate()


def test_the_kernel_reads_no_private_world_attribute():
    """The kernel reads a world through HazardWorld.view() / flood_field / flood_draws and the
    configs, never a private attribute of HazardWorld or ObservationStation."""
    import inspect
    import re
    src = inspect.getsource(kernel)
    assert re.findall(r"\b(?:wd|w0|world|station|stn|v0|v)\._\w+", src) == []
    assert "view()" in src


@pytest.mark.parametrize("backoff", [b for b in kernel._LEVEL_KINDS if b != "none"])
def test_every_back_off_key_is_the_same_in_python_and_on_the_kernel(backoff):
    """The back-off keys are hazard_sim.core.level_key on both sides; what each side computes
    for it (the water directions from bytes, or from the wet rows and columns the kernel's key
    writer noted) must agree, on random windows of every side the settings allow."""
    from hazard_sim.sensors import SensorConfig, key_abstraction
    rng = np.random.default_rng(7)
    for n in range(1, 10):
        cfg = SensorConfig(window=n, home=backoff.startswith("home"))
        levels = key_abstraction(backoff, cfg)
        kinds = kernel.level_kinds(backoff)
        for _ in range(200):
            win = rng.choice(np.array([0, 0, 0, 1, 2], np.uint8), n * n)
            win[(n // 2) * n + n // 2] = 0
            key = win.tobytes() + bytes(rng.integers(1, 12, 4).tolist())
            if cfg.home:
                key += bytes((int(rng.integers(9)), int(rng.integers(16))))
            rows = cols = 0
            for r in range(n):
                for c in range(n):
                    if win[r * n + c] == 2:
                        rows |= 1 << r
                        cols |= 1 << c
            wet = np.array([rows, cols], np.uint64)
            src = np.frombuffer(key, np.uint8)
            out = np.zeros(n * n + 16, np.uint8)
            got = []
            for kind in kinds:
                L = kernel._level_key(kind, src, n, out, wet, len(key) - 2)
                got.append(out[:L].tobytes())
            assert tuple(got) == levels(key), (n, key)
            # as the episode loops call them: the key rows of set 1 (rows nl .. 2nl-1) of a
            # two-set buffer, by _levels or, for near / layout back-offs, _levels_near
            nl = len(kinds) + 1
            kb = np.zeros((2 * nl, n * n + 16), np.uint8)
            klen = np.zeros(2 * nl, np.int64)
            kb[nl, :len(key)] = src
            klen[nl] = len(key)
            fill = kernel._levels_near if kernel.near_only(kinds) else kernel._levels
            fill(kinds, kb, klen, nl, n, wet)
            rows_got = tuple(kb[nl + lv, :klen[nl + lv]].tobytes() for lv in range(1, nl))
            assert rows_got == levels(key), (n, key, fill)
            assert not kb[:nl].any() and not klen[:nl].any()  # set 0 untouched


def test_near_only_picks_the_levels_that_read_only_the_window():
    assert kernel.near_only(kernel.level_kinds("near"))
    assert kernel.near_only(kernel.level_kinds("layout+near"))
    assert not kernel.near_only(kernel.level_kinds("route+near"))
    assert not kernel.near_only(kernel.level_kinds("home+near"))


def test_the_back_off_keys_by_hand():
    """Each level's bytes on one 5x5 window, worked out by hand (both sides call
    hazard_sim.core.level_key, so this is what pins its layouts)."""
    from hazard_sim import core, grid
    from hazard_sim.sensors import SensorConfig, key_abstraction
    assert core.HAZARD_CELL == grid.HAZARD
    win = bytes([0, 0, 2, 0, 0,
                 0, 1, 0, 0, 0,
                 0, 0, 0, 0, 2,   # the robot at (2, 2)
                 2, 0, 0, 1, 0,
                 0, 0, 0, 0, 0])
    sonar = bytes([1, 3, 8, 200])  # bins 0, 1, 3, 3: 0 | 1 << 2 | 3 << 4 | 3 << 6 = 244
    near = bytes([1, 0, 0, 0, 0, 0, 0, 0, 1, 15])  # rows 1-3, columns 1-3; water N, E, S, W
    key = win + sonar
    plain = SensorConfig(window=5)
    assert key_abstraction("near", plain)(key) == (near,)
    layout = bytes(0 if v == 2 else v for v in win)
    assert key_abstraction("layout+near", plain)(key) == (layout + near, near)
    # rows 0, 2 and 4 are free west of the robot's column: bits 1, 3, 5 (row c - 3 + i)
    assert key_abstraction("route", plain)(key) == (near + bytes([42, 244]),)
    fa, prog = core.west_plan(win, 5)
    assert key_abstraction("plan+heading", plain)(key) == (
        near + bytes([fa, prog, 244]), bytes([fa, prog, 15, 0]))  # no neighbour is water
    home = SensorConfig(window=5, home=True)
    assert key_abstraction("home+compass", home)(key + bytes([6, 9])) == (
        near + bytes([6, 9, 244]), bytes([6, 9, 15, 0]))


def test_the_observation_key_is_written_once(monkeypatch):
    """HazardWorld.key, sensors.observation_key (the ROS agent's) and the kernel build the key
    with hazard_sim.core.observation_key and the station's codes with core.station_codes: the
    kernel compiles those very functions, and the Python side calls them (counted here)."""
    from hazard_sim import FloodConfig, HazardWorld, SensorConfig, benchmark_map, core, sensors
    assert kernel._observation_key.py_func is core.observation_key
    assert kernel._station_codes.py_func is core.station_codes
    calls = {"key": 0, "station": 0}

    def counted(name, f):
        def g(*a):
            calls[name] += 1
            return f(*a)
        return g

    monkeypatch.setattr(core, "observation_key", counted("key", core.observation_key))
    monkeypatch.setattr(core, "station_codes", counted("station", core.station_codes))
    w = HazardWorld(benchmark_map(16, "sparse", 0).map, FloodConfig("A"),
                    SensorConfig(station=True))
    w.reset(np.random.default_rng(0))
    key = w.key()
    assert calls == {"key": 1, "station": 1}
    assert sensors.observation_key(w.proximity().tobytes(), w.sonar(), w.station_vector()) == key
    assert calls["key"] == 2


def test_the_key_layout_by_hand():
    """The window, then sonar N E S W, then the station's region codes (0 dry, 1 forecast,
    2 hazard); a bad sonar is refused by name."""
    from hazard_sim import core
    from hazard_sim.sensors import observation_key
    out = np.zeros(4, np.uint8)
    core.station_codes(out, [3, 10, 11, 10**9], 4, 3, 7)   # tick 3, forecast 7 ticks
    assert out.tolist() == [2, 1, 0, 0]
    assert observation_key(bytes([0, 1, 2, 0]), (1, 2, 3, 4), out.tobytes()) == \
        bytes([0, 1, 2, 0, 1, 2, 3, 4, 2, 1, 0, 0])
    with pytest.raises(ValueError, match="sonar must be 4 ranges"):
        observation_key(bytes(4), (1, 2, 3))
    # an int64 array is its values, not its 8-byte raw buffer; out-of-range values are refused
    assert observation_key(np.array([0, 1, 2, 0]), np.array([1, 2, 3, 4]), np.array([2, 1])) == \
        bytes([0, 1, 2, 0, 1, 2, 3, 4, 2, 1])
    with pytest.raises(ValueError, match="station must be ints in 0-255"):
        observation_key(bytes(4), (1, 2, 3, 4), [0, 300])


@pytest.mark.parametrize("flood", ["A", "B", "C", "D", "E"])
@pytest.mark.parametrize("station", [False, True])
def test_the_kernels_window_reading_equals_the_worlds_live_codes(flood, station):
    """The one part of the key each side reads in its own representation, the window: the
    world slices its live code array, the kernel reads static codes + the arrival field. At
    every tick of random episodes the kernel's key (and its wet rows/columns) is the world's."""
    from hazard_sim import FloodConfig, HazardWorld, SensorConfig, benchmark_map
    w = HazardWorld(benchmark_map(24, "dense", 1).map, FloodConfig(flood),
                    SensorConfig(window=5, station=station, regions=3, forecast=4))
    v = w.view()
    p = v.pad
    rng = np.random.default_rng(3)
    buf = np.zeros((2, 64), np.uint8)  # key rows, as the kernel keeps them; row 1 written
    svec = np.zeros(9, np.uint8)
    wet = np.zeros(2, np.uint64)
    kk = v.regions
    ticks = wet_ticks = 0
    for _ in range(20):
        w.reset(rng)
        field = np.full((v.height + 2 * p, v.W), 2**30, np.int32)
        field[p:p + v.height, p:p + v.width] = w.arrival
        field = field.ravel()
        first = w.station.first_arrival.astype(np.int64)
        while True:
            x, y = w.agent
            i = (y + p) * v.W + x + p
            L = kernel._make_key(buf, 1, svec, v.static, field, v.sonar, first, w.tick, i, x,
                                 y, v.width, v.W, v.window, v.half, v.use_station, kk,
                                 v.forecast, wet)
            assert buf[1, :L].tobytes() == w.key(), (flood, w.tick)
            win = w.proximity() == 2
            rows = sum(1 << r for r in range(v.window) if win[r].any())
            cols = sum(1 << c for c in range(v.window) if win[:, c].any())
            assert (int(wet[0]), int(wet[1])) == (rows, cols)
            ticks += 1
            wet_ticks += rows > 0
            if w.done:
                break
            w.step(int(rng.integers(8)))
    assert ticks > 40 and wet_ticks > 5, (ticks, wet_ticks)


def test_an_edit_to_core_recompiles_the_kernel_that_inlines_it(tmp_path):
    """numba's disk cache notices an edit to a function's own file only; the kernel compiles
    hazard_sim.core's functions into its own. With segway_agent._numba_cache the kernel's
    cached _make_key is recompiled after core.observation_key changes (before, the second
    process ran the old machine code from the cache)."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    from hazard_sim import core
    src = tmp_path / "src"
    for pkg in (Path(core.__file__).resolve().parent, Path(kernel.__file__).resolve().parent):
        shutil.copytree(pkg, src / pkg.name, ignore=shutil.ignore_patterns("__pycache__", "data"))
    code = ("import numpy as np\n"
            "from segway_agent import kernel\n"
            "buf = np.zeros((1, 16), np.uint8); st = np.zeros(9, np.uint8)\n"
            "w = np.zeros(2, np.uint64)\n"
            "L = kernel._make_key(buf, 0, np.zeros(1, np.uint8), st, np.full(9, 2**30, np.int32),"
            " np.array([1, 2, 3, 4], np.uint8), np.zeros(1, np.int64), 0, 4, 0, 0, 1, 3, 3, 1,"
            " False, 0, 0, w)\n"
            "print(buf[0, :L].tolist())\n")
    env = {**os.environ, "PYTHONPATH": str(src), "NUMBA_CACHE_DIR": str(tmp_path / "cache")}

    def run():
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                           timeout=300, cwd=tmp_path)
        assert r.returncode == 0, r.stderr[-3000:]
        return r.stdout.strip().splitlines()[-1]

    assert run() == "[0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 2, 3, 4]"  # 3x3 window, then sonar
    f = src / "hazard_sim" / "core.py"
    text = f.read_text()
    old = "        buf[nn + d] = sonar[s + d]\n"
    assert old in text
    f.write_text(text.replace(old, "        buf[nn + d] = sonar[s + d] + 10\n"))
    assert run() == "[0, 0, 0, 0, 0, 0, 0, 0, 0, 11, 12, 13, 14]"


def test_the_per_step_helpers_run_without_reference_counting():
    """The helpers every training step calls are compiled without numba's runtime, so passing
    them arrays costs no atomic reference counting (docs/speed.md: 27 calls a step before, 1
    after); the parity tests above hold their results equal."""
    for fn in (kernel._make_key, kernel._levels_near, kernel._lookup_ids, kernel._values,
               kernel._argmax, kernel._ping_due):
        assert fn.targetoptions.get("_nrt") is False, fn.__name__
    assert kernel._train_episodes.targetoptions.get("_nrt", True), "the episode loop allocates"


def test_the_lookup_finds_every_levels_entry_and_the_free_slot_of_a_new_key():
    """``_lookup_ids`` (which starts every level's table reads together with prefetch hints)
    against the Python tables it was converted from: each stored key's id at its level, and a
    free slot (a negative id) for a key not stored."""
    cfg = TrainConfig(scenario=Scenario(size=32), iterations=10, seed=1)
    lr = train(cfg, progress=False, kernel=True).learner
    kt = kernel.KernelTables.from_learner(lr, kernel.key_width(cfg.sensors))
    nl = lr.n_levels
    stored = [list(dict.fromkeys(list(lr.tables[2 * lv]) + list(lr.tables[2 * lv + 1])))
              for lv in range(nl)]
    first_id = [sum(len(k) for k in stored[:lv]) for lv in range(nl)]  # from_learner's order
    assert nl >= 2 and min(len(k) for k in stored) > 0
    kb = np.zeros((nl, kt.key_width), np.uint8)
    klen = np.zeros(nl, np.int64)
    ids = np.zeros(nl, np.int64)
    kh = np.zeros(nl, np.uint64)
    for i in range(0, min(len(k) for k in stored), 7):
        kb[:] = 0
        for lv in range(nl):
            key = stored[lv][i]
            kb[lv, :len(key)] = np.frombuffer(key, np.uint8)
            klen[lv] = len(key)
        kernel._lookup_ids(kt.index, kt.ekeys.view(np.uint64), kt.elen, kt.elev,
                           kb.view(np.uint64), klen, 0, nl, ids, kh, kt.rows, kt.present)
        assert ids.tolist() == [first_id[lv] + i for lv in range(nl)]
    kb[0, 0] ^= 0xFF  # a window no table holds
    kernel._lookup_ids(kt.index, kt.ekeys.view(np.uint64), kt.elen, kt.elev,
                       kb.view(np.uint64), klen, 0, nl, ids, kh, kt.rows, kt.present)
    assert ids[0] < 0 and kt.index[-(ids[0] + 2)] == -1
