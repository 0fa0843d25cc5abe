"""The map prior (``hazard_sim.core.home_plan``): the way home on the robot's static map
through what its proximity window shows, in the key with ``home``; the same bytes from a world,
from the messages a ROS agent holds (``map_prior``) and in the compiled kernel."""

from __future__ import annotations

import numpy as np
import pytest

from hazard_sim import build, core
from hazard_sim.generator import map_set_map
from hazard_sim.scenario import Scenario
from hazard_sim.sensors import SensorConfig, key_abstraction, observation_key
from hazard_sim.world import map_prior


def _win(rows):
    return bytes({"@": 1, "~": 2}.get(ch, 0) for r in rows for ch in r)


def _zone_west(n):
    """Distances of a window on an open map whose safe zone is far west: column c is c + 10
    moves from it (row-major, stride n)."""
    return [float(c + 10) for r in range(n) for c in range(n)]


def test_home_plan_by_hand():
    n = 5  # agent at (2, 2)
    z = _zone_west(n)
    free = _win(["....."] * 5)
    assert core.home_plan(free, z, 0, n, n) == (6, 2)  # straight west, 2 moves nearer
    wall = _win([".....",
                 ".@...",
                 ".@...",
                 ".@...",
                 ".@..."])
    # column 1 is walled but for row 0: the way home goes north first, round the wall's end
    assert core.home_plan(wall, z, 0, n, n) == (0, 2)
    shut = bytearray(free)
    for r in range(5):
        shut[r * 5 + 1] = 1  # column 1 all obstacle: no reachable cell is nearer home
    assert core.home_plan(bytes(shut), z, 0, n, n) == (core.NO_WAY, 0)
    wet = bytearray(free)
    wet[2 * 5 + 1] = 2  # water just west: round it, diagonally (NW or SW), still 2 nearer
    a, g = core.home_plan(bytes(wet), z, 0, n, n)
    assert a in (5, 7) and g == 2
    # the distances, not the column, say where home is: a safe zone to the south
    zs = [float(10 - r) for r in range(n) for c in range(n)]
    assert core.home_plan(free, zs, 0, n, n) == (4, 2)
    # the gain is capped
    far = [float(100 - 30 * c) for r in range(n) for c in range(n)]
    assert core.home_plan(free, far, 0, n, n) == (2, core.HOME_GAIN_CAP)


def _straight_reference(win, zone, n):
    """home_plan with ``straight``, written another way: a search back from the target, then
    the robot's moves onto a cell one move from the robot and dist - 1 from the target."""
    import math
    c = n // 2

    def bfs(s):
        dist, q = {s: 0}, [s]
        for cur in q:
            cx, cy = cur
            for a in core.HOME_ORDER:
                dx, dy = core._DX[a], core._DY[a]
                x, y = cx + dx, cy + dy
                if not (0 <= x < n and 0 <= y < n) or (x, y) in dist or win[y * n + x]:
                    continue
                if dx and dy and win[cy * n + x] and win[y * n + cx]:
                    continue
                dist[(x, y)] = dist[cur] + 1
                q.append((x, y))
        return dist, q
    there, order = bfs((c, c))
    z = {p: zone[p[1] * n + p[0]] for p in order}
    best = min(order, key=lambda p: (z[p], there[p], order.index(p)))
    if z[best] >= z[(c, c)]:
        return core.NO_WAY, 0
    back, _ = bfs(best)
    moves = [a for a in core.HOME_ORDER
             if back.get((c + core._DX[a], c + core._DY[a]), -9) == there[best] - 1
             and there.get((c + core._DX[a], c + core._DY[a])) == 1]
    a = min(moves, key=lambda a: (math.hypot(best[0] - c - core._DX[a], best[1] - c - core._DY[a]),
                                  core.HOME_ORDER.index(a)))
    return a, int(min(z[(c, c)] - z[best], core.HOME_GAIN_CAP))


def test_the_straight_tie_break_by_hand():
    n = 5  # agent at (2, 2); the target (0, 1) is two moves away, W then NW or NW then W
    zone = [10.0] * 25
    zone[1 * 5 + 0] = 0.0
    free = _win(["....."] * 5)
    assert core.home_plan(free, zone, 0, n, n) == (6, 10)  # the search order: W first
    assert core.home_plan(free, zone, 0, n, n, True) == (7, 10)  # NW ends nearer (0, 1)
    # with (1, 1) closed, NW starts no shortest way: W again
    assert core.home_plan(_win([".....", ".@...", ".....", ".....", "....."]), zone, 0, n, n,
                          True) == (6, 10)
    # the squeeze rule: with N and W closed, NW passes between them and is no move; the one
    # shortest way left is SW, NW, N (3 moves)
    squeeze = _win([".....", "..@..", ".@...", ".....", "....."])
    assert core.home_plan(squeeze, zone, 0, n, n, True) == (5, 10)
    assert core.home_plan(squeeze, zone, 0, n, n) == (5, 10)
    with pytest.raises(ValueError, match="home_straight .* needs home"):
        SensorConfig(home_straight=True)


def _one_target(rows, target):
    n = len(rows)
    zone = [10.0] * (n * n)
    zone[target[1] * n + target[0]] = 0.0
    return _win(rows), zone, n


def test_the_straight_tie_break_keeps_the_squeeze_rule_and_measures_straight_lines():
    # robot (2, 2), target (2, 0): N then N is closed at (2, 1); NW then NE, or NE then NW.
    # NE's second move, NW onto (2, 0), would pass between (2, 1) and (3, 0), both closed: the
    # squeeze rule leaves NW, NE as the one shortest way (NE would win the tie by HOME_ORDER)
    win, zone, n = _one_target(["...@.", "..@..", ".....", ".....", "....."], (2, 0))
    assert core.home_plan(win, zone, 0, n, n, True) == (7, 10)
    # robot (3, 3), target (0, 2), 4 moves: W and N both start a shortest way; W ends at
    # (2, 3), sqrt 5 from the target, N at (3, 2), 3 away (a Manhattan tie, which N's place in
    # HOME_ORDER would win)
    win, zone, n = _one_target([".......", "....@@.", "T@@.~.@", ".@...@.", "...~@@.",
                                "..~~...", "....~~."], (0, 2))
    assert core.home_plan(win, zone, 0, n, n, True) == (6, 10)


def _random_windows(count, seed=3):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        n = int(rng.choice([5, 7, 8]))
        win = bytes(rng.choice([0, 0, 0, 0, 1, 2], n * n).tolist())
        win = win[:(n // 2) * n + n // 2] + b"\0" + win[(n // 2) * n + n // 2 + 1:]
        yield n, win, rng.integers(0, 12, n * n).astype(np.float64)


def test_the_straight_tie_break_agrees_with_a_search_back_from_the_target():
    differ = 0
    for n, win, zone in _random_windows(400):
        want = _straight_reference(win, zone.tolist(), n)
        assert core.home_plan(win, zone.tolist(), 0, n, n, True) == want, (n, win, zone)
        plain = core.home_plan(win, zone.tolist(), 0, n, n)
        assert plain[1] == want[1]
        differ += plain[0] != want[0]
    assert differ > 20  # the tie-break changed the move in many of them


def test_the_compiled_map_prior_is_the_plain_one_with_and_without_the_tie_break():
    kernel = pytest.importorskip("segway_agent.kernel")
    if not kernel.available():
        pytest.skip("numba is off")
    for n, win, zone in _random_windows(400):
        arr = np.frombuffer(win, np.uint8)
        for straight in (0, 1):
            want = core.home_plan(win, zone.tolist(), 0, n, n, bool(straight))
            assert tuple(int(v) for v in kernel._home_plan(arr, zone, 0, n, n, straight)) == want


def _agent_prior_against_world(sc, without, bm, episodes, **prior):
    """Drive a world of ``sc`` by its map prior's first move; check a ROS agent's MapPrior
    (``prior``: its settings), fed each tick's window, gives the world's key bytes every step,
    and count the steps where a world of ``sc.with_(**without)`` driven the same way reads
    another prior. Returns ``(steps, differs)``."""
    from hazard_sim.world import MapPrior
    w = build.world(sc, bm.map)
    plain = build.world(sc.with_(**without), bm.map)
    differs = steps = 0
    for ep in range(episodes):
        start = tuple(int(v) for v in bm.pairs[ep][:2])
        w.reset(ep, start=start)
        plain.reset(ep, start=start)
        mp = MapPrior(bm.map.obstacles, bm.map.safe, True, None, **prior)
        mp.observe(w.proximity(), w.agent)
        while not w.done:
            k = w.key()
            assert k[-2:] == mp.key(w.proximity(), w.agent)
            if not plain.done:
                differs += k[-2:] != plain.key()[-2:]
                plain.step(6 if k[-2] == core.NO_WAY else k[-2])
            w.step(6 if k[-2] == core.NO_WAY else k[-2])
            mp.observe(w.proximity(), w.agent)
            steps += 1
    return steps, differs


def test_the_agents_map_prior_takes_the_tie_break_as_the_world_does():
    sc = Scenario(home=True, recall=True, recall_margin=4, recall_margin_cost=6,
                  home_straight=True, size=32, density="dense", flood_type="D")
    steps, differs = _agent_prior_against_world(
        sc, {"home_straight": False}, map_set_map("validation", 32, "dense", 0), 6,
        margin=4, margin_cost=6, straight=True)
    assert steps > 50 and differs > 0


def test_a_table_is_refused_on_a_world_that_reads_its_prior_otherwise():
    """Before: the shipped table, whose prior breaks ties in a straight line, ran silently on a
    world whose prior did not (the keys have the same size)."""
    from segway_agent.policies import deployed_policy
    from segway_agent.qtable import QTableError, load_learner
    from segway_agent.training import table_scenario
    from segway_agent.transfer import INSURANCE_QTABLE
    lr, meta = load_learner(INSURANCE_QTABLE)
    sc = table_scenario(meta).with_(size=32)
    bm = map_set_map("validation", 32, "sparse", 0)
    start = tuple(int(v) for v in bm.pairs[0][:2])
    policy = deployed_policy(lr, meta, 32)
    other = build.world(sc.with_(home_straight=False), bm.map)
    other.reset(0, start=start)
    with pytest.raises(QTableError, match="home_straight: file has True, expected False"):
        policy.reset(other)
    with pytest.raises(QTableError, match="home_straight"):
        policy.shield_for(other)
    same = build.world(sc, bm.map)
    same.reset(0, start=start)
    policy.reset(same)
    assert policy.shield_for(same)


def test_home_plan_reads_the_window_inside_a_padded_array():
    n, W = 3, 7
    zone = np.arange(7 * 7, dtype=np.float64)[::-1].copy()  # nearer home to the south-east
    z0 = 2 * W + 2  # the window's north-west cell in the padded array
    assert core.home_plan(bytes(9), zone, z0, W, n) == (3, 8)  # SE: one row and column on
    assert core.home_plan(bytes(9), zone.tolist(), z0, W, n) == (3, 8)


def test_the_world_key_ends_in_the_map_prior_and_map_prior_agrees():
    sc = Scenario(home=True, size=32, density="dense", flood_type="E", ping_rate=0.3)
    bm = map_set_map("validation", 32, "dense", 1)
    w = build.world(sc, bm.map)
    assert w.sensors.key_size == 8 * 8 + 4 + 2
    rng = np.random.default_rng(0)
    seen = set()
    for ep in range(4):
        w.reset(ep, start=tuple(int(v) for v in bm.pairs[ep][:2]))
        while not w.done:
            k = w.key()
            assert len(k) == w.sensors.key_size and k[-2:] == bytes(w.home_plan())
            x, y = w._x, w._y
            assert k[-2:] == map_prior(bm.map.obstacles, bm.map.safe, w.proximity(), (x, y))
            seen.add(k[-2])
            w.step(int(rng.integers(8)) if rng.random() < 0.3 else
                   (k[-2] if k[-2] < 8 else int(rng.integers(8))))
    assert len(seen) >= 4  # several first moves were met
    plain = build.world(Scenario(size=32), bm.map)
    plain.reset(0, start=tuple(int(v) for v in bm.pairs[0][:2]))
    assert len(plain.key()) == 68  # without home: the report's E = (F, S)


def test_following_the_map_prior_gets_home_on_an_unflooded_map():
    bm = map_set_map("validation", 64, "dense", 0)
    w = build.world(Scenario(home=True, size=64, density="dense", flood_type="A",
                             flood_onset=10_000), bm.map)
    for j in range(5):
        w.reset(0, start=tuple(int(v) for v in bm.pairs[j][:2]))
        while not w.done:
            a, _ = w.home_plan()
            assert a != core.NO_WAY
            w.step(a)
        assert w.status.name == "SUCCEEDED"


def test_home_levels_by_hand_and_they_need_home():
    cfg = SensorConfig(window=5, home=True)
    wet = bytearray(25)
    wet[2 * 5 + 1] = 2
    key = observation_key(bytes(wet), (8, 8, 8, 8)) + bytes((7, 2))
    home, near = key_abstraction("home+near", cfg)(key)
    assert home == near + bytes((7, 2, 0xFF))
    home2, compass = key_abstraction("home+compass", cfg)(key)
    assert home2 == home and compass == bytes((7, 2, 8, 1 << 6))
    with pytest.raises(ValueError, match="need the sensor setting home true"):
        key_abstraction("home+near", SensorConfig(window=5))


def test_a_table_with_the_map_prior_fits_only_worlds_with_it(tmp_path):
    from segway_agent.learners import DoubleQLearner, LearnerConfig
    from segway_agent.qtable import QTableError, check_observation, load_learner, \
        observation_meta, save_learner
    cfg = SensorConfig(home=True)
    lr = DoubleQLearner(8, LearnerConfig(backoff="home+near"), seed=0,
                        abstraction=key_abstraction("home+near", cfg))
    k = bytes(cfg.key_size)
    lr.update(k, 6, 1.0, k, True)
    path = tmp_path / "q.npz"
    save_learner(lr, path, observation_meta(cfg), {})
    back, meta = load_learner(path)
    assert back.values(k) == lr.values(k) and meta["observation"]["home"] is True
    check_observation(meta, observation_meta(cfg))
    with pytest.raises(QTableError, match="home: file has True, expected False"):
        check_observation(meta, observation_meta(SensorConfig()))
    # a file without the field (every file before the option) has no map prior
    assert "home" not in observation_meta(SensorConfig())


def test_open_moves_by_hand():
    n = 3  # robot at (1, 1)
    assert core.open_moves(bytes(9), n) == 0xFF
    win = _win(["@.~",
                "...",
                "..."])
    # N (0) free; NE (1) water; NW (7) obstacle; the rest free
    assert core.open_moves(win, n) == 0xFF & ~(1 << 1) & ~(1 << 7)
    squeeze = _win([".@.",
                    "@..",
                    "..."])
    # NW's target is free but both orthogonal cells (N, W) are closed: no squeezing
    assert not core.open_moves(squeeze, n) >> 7 & 1 and not core.open_moves(squeeze, n) & 1
    assert core.open_moves(_win(["@@@", "@.@", "@@@"]), n) == 0


def _small_transfer_table():
    from segway_agent.transfer import TransferConfig, new_transfer_learner, train_transfer
    cfg = TransferConfig(sizes=(16,), densities=("dense",), styles=("blocks",), floods=("A", "E"),
                         blocks=2, maps_per_block=2, iterations=20)
    assert new_transfer_learner(cfg).config.backoff == "home+compass"
    return cfg, train_transfer(cfg).learner


def test_the_shield_is_the_same_on_the_kernel_and_never_takes_a_closed_move():
    from segway_agent.policies import LearnedPolicy
    from segway_agent.transfer import evaluate_maps, map_set
    cfg, lr = _small_transfer_table()
    maps = map_set("validation", 16, "dense", 3)
    for flood in ("A", "E"):
        sc = cfg.scenario.with_(size=16, density="dense", flood_type=flood)
        got = {}
        for shield in (0, 8):
            for kernel in (True, False):
                def make():
                    return LearnedPolicy(lr, memory=8, shield=shield)
                lr.rng.seed(3)
                got[shield, kernel] = evaluate_maps(make, sc, maps, pairs=10, kernel=kernel).to_dict()
            assert got[shield, True] == got[shield, False], (flood, shield)
        assert got[0, True] != got[8, True], flood  # the shield does change what happens
    # the Python path: with the shield, a chosen move is open whenever one is
    sc = cfg.scenario.with_(size=16, density="dense", flood_type="E")
    w = build.world(sc, maps[0].map)
    pol = LearnedPolicy(lr, memory=8, shield=8)
    for j in range(5):
        w.reset(j, start=tuple(int(v) for v in maps[0].pairs[j][:2]))
        pol.reset(w)
        while not w.done:
            k = w.key()
            a = pol.act_key(k)
            ok = core.open_moves(k, 8)
            assert not ok or ok >> a & 1
            w.step(a)


def test_a_transfer_table_records_its_shield_and_is_deployed_with_it(tmp_path):
    from segway_agent.cli.transfer import main as transfer_main
    from segway_agent.policies import deployed_policy
    from segway_agent.qtable import load_learner
    out = tmp_path / "t"
    assert transfer_main(["train", "--out", str(out), "--sizes", "32", "--densities", "sparse",
                          "--styles", "blocks", "--floods", "A", "--blocks", "1",
                          "--maps-per-block", "1", "--iterations", "2"]) == 0
    lr, meta = load_learner(out / "qtable.npz")
    assert meta["observation"]["home"] is True and meta["training"]["deploy"] == {"shield": True}
    assert deployed_policy(lr, meta, 32).shield == 8
    assert transfer_main(["train", "--out", str(tmp_path / "u"), "--sizes", "32", "--densities",
                          "sparse", "--styles", "blocks", "--floods", "A", "--blocks", "1",
                          "--maps-per-block", "1", "--iterations", "2", "--no-shield"]) == 0
    lr2, meta2 = load_learner(tmp_path / "u" / "qtable.npz")
    assert deployed_policy(lr2, meta2, 32).shield == 0
    # a table without the prior cannot read the home levels
    assert transfer_main(["train", "--out", str(tmp_path / "v"), "--home", "false"]) == 2


def test_the_gym_env_observes_the_map_prior_when_asked():
    from gymnasium.utils.env_checker import check_env

    from hazard_sim.env import HazardRelocationEnv as HazardEnv
    env = HazardEnv(size=32, sensors=SensorConfig(home=True))
    obs, info = env.reset(seed=0)
    assert set(obs) == {"proximity", "sonar", "station", "home"}
    assert env.observation_space.contains(obs)
    assert bytes(obs["home"]) == info["key"][-2:]
    check_env(env, skip_render_check=True)
    assert "home" not in HazardEnv(size=32).reset(seed=0)[0]


def _rewrite_meta(src, dst, change):
    """A copy of Q-table file ``src`` with its JSON metadata changed by ``change(meta)``."""
    import json
    import zipfile
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename.startswith("meta"):
                arr = np.load(__import__("io").BytesIO(data), allow_pickle=False)
                meta = json.loads(bytes(arr).decode() if arr.dtype == np.uint8 else str(arr))
                change(meta)
                buf = __import__("io").BytesIO()
                text = json.dumps(meta)
                np.save(buf, np.frombuffer(text.encode(), np.uint8) if arr.dtype == np.uint8
                        else np.array(text))
                data = buf.getvalue()
            zout.writestr(item, data)


@pytest.mark.parametrize("training, words", [
    ({"deploy": None}, "deploy"), ({"deploy": {"shield": "yes"}}, "shield"),
    ({"deploy": {"shield": True, "extra": 1}}, "extra")])
def test_a_bad_deploy_record_is_a_clear_error_not_a_crash(tmp_path, training, words):
    from segway_agent.qtable import QTableError, load_learner
    from segway_agent.transfer import INSURANCE_QTABLE
    bad = tmp_path / "bad.npz"
    _rewrite_meta(INSURANCE_QTABLE, bad, lambda m: m["training"].update(training))
    with pytest.raises((QTableError, ValueError), match=words):
        load_learner(bad)


def test_a_bad_home_field_is_a_clear_error(tmp_path):
    from segway_agent.qtable import QTableError, load_learner
    from segway_agent.transfer import INSURANCE_QTABLE
    bad = tmp_path / "bad.npz"
    _rewrite_meta(INSURANCE_QTABLE, bad, lambda m: m["observation"].update(home="yes"))
    with pytest.raises((QTableError, ValueError), match="home"):
        load_learner(bad)


def test_a_map_prior_table_refuses_keys_without_it():
    from segway_agent.policies import deployed_policy
    from segway_agent.qtable import load_learner
    from segway_agent.transfer import INSURANCE_QTABLE, evaluate_maps, map_set
    lr, meta = load_learner(INSURANCE_QTABLE)
    sc = Scenario(size=32, reward_failure=-0.5, reward_progress=0.05)  # home false
    for kernel in (None, False):  # either path: the policy checks the world it is put on
        with pytest.raises(ValueError, match="observation configuration does not match "
                                             r"\(home: file has True, expected False"):
            evaluate_maps(lambda: deployed_policy(lr, meta, 32), sc,
                          map_set("validation", 32, "sparse", 1), pairs=2, kernel=kernel)


@pytest.mark.parametrize("shield", [True, 1, 2, -1, 2.5])
def test_the_shield_takes_a_window_side_of_three_or_more(shield):
    from segway_agent.learners import DoubleQLearner, LearnerConfig
    from segway_agent.policies import LearnedPolicy
    with pytest.raises(ValueError, match="shield must be"):
        LearnedPolicy(DoubleQLearner(8, LearnerConfig()), shield=shield)


def test_a_window_under_three_cannot_train_with_the_shield():
    from segway_agent.transfer import TransferConfig
    with pytest.raises(ValueError, match="window of at least 3"):
        TransferConfig(scenario=Scenario(home=True, window=2))
    with pytest.raises(ValueError, match="shield must be true or false"):
        TransferConfig(shield="no")


def test_a_cells_score_does_not_depend_on_what_was_scored_before():
    """The learner's tie-breaking RNG is reseeded per cell: a briefly trained table scores the
    same after its RNG was used for something else."""
    from segway_agent.policies import LearnedPolicy
    from segway_agent.transfer import TransferConfig, evaluate_maps, map_set
    _, lr = _small_transfer_table()  # briefly trained: many of its states still tie
    maps = map_set("validation", 16, "dense", 4)
    sc = TransferConfig().scenario.with_(size=16, density="dense", flood_type="A")
    results = []
    for used in (0, 137, 1000):
        for _ in range(used):
            lr.rng.random()
        ev = evaluate_maps(lambda: LearnedPolicy(lr, memory=32, shield=8), sc, maps, pairs=20)
        results.append((ev.successes, ev.mean_ticks, ev.outcomes))
    assert results[0] == results[1] == results[2] and results[0][0] > 0


def test_map_prior_agrees_with_the_world_on_a_map_that_is_not_square():
    from hazard_sim.generator import generate_streets
    from hazard_sim.world import HazardWorld
    g = generate_streets(40, 24, "dense", seed=2)
    assert g.shape == (24, 40)
    w = HazardWorld(g, sensors=SensorConfig(home=True))
    rng = np.random.default_rng(0)
    starts = np.argwhere(~g.obstacles & ~g.safe)[:, ::-1]
    for e in range(6):
        w.reset(e, start=tuple(int(v) for v in starts[rng.integers(len(starts))]))
        while not w.done:
            k = w.key()
            assert k[-2:] == map_prior(g.obstacles, g.safe, w.proximity(), w.agent)
            w.step(int(rng.integers(8)))


# --- recall: the map prior's memory of water ----------------------------------------------

def test_recall_distance_is_the_numpy_field_with_the_seen_cells_closed():
    """core.recall_distance (plain loops, compiled by the kernel) and world.recall_zone (NumPy,
    the engine's and the agent's) give the same numbers; with nothing seen, the static zone."""
    from hazard_sim.world import _padded_zone, recall_zone
    rng = np.random.default_rng(4)
    for size, density in ((32, "sparse"), (32, "dense"), (64, "dense")):
        bm = map_set_map("validation", size, density, 2)
        w = build.world(Scenario(size=size, density=density, home=True, recall=True), bm.map)
        v = w.view()
        free = np.argwhere(~bm.map.obstacles)
        for frac in (0.0, 0.05, 0.3):
            seen = np.zeros(bm.map.shape, bool)
            pick = free[rng.random(len(free)) < frac]
            seen[pick[:, 0], pick[:, 1]] = True
            p = v.pad
            seen_pad = np.zeros((v.height + 2 * p, v.W), np.uint8)
            seen_pad[p:p + v.height, p:p + v.width] = seen
            out = np.empty(len(v.static))
            P = len(v.static)
            core.recall_distance(v.static, seen_pad.ravel(), v.safe, v.W, w._prior._far, out,
                                 np.empty(P, np.int64), 0, np.empty(1), np.empty(1, np.int64))
            ref = recall_zone(bm.map.obstacles, bm.map.safe, seen, p)
            assert np.array_equal(out, ref)
            if frac == 0.0:
                assert np.array_equal(ref, _padded_zone(bm.map.obstacles.tobytes(),
                                                        bm.map.safe.tobytes(), bm.map.shape, p)[0])


def test_the_margin_round_water_seen_is_one_distance_in_numpy_and_compiled():
    """With recall_margin / recall_margin_cost, core.recall_observe's near-water marks and
    core.recall_distance's Dijkstra (compiled by the kernel) give world.recall_zone's numbers
    (NumPy: gridgraph.dilate + weighted_bfs_distance), both ways of running the loops; a
    margin costs moves only near water, never shortens a way, and cost 0 is recall alone."""
    from hazard_sim.gridgraph import dilate
    from hazard_sim.world import recall_zone
    from segway_agent import kernel
    rng = np.random.default_rng(7)
    for size, density in ((32, "sparse"), (32, "dense"), (64, "dense")):
        bm = map_set_map("validation", size, density, 1)
        w = build.world(Scenario(size=size, density=density, home=True, recall=True), bm.map)
        v, p = w.view(), w.view().pad
        free = np.argwhere(~bm.map.obstacles & ~bm.map.safe)
        for frac, margin, cost in ((0.01, 2, 3), (0.03, 4, 3), (0.05, 1, 10), (0.02, 4, 0)):
            seen = np.zeros(bm.map.shape, bool)
            pick = free[rng.random(len(free)) < frac]
            seen[pick[:, 0], pick[:, 1]] = True
            # the marks, as recall_observe makes them from a window at every seen cell's place
            marks = np.zeros((v.height + 2 * p, v.W), np.uint8).ravel()
            n = v.window
            for y, x in pick:
                win = np.zeros(n * n, np.uint8)
                win[(n // 2) * n + n // 2] = 2
                z0 = (y + p - n // 2) * v.W + x + p - n // 2
                core.recall_observe(win, marks, np.zeros(len(marks)), z0, v.W, n, 1.0, margin)
            grid = marks.reshape(v.height + 2 * p, v.W)[p:p + v.height, p:p + v.width]
            assert np.array_equal(grid & 1 > 0, seen)
            assert np.array_equal(grid & 2 > 0, dilate(seen, margin) if margin else seen & False)
            P = len(v.static)
            args = (v.static, marks, v.safe, v.W, w._prior._far)
            scratch = (np.empty(P, np.int64), cost, np.empty(9 * P, np.int64), np.empty(9 * P, np.int64))
            plain, compiled = np.empty(P), np.empty(P)
            core.recall_distance(*args, plain, *scratch)
            kernel._recall_distance(*args, compiled, *scratch)
            ref = recall_zone(bm.map.obstacles, bm.map.safe, seen, p, margin, cost)
            assert np.array_equal(plain, ref) and np.array_equal(compiled, ref)
            alone = recall_zone(bm.map.obstacles, bm.map.safe, seen, p)
            assert (ref >= alone).all()
            if cost == 0:
                assert np.array_equal(ref, alone)
            else:
                assert (ref > alone).any()


def test_recall_margin_needs_recall_and_reaches_the_agents_map_prior():
    with pytest.raises(ValueError, match="recall_margin 4.*need recall true"):
        SensorConfig(home=True, recall_margin=4, recall_margin_cost=3)
    assert "recall_margin" not in SensorConfig(home=True, recall=True).to_dict()
    sc = Scenario(home=True, recall=True, recall_margin=3, recall_margin_cost=4, size=64,
                  density="dense", flood_type="E")
    steps, differs = _agent_prior_against_world(
        sc, {"recall_margin": 0, "recall_margin_cost": 0}, map_set_map("validation", 64, "dense", 0),
        4, margin=3, margin_cost=4)
    assert steps > 100 and differs > 0


def test_recall_remembers_water_out_of_view_and_the_agents_map_prior_agrees():
    """With recall the world's key, and a ROS agent's MapPrior fed each tick's window, agree
    step for step, and differ from the map prior without memory once water seen earlier (now
    out of the window) closes the static way home."""
    from hazard_sim.world import MapPrior
    sc = Scenario(home=True, recall=True, size=64, density="dense", flood_type="A")
    bm = map_set_map("validation", 64, "dense", 0)
    w = build.world(sc, bm.map)
    differs = steps = 0
    for ep in range(6):
        w.reset(ep, start=tuple(int(v) for v in bm.pairs[ep][:2]))
        mp = MapPrior(bm.map.obstacles, bm.map.safe, recall=True)
        mp.observe(w.proximity(), w.agent)
        while not w.done:
            k = w.key()
            assert k[-2:] == mp.key(w.proximity(), w.agent) == bytes(w.home_plan())
            differs += k[-2:] != map_prior(bm.map.obstacles, bm.map.safe, w.proximity(), w.agent)
            w.step(6 if k[-2] == core.NO_WAY else k[-2])
            mp.observe(w.proximity(), w.agent)
            steps += 1
        assert mp.seen.sum() == w._prior.seen.sum()
    assert steps > 200 and differs > 0


def test_recall_needs_the_map_prior():
    with pytest.raises(ValueError, match="recall.*needs home"):
        SensorConfig(recall=True)
    assert "recall" not in SensorConfig(home=True).to_dict()  # files before it stay as they were
    assert SensorConfig(home=True, recall=True).to_dict()["recall"] is True


def test_progress_on_the_prior_is_progress_without_recall_and_differs_with_it():
    """reward_progress_prior reads the distances the map prior reads: the static ones without
    recall (then it equals reward_progress step for step), the ones without the water seen with
    it (then a detour round seen water earns what the static distance would charge)."""
    bm = map_set_map("validation", 64, "dense", 0)

    def rewards(recall, **rw):
        sc = Scenario(size=64, density="dense", flood_type="A", home=True, recall=recall,
                      reward_failure=-0.5, **rw)
        w = build.world(sc, bm.map)
        out = []
        for ep in range(4):
            w.reset(ep, start=tuple(int(v) for v in bm.pairs[ep][:2]))
            while not w.done:
                a = w.key()[-2]
                out.append(w.step(6 if a == core.NO_WAY else a)[0])
        return out

    static = rewards(False, reward_progress=0.1)
    assert rewards(False, reward_progress=0.0, reward_progress_prior=0.1) == static
    # with recall: the same moves (rewards change no key), other progress once water is seen
    on_d = rewards(True, reward_progress=0.1)
    on_p = rewards(True, reward_progress=0.0, reward_progress_prior=0.1)
    assert len(on_d) == len(on_p) and on_d != on_p
