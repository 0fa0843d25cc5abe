"""The transfer protocol: disjoint generated map sets, the streets generator, the ``route``
back-off key, the deployed table and the commands that score it."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from hazard_sim.generator import (MAP_SETS, benchmark_map, generate_streets, map_set_map,
                                  map_set_seed, reachable_4)
from hazard_sim.sensors import (SensorConfig, key_abstraction, observation_key, sonar_bin,
                                west_plan)
from segway_agent.learners import DoubleQLearner, LearnerConfig
from segway_agent.transfer import deployable


def test_map_set_seed_ranges_are_disjoint_and_checked():
    spans = sorted(MAP_SETS.values())
    assert all(a[1] < b[0] for a, b in zip(spans, spans[1:]))
    assert map_set_seed("validation", 0) == MAP_SETS["validation"][0]
    with pytest.raises(ValueError, match="map set must be one of"):
        map_set_seed("benchmark", 0)
    with pytest.raises(ValueError, match="map-set index"):
        map_set_seed("train", MAP_SETS["train"][1] - MAP_SETS["train"][0] + 1)


def test_map_set_maps_are_seeded_distinct_and_not_the_benchmarks():
    a = map_set_map("train", 32, "sparse", 3)
    assert a.map == map_set_map("train", 32, "sparse", 3).map and a.name.startswith("train-")
    others = [map_set_map(s, 32, "sparse", 3) for s in ("validation", "test")]
    bench = [benchmark_map(32, "sparse", i).map for i in range(10)]
    for m in [a, *others]:
        assert all(not np.array_equal(m.map.obstacles, b.obstacles) for b in bench)
    assert not np.array_equal(others[0].map.obstacles, others[1].map.obstacles)
    assert a.pairs.shape == (100, 4)


@pytest.mark.parametrize("density, fraction", [("sparse", 0.12), ("dense", 0.30)])
def test_streets_maps_are_connected_with_the_density(density, fraction):
    for seed in range(3):
        g = generate_streets(64, 48, density, seed=seed)
        assert g.shape == (48, 64)
        free = ~g.obstacles
        reach = reachable_4(free, np.argwhere(g.safe)[:, ::-1])
        assert (reach == free).all() and free[:, -4:].any()
        assert abs(g.obstacle_fraction() - fraction) < 0.05
    assert generate_streets(32, seed=1) == generate_streets(32, seed=1)


def test_route_key_by_hand():
    cfg = SensorConfig()  # 8 x 8 window, agent at row 4, column 4
    win = np.zeros((8, 8), np.uint8)
    win[4, 3] = 1          # the agent's own row is blocked just west of it
    win[2, 0] = 2          # row 2 has water at the west edge
    win[7, 6] = 1          # east of the agent: no effect on the west-open rows
    key = observation_key(win.tobytes(), (1, 2, 3, 9))
    route, near = key_abstraction("route+near", cfg)(key)
    assert near == key_abstraction("near", cfg)(key)[0]
    rows = sum(1 << (r - 1) for r in (1, 3, 5, 6, 7))  # rows 1..7 open west, less 2 and 4
    sonar = 0 | (1 << 2) | (1 << 4) | (3 << 6)         # 1, 2, 3, 9 -> bins 0, 1, 1, 3
    assert route == near + bytes([rows, sonar]) and len(route) == 12
    assert [sonar_bin(v) for v in (1, 2, 3, 4, 7, 8, 255)] == [0, 1, 1, 2, 2, 3, 3]
    with pytest.raises(ValueError, match="key levels must be one of"):
        key_abstraction("route+layout", cfg)


def test_deployable_keeps_only_the_named_levels():
    cfg = SensorConfig()
    lr = DoubleQLearner(8, LearnerConfig(backoff="route+near"), seed=0,
                        abstraction=key_abstraction("route+near", cfg))
    k = observation_key(bytes(64), (8, 8, 8, 8))
    lr.update(k, 6, 1.0, k, True)
    dep = deployable(lr, (1, 2))
    assert [len(t) > 0 for t in dep.tables] == [False, False] + [len(t) > 0 for t in lr.tables[2:]]
    assert dep.kind == "double_q" and dep.level_of(k) == 1
    assert dep.values(k) == lr.values(k)  # the coarse rows were created with the same values


def test_west_plan_by_hand():
    # 5 x 5 window, agent at (2, 2), walled in west and north: the way west starts NE, goes
    # round the wall by row 0 and reaches column 0 in 4 moves, at (0, 0) or (0, 1); (0, 1) is
    # nearer the agent's row
    rows = ["....@",
            ".@@..",
            "@@...",
            "@@...",
            "@@..."]
    win = bytes(1 if ch == "@" else 0 for r in rows for ch in r)
    assert west_plan(win, 5) == (1, 2)
    blocked = bytes(1 if (i % 5) < 2 else 0 for i in range(25))
    assert west_plan(blocked, 5) == (8, 0)  # nothing west of the agent's column is reachable
    free = bytes(25)
    assert west_plan(free, 5) == (6, 2)     # straight west
    wet = bytearray(free)
    wet[2 * 5 + 1] = 2                      # water just west: go round it (NW first)
    assert west_plan(bytes(wet), 5) == (7, 2)
    key = observation_key(free, (8, 8, 8, 8))
    plan, near = key_abstraction("plan+near", SensorConfig(window=5))(key)
    assert plan == near + bytes((6, 2, 0xFF))
    wkey = observation_key(bytes(wet), (8, 8, 8, 8))
    plan, heading = key_abstraction("plan+heading", SensorConfig(window=5))(wkey)
    # first move NW, 2 columns; water west (bit 3); the W neighbour (action 6) is wet
    assert heading == bytes((7, 2, 8, 1 << 6))


def test_evaluate_shipped_policy_on_unseen_maps(tmp_path, capsys):
    import json

    from segway_agent.cli.evaluate import main as evaluate_main
    from segway_agent.nodes.agent import DEFAULT_QTABLE
    from segway_agent.transfer import INSURANCE_QTABLE
    assert DEFAULT_QTABLE == INSURANCE_QTABLE and INSURANCE_QTABLE.exists()
    out = tmp_path / "ev.json"
    assert evaluate_main(["--policy", "insurance", "--map-set", "unseen", "--maps", "0", "1",
                          "--pairs", "5", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "unseen test maps" in text and "over 10 episodes" in text
    res = json.loads(out.read_text())
    assert res["episodes"] == 10 and 0.0 <= res["success_rate"] <= 1.0
    assert evaluate_main(["--policy", "astar-now", "--map-set", "unseen", "--maps", "2",
                          "--pairs", "4", "--flood-type", "C"]) == 0
    assert "over 4 episodes" in capsys.readouterr().out


def test_shipped_policy_is_double_q_on_the_reports_window_with_the_map_prior():
    from segway_agent.policies import deployed_policy
    from segway_agent.qtable import load_learner
    from segway_agent.transfer import INSURANCE_QTABLE, TransferConfig
    lr, meta = load_learner(INSURANCE_QTABLE)
    assert lr.kind == "double_q" and lr.config.backoff == "home+compass"
    obs = meta["observation"]
    assert obs["station"] is False and obs["window"] == 8 and obs["home"] is True
    assert lr.states_per_level()[0] == 0 and min(lr.states_per_level()[1:]) > 0
    assert deployed_policy(lr, meta, 32).shield == 8
    # what transfer train makes by default is what is shipped
    assert meta["training"]["config"]["transfer"] == TransferConfig().to_dict()


def test_transfer_training_is_seeded_and_cycles_the_styles():
    from segway_agent.transfer import TransferConfig, train_transfer
    cfg = TransferConfig(sizes=(16,), densities=("sparse",), styles=("blocks", "streets"),
                         floods=("A", "E"), blocks=2, maps_per_block=2, iterations=3)
    a, b = train_transfer(cfg), train_transfer(cfg)
    assert a.episodes == 2 * 2 * 3 * 2 and a.map_count == 4
    assert a.learner.tables == b.learner.tables and a.curve == b.curve
    assert all(c["style"] in ("blocks", "streets") for c in a.curve)


def test_premise_start_value_is_each_learners_own_estimate():
    from segway_agent.cli.premise import start_value
    from segway_agent.learners import QLearner
    dq = DoubleQLearner(3, LearnerConfig())
    dq.tables = [{b"s": [0.2, 0.9, 0.1]}, {b"s": [0.6, 0.1, 0.1]}]  # QA + QB: 0.8, 1.0, 0.2
    assert abs(start_value(dq, b"s") - 0.5) < 1e-12          # (0.9 + 0.1) / 2 at a* = 1
    q = QLearner(3, LearnerConfig())
    q.tables = [{b"s": [0.2, 0.7, 0.1]}]
    assert start_value(q, b"s") == 0.7


def test_results_table_joins_seeds_baselines_and_the_report_protocol(tmp_path):
    from segway_agent.cli.transfer import FIELDS
    from segway_agent.cli.transfer import main as transfer_main
    rows = [dict(split="test", style="blocks", size=32, density="sparse", flood="A", method=m,
                 table=t, success_rate=r, successes=0, episodes=10, maps=1, pairs=10)
            for m, t, r in (("insurance+mem32", "s0", 0.9), ("a*", "", 1.0), ("a*-now", "", 0.8))]
    scores = tmp_path / "s0.csv"
    with open(scores, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        w.writerows(rows)
    s1 = tmp_path / "s1.csv"
    s1.write_text(scores.read_text().replace(",s0,0.9,", ",s1,0.7,"))
    bench = tmp_path / "bench.csv"
    bench.write_text("size,density,flood,method,success_rate,split\n32,sparse,A,double-q+mem,0.99,standard\n")
    out = tmp_path / "t.md"
    assert transfer_main(["table", "--scores", str(scores), str(s1), "--benchmark", str(bench),
                          "--out", str(out)]) == 0
    assert "| 32 | sparse | A | 99 | 80 (70-90) | 100 | 80 |" in out.read_text()


def test_a_bare_transfer_score_scores_the_shipped_table(tmp_path):
    """`transfer score` without --qtable used to write a CSV with a header and no rows."""
    from segway_agent.cli.transfer import main
    from segway_agent.transfer import INSURANCE_QTABLE
    out = tmp_path / "score.csv"
    assert main(["score", "--sizes", "32", "--densities", "sparse", "--floods", "A", "--maps", "0",
                 "--pairs", "2", "--out", str(out)]) == 0
    rows = out.read_text().splitlines()
    assert len(rows) == 2 and str(INSURANCE_QTABLE) in rows[1], rows
    assert main(["score", "--baselines", "--sizes", "32", "--densities", "sparse", "--floods", "A",
                 "--maps", "0", "--pairs", "2", "--out", str(out)]) == 0
    assert [r.split(",")[5] for r in out.read_text().splitlines()[1:]] == ["a*", "a*-now"]
