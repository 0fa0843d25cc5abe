"""Learners on small MDPs with known answers."""

import numpy as np
import pytest

from segway_agent.learners import (DoubleQLearner, EpsilonSchedule, LearnerConfig, QLearner,
                                   make_learner)

LEFT, RIGHT = 0, 1


def run_chain(learner, n=6, episodes=400, max_steps=50):
    """States 0..n-1, start 0; RIGHT moves right, LEFT moves left (clipped); reaching n-1 ends
    the episode with reward 1."""
    for _ in range(episodes):
        s = 0
        for _ in range(max_steps):
            a = learner.act(s)
            s2 = min(n - 1, s + 1) if a == RIGHT else max(0, s - 1)
            done = s2 == n - 1
            learner.update(s, a, 1.0 if done else 0.0, s2, done)
            s = s2
            if done:
                break
        learner.end_episode()


@pytest.mark.parametrize("cls", [QLearner, DoubleQLearner])
@pytest.mark.parametrize("rule", ["random", "alternate"])
def test_chain_converges_to_optimal_policy_and_values(cls, rule):
    cfg = LearnerConfig(alpha=0.5, gamma=0.9, update_rule=rule,
                        epsilon=EpsilonSchedule(start=1.0, decay=0.99, floor=0.1))
    learner = cls(2, cfg, seed=1)
    run_chain(learner, episodes=600)
    for s in range(5):
        assert learner.greedy(s) == RIGHT
        v = learner.values(s)[RIGHT] / learner.n_tables  # Double-Q: QA + QB
        assert v == pytest.approx(0.9 ** (4 - s), abs=0.02)


def maximization_bias(cls, runs=200, episodes=300, n_b=10, seed=0, epsilon=0.1):
    """Sutton & Barto, Example 6.7 (Figure 6.5: alpha 0.1, epsilon 0.1, gamma 1): state A has
    TWO actions, LEFT (0) to B with reward 0 and RIGHT (1) to the end with 0; B has ``n_b``
    actions, all ending with reward ~ N(-0.1, 1). The learner sees per-state action sets
    (``action_count``), so exploration in A picks LEFT half the time, as in the book. The true
    value of LEFT is -0.1; optimal: never LEFT, i.e. 5 % LEFT under epsilon-greedy. Returns the
    share of LEFT from A per episode, averaged over runs, and the mean final Q(A, LEFT)."""
    rng = np.random.default_rng(seed)
    left = np.zeros(episodes)
    q_left = []
    count = (lambda s: 2 if s == "A" else n_b)
    for run in range(runs):
        cfg = LearnerConfig(alpha=0.1, gamma=1.0, epsilon=EpsilonSchedule(epsilon, 1.0, epsilon))
        learner = cls(n_b, cfg, seed=run, action_count=count)
        for ep in range(episodes):
            a = learner.act("A")
            assert a in (LEFT, RIGHT)
            left[ep] += a == LEFT
            if a == RIGHT:
                learner.update("A", RIGHT, 0.0, "end", True)
            else:
                learner.update("A", LEFT, 0.0, "B", False)
                b = learner.act("B")
                learner.update("B", b, float(rng.normal(-0.1, 1.0)), "end", True)
            learner.end_episode()
        q_left.append(learner.values("A")[LEFT] / learner.n_tables)
    return left / runs, float(np.mean(q_left))


def test_double_q_removes_maximization_bias():
    """Figure 6.5's finding: Q-learning takes LEFT much more often than RIGHT at first and
    always well above the 5 % epsilon-greedy minimum; Double-Q is nearly unaffected. Measured
    here (1000 runs, see the README): Q-learning 86 % LEFT in episodes 1-50, 13 % in 201-300;
    Double-Q 29 % and 7 %."""
    q_left, _ = maximization_bias(QLearner, runs=300)
    dq_left, _ = maximization_bias(DoubleQLearner, runs=300)
    assert q_left[:50].mean() > 0.6                # lured left: far above the 50 % of a coin
    assert dq_left[:50].mean() < q_left[:50].mean() - 0.3
    assert q_left[200:].mean() > 0.09              # still well above 5 % after 200 episodes
    assert 0.04 < dq_left[200:].mean() < 0.1       # Double-Q near the 5 % optimum
    assert q_left[200:].mean() > dq_left[200:].mean() + 0.03


def test_action_sets_restrict_exploration_greedy_and_bootstrap():
    count = (lambda s: 2 if s == "A" else 5)
    for cls in (QLearner, DoubleQLearner):
        lr = cls(5, LearnerConfig(epsilon=EpsilonSchedule(1.0, 1.0, 1.0)), seed=0,
                 action_count=count)
        assert {lr.act("A") for _ in range(200)} == {0, 1}
        assert {lr.act("B") for _ in range(200)} == {0, 1, 2, 3, 4}
        for t in range(lr.n_tables):
            lr.tables[t]["A"] = [0.0, 0.0, 9.0, 9.0, 9.0]  # values of actions A does not have
        assert len(lr.values("A")) == 2 and lr.greedy("A") in (0, 1)
        lr.update("s", 0, 0.0, "A", False)  # the bootstrap reads only A's two actions
        assert lr.tables[0].get("s", [0.0])[0] == 0.0 and lr.tables[-1].get("s", [0.0])[0] == 0.0


def test_double_q_overestimates_less_on_noisy_rewards():
    """Behaving at random (epsilon 1: LEFT half the time in A), both update Q(A, LEFT) often.
    Q-learning's target max_b Q(B, b) is biased upwards by the reward noise; Double-Q's is not.
    True value: -0.1."""
    _, q_est = maximization_bias(QLearner, runs=40, episodes=4000, epsilon=1.0)
    _, dq_est = maximization_bias(DoubleQLearner, runs=40, episodes=4000, epsilon=1.0)
    assert q_est > 0.1               # overestimated: well above zero, though the truth is -0.1
    assert abs(dq_est - (-0.1)) < 0.06
    assert q_est - dq_est > 0.25


def test_double_q_update_rule_exact():
    cfg = LearnerConfig(alpha=1.0, gamma=0.5, update_rule="alternate")
    dq = DoubleQLearner(2, cfg, seed=0)
    dq.tables[0]["s2"] = [1.0, 0.0]
    dq.tables[1]["s2"] = [3.0, 10.0]
    dq.update("s", 0, 0.0, "s2", False)      # QA(s,0) <- 0 + 0.5 * QB(s2, argmax QA(s2)=0) = 1.5
    dq.update("s", 1, 0.0, "s2", False)      # QB(s,1) <- 0 + 0.5 * QA(s2, argmax QB(s2)=1) = 0.0
    dq.update("s", 1, 2.0, "s2", True)       # QA(s,1) <- 2 (terminal: no bootstrap)
    assert dq.tables[0]["s"] == [1.5, 2.0]
    assert dq.tables[1]["s"] == [0.0, 0.0]
    assert dq.values("s") == [1.5, 2.0]


def test_q_update_rule_exact_and_bounded_variant():
    q = QLearner(2, LearnerConfig(alpha=0.5, gamma=0.9), seed=0)
    q.tables[0]["s2"] = [0.2, 0.6]
    err = q.update("s", 1, 0.1, "s2", False)
    assert err == pytest.approx(0.1 + 0.9 * 0.6)
    assert q.tables[0]["s"][1] == pytest.approx(0.5 * (0.1 + 0.54))
    b = QLearner(2, LearnerConfig(alpha=0.5, gamma=0.9, bounded=True), seed=0)
    b.tables[0]["s"] = [0.0, 0.8]
    b.update("s", 1, 1.0, "t", True)
    assert b.tables[0]["s"][1] == pytest.approx(0.8 + 0.5 * (1.0 - 0.8) * (1 - 0.8))
    for _ in range(200):  # the bounded variant keeps Q below 1 with rewards in [0, 1]
        b.update("s", 1, 1.0, "t", True)
        assert b.tables[0]["s"][1] < 1.0


def test_ties_are_broken_at_random_and_seeded():
    picks = {QLearner(8, seed=s).greedy("new") for s in range(40)}
    assert len(picks) >= 6, "fresh states must not always pick action 0"
    l1, l2 = QLearner(8, seed=5), QLearner(8, seed=5)
    assert [l1.act("x") for _ in range(50)] == [l2.act("x") for _ in range(50)]


def test_lookups_do_not_grow_the_table():
    dq = DoubleQLearner(4)
    dq.act("unseen")
    dq.values("unseen")
    assert dq.n_states == 0
    dq.update("s", 0, 1.0, "unseen2", False)
    assert dq.n_states == 1


def test_epsilon_schedule_and_visit_alpha():
    sch = EpsilonSchedule(start=1.0, decay=0.5, floor=0.1)
    lr = QLearner(2, LearnerConfig(epsilon=sch), seed=0)
    for want in [1.0, 0.5, 0.25, 0.125, 0.1, 0.1]:  # max(floor, start * decay**k)
        assert lr.epsilon == pytest.approx(want)
        lr.end_episode()
    step = QLearner(2, LearnerConfig(epsilon=EpsilonSchedule(1.0, 0.5, 0.0, "step")), seed=0)
    step.act("s")
    step.act("s")
    assert step.epsilon == 0.25 and step.episodes == 0
    v = QLearner(1, LearnerConfig(alpha=1.0, alpha_visits=1.0), seed=0)
    for k, r in enumerate([1.0, 3.0, 5.0], start=1):
        v.update("s", 0, r, "t", True)
    assert v.tables[0]["s"][0] == pytest.approx(3.0)  # alpha = 1/n: the running mean


@pytest.mark.parametrize("kwargs, match", [
    (dict(alpha=0), "alpha must be in"), (dict(gamma=1.5), "gamma"),
    (dict(update_rule="coin"), "update_rule"), (dict(alpha_visits=-1), "alpha_visits"),
])
def test_bad_learner_config(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LearnerConfig(**kwargs)


def test_bad_epsilon_and_learner_names():
    with pytest.raises(ValueError, match="epsilon decay"):
        EpsilonSchedule(decay=0)
    with pytest.raises(ValueError, match="learner must be one of"):
        make_learner("sarsa", 8)
    with pytest.raises(ValueError, match=r"unknown learner parameter\(s\) \['alfa'\]"):
        LearnerConfig.from_dict({"alfa": 0.1})
