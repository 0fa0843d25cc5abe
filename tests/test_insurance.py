"""The Insurance learner's parts: back-off Double-Q levels, loop-breaking memory, the report's
observation (no station), potential-based shaping, validation pairs."""

import numpy as np
import pytest

from hazard_sim import FloodConfig, HazardWorld, benchmark_map, build
from hazard_sim.scenario import Scenario
from hazard_sim.sensors import SensorConfig, key_abstraction, observation_key
from hazard_sim.world import Rewards
from segway_agent.evaluation import evaluate, validation_pairs
from segway_agent.learners import DoubleQLearner, LearnerConfig, QLearner
from segway_agent.policies import LearnedPolicy
from segway_agent.qtable import QTableError, load_learner, observation_meta, save_learner
from segway_agent.training import TrainConfig, learner_abstraction, train


def parity(s):
    """A toy abstraction: an int state's coarse key is its parity."""
    return (s % 2,)


def toy(cls, rule="alternate"):
    cfg = LearnerConfig(alpha=1.0, gamma=0.5, update_rule=rule, backoff="near")
    return cls(2, cfg, seed=0, abstraction=parity)


def test_backoff_double_q_rule_exact():
    dq = toy(DoubleQLearner)
    # level 1 (parity) knows state 2's class: QA(even) = [1, 0], QB(even) = [3, 10]
    dq.tables[2][0] = [1.0, 0.0]
    dq.tables[3][0] = [3.0, 10.0]
    assert dq.values(4) == [4.0, 10.0]          # unseen exact key: the coarse rows
    assert dq.level_of(4) == 1 and dq.level_of(3) == 2
    dq.update(1, 0, 0.0, 4, False)              # QA: a* = argmax QA(4) = 0, target 0.5 * QB(4, 0)
    assert dq.tables[0][1] == [1.5, 0.0]        # exact level: new row, from the parent (zeros)
    assert dq.tables[2][1] == [1.5, 0.0]        # coarse level (odd): same target
    dq.update(3, 1, 2.0, 4, True)               # QB, terminal: no bootstrap
    assert dq.tables[1][3] == [0.0, 2.0] and dq.tables[3][1] == [0.0, 2.0]
    dq.update(5, 1, 0.0, 4, True)               # QA: new exact row copies QA(odd) = [1.5, 0]
    assert dq.tables[0][5] == [1.5, 0.0]
    assert dq.level_of(5) == 0


def test_backoff_q_learning_rule_and_requires_an_abstraction():
    q = toy(QLearner)
    q.tables[1][0] = [0.2, 0.6]
    q.update(1, 1, 0.1, 2, False)               # target 0.1 + 0.5 * max Q(2 -> even) = 0.4
    assert q.tables[0][1] == [0.0, pytest.approx(0.4)] and q.tables[1][1] == [0.0, pytest.approx(0.4)]
    with pytest.raises(ValueError, match="needs an abstraction"):
        QLearner(2, LearnerConfig(backoff="near"))
    with pytest.raises(ValueError, match="backoff must be one of"):
        LearnerConfig(backoff="coarse")


def test_key_abstraction_levels():
    cfg = SensorConfig()
    win = np.zeros((8, 8), np.uint8)
    win[4, 3] = 1          # obstacle west of the agent (agent at [4, 4])
    win[0, 7] = 2          # water north-east
    key = observation_key(win.tobytes(), (1, 2, 3, 4), (0, 1, 2, 0))
    near, = key_abstraction("near", cfg)(key)
    assert near == bytes([0, 0, 0, 1, 0, 0, 0, 0, 0, 1 | 2])  # 3x3 codes + water north and east
    layout, near2 = key_abstraction("layout+near", cfg)(key)
    assert near2 == near and layout[:64] == np.where(win == 2, 0, win).tobytes() and layout[64:] == near
    with pytest.raises(ValueError, match="key levels"):
        key_abstraction("none", cfg)


def test_unseen_exact_keys_read_the_coarse_level_after_training():
    sc = Scenario(size=16, flood_type="A")
    cfg = TrainConfig(scenario=sc, iterations=60, learner_config=LearnerConfig(
        alpha=0.5, backoff="layout+near"))
    lr = train(cfg, progress=False).learner
    assert [n > 0 for n in lr.states_per_level()] == [True, True, True]
    fine, layout, near = lr.states_per_level()
    assert near < layout and near < fine
    unseen = bytes(72)  # an all-free window with sonar 0 never occurs
    assert lr.level_of(unseen) in (1, 2) and lr.values(unseen) != [0.0] * 8


def test_backoff_tables_round_trip(tmp_path):
    sc = Scenario(size=16, flood_type="B", station=False)
    cfg = TrainConfig(scenario=sc, iterations=20, learner_config=LearnerConfig(backoff="near"))
    lr = train(cfg, progress=False).learner
    obs = observation_meta(build.sensor_config(sc))
    b, _ = load_learner(save_learner(lr, tmp_path / "q.npz", obs), expect_observation=obs)
    assert b.tables == lr.tables and b.n_levels == 2 and b.abstraction is not None
    key = next(iter(lr.tables[0]))
    assert b.values(key) == lr.values(key)
    with pytest.raises(QTableError, match="station: file has False, expected True"):
        load_learner(tmp_path / "q.npz",
                     expect_observation=observation_meta(SensorConfig(station=True)))


def test_tables_without_station_field_read_as_station_on(tmp_path):
    lr = DoubleQLearner(8)
    lr.update(b"x" * 72, 0, 1.0, b"y" * 72, True)
    old = {k: v for k, v in observation_meta(SensorConfig(station=True)).items() if k != "station"}
    load_learner(save_learner(lr, tmp_path / "old.npz", old),
                 expect_observation=observation_meta(SensorConfig(station=True)))


def test_report_observation_has_no_station_bytes():
    bm = benchmark_map(32, "sparse", 0)
    on = HazardWorld(bm.map, FloodConfig("A"), SensorConfig(station=True))
    off = HazardWorld(bm.map, FloodConfig("A"), SensorConfig(station=False))
    for w in (on, off):
        w.reset(np.random.default_rng(0))
    assert len(on.key()) == 72 and len(off.key()) == 68 == SensorConfig(station=False).key_size
    assert on.key()[:68] == off.key()
    assert build.sensor_config(Scenario(station=False)).station is False


def test_potential_based_shaping_is_gamma_phi_next_minus_phi():
    bm = benchmark_map(32, "sparse", 0)
    w = HazardWorld(bm.map, FloodConfig("D"),
                    rewards=Rewards(potential=0.1, potential_gamma=0.9, progress=0.0))
    w.reset(np.random.default_rng(0), start=tuple(int(v) for v in bm.pairs[0][:2]))
    zd = w._zone_dist
    total = 0.0
    while not w.done:
        i0 = w._i
        r, term, trunc = w.step(6)  # west
        d0, d1 = zd[i0], zd[w._i]
        want = 0.1 * (d0 - (0.0 if term else 0.9 * d1)) + (1.0 if w.status.name == "SUCCEEDED" else 0.0)
        assert r == pytest.approx(want)
        total += r
    assert not Rewards(potential=0.1, progress=0.0).bounded and Rewards(progress=0.0).bounded
    with pytest.raises(ValueError, match="reward_potential_gamma"):
        TrainConfig(scenario=Scenario(reward_potential=0.1, reward_potential_gamma=0.5))


class _Stuck:
    """A learner stub whose greedy action is always 0 (a blocked move, say)."""
    kind = "double_q"

    def __init__(self):
        import random
        self.rng = random.Random(0)

    def act(self, key, explore=False):
        return 0

    def values(self, key):
        return [1.0, 0.5, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0]


def test_memory_breaks_repeats_and_forgets():
    pol = LearnedPolicy(_Stuck(), memory=3)
    got = [pol.act_key(b"k") for _ in range(5)]
    assert got[:3] == [0, 1, 2]      # at the same key again: the next best untried action
    assert got[3] in (3, 4, 5, 6, 7)  # 0, 1, 2 all remembered: the best of the rest (a tie)
    assert got[4] == 0               # 0 has left the 3-step memory
    pol.reset()
    assert pol.act_key(b"k") == 0
    assert [LearnedPolicy(_Stuck()).act_key(b"k") for _ in range(3)] == [0, 0, 0]
    with pytest.raises(ValueError, match="memory"):
        LearnedPolicy(_Stuck(), memory=-1)


def test_validation_pairs_are_seeded_disjoint_and_from_the_pools():
    bm = benchmark_map(32, "dense", 4)
    v = validation_pairs(32, "dense", 4)
    assert v.shape == (100, 4) and (v == validation_pairs(32, "dense", 4)).all()
    std = {tuple(p) for p in bm.pairs.tolist()}
    assert not std & {tuple(p) for p in v.tolist()}
    assert len({tuple(p) for p in v.tolist()}) == 100
    starts = {tuple(p) for p in bm.start_pool.tolist()}
    safes = {tuple(p) for p in bm.safe_pool.tolist()}
    assert all(tuple(p[:2]) in starts and tuple(p[2:]) in safes for p in v.tolist())
    from segway_agent.policies import AStarPolicy
    a = evaluate(lambda: AStarPolicy(), Scenario(size=32, flood_type="E"), maps=[4], pairs=10,
                 split="validation")
    assert a.episodes == 10


def test_learner_abstraction_helper():
    assert learner_abstraction(LearnerConfig(), SensorConfig()) is None
    f = learner_abstraction(LearnerConfig(backoff="layout+near"), SensorConfig(window=5))
    assert [len(k) for k in f(bytes(25 + 4 + 4))] == [25 + 10, 10]


def test_no_module_outside_learners_reads_learner_internals():
    """The learners own their fast loop: nothing else touches their private fields."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent / "ros2_ws" / "src"
    private = re.compile(r"\._(zero|alpha_const|bounded|coin|next_table)\b")
    offenders = [str(p) for p in root.rglob("*.py")
                 if p.name != "learners.py" and private.search(p.read_text())]
    assert offenders == []


def test_flood_speed_tool(tmp_path, capsys):
    import csv

    from segway_agent.cli.flood_speed import main
    argv = ["--size", "16", "--floods", "D", "--speeds", "0.5", "1.5", "--iterations", "10",
            "--pairs", "2", "--out", str(tmp_path)]
    assert main(argv) == 0
    rows = list(csv.DictReader(open(tmp_path / "flood_speed.csv")))
    assert {(r["speed"], r["method"]) for r in rows} == {
        (s, m) for s in ("0.5", "1.5") for m in ("a*", "a*-now", "double-q", "q-learning")}
    assert (tmp_path / "flood_speed.png").stat().st_size > 1000
    assert main(argv[:5] + ["0"] + argv[7:]) == 2
    assert "argument --speeds: expected a finite number in (0.0, 100.0], got '0'" in capsys.readouterr().err


def test_benchmark_cells_option():
    from segway_agent.cli.benchmark import build_parser, parse_cells
    args = build_parser().parse_args(["--cells", "report", "16-dense-E"])
    cells = parse_cells(args.cells)
    assert cells[:3] == [(32, "sparse", "A"), (32, "sparse", "D"), (32, "sparse", "E")]
    assert len(cells) == 9 and cells[-1] == (16, "dense", "E")
    with pytest.raises(SystemExit):
        build_parser().parse_args(["--cells", "32-foggy-A"])
