"""Tabular Q-learning and Double Q-learning with dynamic Q-tables.

Both learners are generic: a state is any hashable value (the hazard world's 84-byte observation
key, an int on a toy MDP), and there are ``n_actions`` actions. A Q-table is a dict that grows as
states are *updated* (the report's "dynamic Q-table"); looking up an unseen state reads
``q_init`` for every action and stores nothing.

Double Q-learning (van Hasselt 2010, "Double Q-learning", NIPS), as implemented here
-----------------------------------------------------------------------------------
Two tables ``QA`` and ``QB``. For a transition ``(s, a, r, s', terminal)``, pick the table to
update (``update_rule="random"``: a fair coin, as in van Hasselt's Algorithm 1;
``"alternate"``: A, B, A, B, ..., the report's "interleaved"). Updating ``QA``::

    a* = argmax_a' QA(s', a')                       (ties broken at random)
    target = r                        if terminal
           = r + gamma * QB(s', a*)   otherwise
    QA(s, a) += alpha * (target - QA(s, a))

and symmetrically for ``QB``. The table being updated *selects* the action at ``s'`` and the
other table *evaluates* it; that decoupling is what removes Q-learning's maximisation bias.
The report's equations 1-2 write ``arg max_{a*} Q^u(s', a*)`` where the *value* ``Q^u(s', a*)``
is meant (an arg max is an action, not a number) and leave out ``gamma``; this module follows
van Hasselt instead, with ``gamma`` as a parameter (``gamma = 1`` gives the report's literal
undiscounted form). The behaviour policy is epsilon-greedy on ``QA + QB``.

Bounded ("boundary") variant, the report's eq. 3 (``bounded=True``): the TD step is scaled by
``1 - Q(s, a)``::

    td = alpha * (target - Q(s, a));  td *= (1 - Q(s, a));  Q(s, a) += td

so with rewards in [0, 1] and ``Q`` starting in [0, 1), upward steps shrink as ``Q`` nears 1.

Q-learning (Watkins): one table, ``target = r + gamma * max_a' Q(s', a')``; the baseline whose
maximisation bias Double Q-learning fixes.

Truncated episodes (a time limit) are not terminal: pass ``terminal=False`` and the learner
bootstraps from ``s'`` as usual. Terminal transitions bootstrap nothing.

Exploration and learning rate
-----------------------------
``EpsilonSchedule``: ``epsilon_k = max(floor, start * decay**k)`` after ``k`` decays; the report
decrements epsilon "after each iteration of the algorithm by a decay factor", and here one
iteration is an episode (``decay_every="episode"``, call ``end_episode()``), or a step
(``"step"``). The learning rate is ``alpha`` (constant) or, with ``alpha_visits=omega``,
``alpha / n(s, a)**omega`` where ``n`` counts the updates of that table entry (van Hasselt used
``1 / n**0.8``). Random numbers come from ``random.Random(seed)``: seeded, fast, and the same on
every machine.
"""

from __future__ import annotations

import math
import random
from operator import add
from dataclasses import asdict, dataclass, field
from typing import Hashable

from hazard_sim.config import check_known

State = Hashable
UPDATE_RULES = ("random", "alternate")


def _opt(default, help: str, **extra):
    """A learner setting: its default and the help text the command-line tools show."""
    return field(default=default, metadata={"help": help, **extra})


@dataclass(frozen=True)
class EpsilonSchedule:
    """start, floor in [0, 1]; decay in (0, 1]; decay_every ``episode`` or ``step``."""

    start: float = _opt(1.0, "epsilon at the start, in [0, 1]")
    decay: float = _opt(0.999, "epsilon factor per decay, in (0, 1]")
    floor: float = _opt(0.05, "lowest epsilon, in [0, 1]")
    decay_every: str = _opt("episode", "when epsilon decays", choices=("episode", "step"))

    def __post_init__(self) -> None:
        if not 0.0 <= self.start <= 1.0:
            raise ValueError(f"epsilon start must be in [0, 1], got {self.start!r}")
        if not 0.0 <= self.floor <= 1.0:
            raise ValueError(f"epsilon floor must be in [0, 1], got {self.floor!r}")
        if not 0.0 < self.decay <= 1.0:
            raise ValueError(f"epsilon decay must be in (0, 1], got {self.decay!r}")
        if self.decay_every not in ("episode", "step"):
            raise ValueError(f"decay_every must be 'episode' or 'step', got {self.decay_every!r}")

    def value(self, k: int) -> float:
        """Epsilon after ``k`` decays."""
        return max(self.floor, self.start * self.decay ** k)


@dataclass(frozen=True)
class LearnerConfig:
    """Hyperparameters shared by both learners (saved with the Q-tables).

    alpha: learning rate (0, 1]. alpha_visits: omega >= 0 for ``alpha / n**omega`` (0 = constant).
    gamma: discount [0, 1]. q_init: initial value of every entry. bounded: the report's eq. 3.
    update_rule: Double-Q's table choice, ``random`` (coin) or ``alternate``.
    """

    alpha: float = _opt(0.2, "learning rate, in (0, 1]")
    alpha_visits: float = _opt(0.0, "omega >= 0 for alpha / n(s,a)**omega (0: constant alpha)")
    gamma: float = _opt(0.95, "discount, in [0, 1]")
    q_init: float = _opt(0.0, "initial value of every Q entry")
    bounded: bool = _opt(False, "the report's bounded TD step (eq. 3)")
    update_rule: str = _opt("random", "Double-Q table choice: a coin (van Hasselt) or alternate "
                            "(the report's interleaving)", choices=UPDATE_RULES)
    epsilon: EpsilonSchedule = _opt(EpsilonSchedule(), "exploration schedule", prefix="eps")

    def __post_init__(self) -> None:
        if isinstance(self.epsilon, dict):
            object.__setattr__(self, "epsilon", EpsilonSchedule(**self.epsilon))
        if not 0.0 < self.alpha <= 1.0:
            raise ValueError(f"alpha must be in (0, 1], got {self.alpha!r}")
        if not (self.alpha_visits >= 0.0 and math.isfinite(self.alpha_visits)):
            raise ValueError(f"alpha_visits must be >= 0, got {self.alpha_visits!r}")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {self.gamma!r}")
        if not math.isfinite(self.q_init):
            raise ValueError(f"q_init must be finite, got {self.q_init!r}")
        if self.update_rule not in UPDATE_RULES:
            raise ValueError(f"update_rule must be one of {UPDATE_RULES}, got {self.update_rule!r}")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "LearnerConfig":
        check_known(cls, data, "learner parameter")
        return cls(**data)


class TabularLearner:
    """What both learners share: the tables, epsilon-greedy, tie-breaking, counters."""

    kind = "abstract"
    n_tables = 1

    def __init__(self, n_actions: int, config: LearnerConfig | None = None, seed: int | None = 0):
        if not isinstance(n_actions, int) or n_actions < 1:
            raise ValueError(f"n_actions must be an int >= 1, got {n_actions!r}")
        self.n_actions = n_actions
        self.config = config if config is not None else LearnerConfig()
        self.rng = random.Random(seed)
        self.tables: list[dict] = [{} for _ in range(self.n_tables)]
        self.visits: list[dict] = [{} for _ in range(self.n_tables)]
        self.epsilon = self.config.epsilon.start
        self.decays = 0
        self.episodes = 0
        self.updates = 0
        self._zero = (float(self.config.q_init),) * n_actions
        self._alpha_const = self.config.alpha if self.config.alpha_visits == 0.0 else None
        self._bounded = self.config.bounded

    # --- values and actions ------------------------------------------------------------------
    def values(self, state: State) -> list[float]:
        """The action values the behaviour policy is greedy on (Double-Q: ``QA + QB``)."""
        raise NotImplementedError

    def _argmax(self, q) -> int:
        """Index of the largest value, ties broken uniformly at random (seeded)."""
        m = max(q)
        if q.count(m) == 1:  # the common case: no list built
            return q.index(m)
        best = [i for i, v in enumerate(q) if v == m]
        return best[int(self.rng.random() * len(best))]

    def greedy(self, state: State) -> int:
        return self._argmax(self.values(state))

    def act(self, state: State, explore: bool = True) -> int:
        """Epsilon-greedy action (``explore=False``: greedy)."""
        if explore:
            if self.config.epsilon.decay_every == "step":
                self._decay()
            if self.rng.random() < self.epsilon:
                return int(self.rng.random() * self.n_actions)
        return self._argmax(self.values(state))

    def _decay(self) -> None:
        self.decays += 1
        eps = self.config.epsilon
        self.epsilon = max(eps.floor, self.epsilon * eps.decay)

    def end_episode(self) -> None:
        """Count an episode and decay epsilon when it decays per episode."""
        self.episodes += 1
        if self.config.epsilon.decay_every == "episode":
            self._decay()

    def _alpha(self, t: int, state: State, action: int) -> float:
        omega = self.config.alpha_visits
        if omega == 0.0:
            return self.config.alpha
        counts = self.visits[t].get(state)
        if counts is None:
            counts = self.visits[t][state] = [0] * self.n_actions
        counts[action] += 1
        return self.config.alpha / counts[action] ** omega

    def update(self, s: State, a: int, r: float, s2: State, terminal: bool) -> float:
        """Learn from one transition; returns the TD error (target - Q before the update)."""
        raise NotImplementedError

    def _apply(self, t: int, s: State, a: int, target: float) -> float:
        row = self.tables[t].get(s)
        if row is None:
            row = self.tables[t][s] = list(self._zero)
        q = row[a]
        err = target - q
        step = (self._alpha_const if self._alpha_const is not None else self._alpha(t, s, a)) * err
        if self._bounded:
            step *= 1.0 - q
        row[a] = q + step
        self.updates += 1
        return err

    # --- introspection -----------------------------------------------------------------------
    @property
    def n_states(self) -> int:
        """Distinct states in the tables (the union over tables)."""
        if self.n_tables == 1:
            return len(self.tables[0])
        return len(self.tables[0].keys() | self.tables[1].keys())

    def stats(self) -> dict:
        return {"episodes": self.episodes, "updates": self.updates, "decays": self.decays,
                "epsilon": self.epsilon, "states": self.n_states}


class QLearner(TabularLearner):
    """Watkins' Q-learning: one table, target ``r + gamma * max Q(s', .)``."""

    kind = "q"
    n_tables = 1

    def values(self, state: State):
        return self.tables[0].get(state, self._zero)

    def update(self, s, a, r, s2, terminal):
        if terminal:
            target = r
        else:
            target = r + self.config.gamma * max(self.tables[0].get(s2, self._zero))
        return self._apply(0, s, a, target)


class DoubleQLearner(TabularLearner):
    """Double Q-learning (van Hasselt 2010); see the module docstring for the exact rule."""

    kind = "double_q"
    n_tables = 2

    def __init__(self, n_actions: int, config: LearnerConfig | None = None, seed: int | None = 0):
        super().__init__(n_actions, config, seed)
        self._next_table = 0
        self._coin = self.config.update_rule == "random"

    def values(self, state: State):
        qa = self.tables[0].get(state, self._zero)
        qb = self.tables[1].get(state, self._zero)
        return list(map(add, qa, qb))

    def update(self, s, a, r, s2, terminal):
        if self._coin:
            t = 0 if self.rng.random() < 0.5 else 1
        else:
            t = self._next_table
            self._next_table = 1 - t
        if terminal:
            target = r
        else:
            upd = self.tables[t].get(s2, self._zero)
            other = self.tables[1 - t].get(s2, self._zero)
            target = r + self.config.gamma * other[self._argmax(upd)]
        return self._apply(t, s, a, target)


LEARNERS = {"double_q": DoubleQLearner, "q": QLearner}


def make_learner(kind: str, n_actions: int, config: LearnerConfig | None = None,
                 seed: int | None = 0) -> TabularLearner:
    if kind not in LEARNERS:
        raise ValueError(f"learner must be one of {sorted(LEARNERS)}, got {kind!r}")
    return LEARNERS[kind](n_actions, config, seed)
