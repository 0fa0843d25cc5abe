"""Tabular Q-learning and Double Q-learning with dynamic Q-tables.

Both learners are generic: a state is any hashable value (the hazard world's 72-byte observation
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

Back-off levels (``backoff``): generalisation that is still Double Q-learning
------------------------------------------------------------------------------
An exact observation key that was never updated reads ``q_init`` for every action, so the greedy
policy picks at random there. With ``backoff`` the learner also keeps tables for coarser keys,
given by an *abstraction* (a callable ``state -> (coarser, ..., coarsest)`` the caller supplies;
:func:`hazard_sim.sensors.key_abstraction` for the hazard world). Each estimator (``QA``, ``QB``;
Q-learning's ``Q``) is then a back-off table: ``Q_X(s)`` is the row of the finest level whose
key of ``s`` is in ``X``'s table at that level, else ``q_init``. The rule is unchanged, applied to
these estimators: the coin picks ``X``, ``a* = argmax Q_X(s')``, ``target = r + gamma *
Q_Y(s', a*)`` (``r`` on terminal transitions), and every level's entry of ``X`` at ``s`` moves
toward that one target by ``alpha``. A level's row is created (first update) as a copy of the
row the estimator read at the next coarser level, so a new fine key starts from what the coarse
key has learned rather than from ``q_init``. With ``backoff="none"`` there is one level and the
learner is exactly the tabular one. ``tables`` holds every level's tables, level-major:
``tables[level * n_tables + X]``.

Per-state action sets (``action_count``): an optional callable ``state -> k`` restricting the
actions of a state to ``0 .. k-1`` (exploration, the greedy choice and the bootstrap max / arg max
all use only those), as Sutton & Barto's Example 6.7 needs (two actions in A, many in B).

The episode loop
----------------
:meth:`TabularLearner.run_episode` plays and learns one whole episode from two callables,
``step(a) -> (reward, terminated, truncated)`` and ``key() -> state``, with :meth:`act` and
:meth:`update`: the readable reference. Its one fast path is the compiled kernel
(:mod:`segway_agent.kernel`), which draws the same random numbers in the same order and is
tested against this loop.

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
from dataclasses import asdict, dataclass, field, fields
from typing import Callable, Hashable, Sequence

from hazard_sim.config import check_known
from hazard_sim.scenario import Setting
from hazard_sim.sensors import KEY_LEVEL_CHOICES

State = Hashable
UPDATE_RULES = ("random", "alternate")
# back-off levels for the hazard world's key (what each means: hazard_sim.sensors.key_abstraction)
BACKOFF = ("none",) + KEY_LEVEL_CHOICES


def backoff_levels(backoff: str) -> int:
    """Number of levels, the exact key included (``none``: 1)."""
    return 1 if backoff == "none" else 1 + len(backoff.split("+"))


def _opt(name: str, default, help: str, train=None, why: str = "", **range_):
    """A learner setting: a dataclass field carrying its declaration (a
    :class:`~hazard_sim.scenario.Setting` named as its command-line option: ``eps_decay`` for
    the epsilon schedule's ``decay``). ``train``: the training tools' default where it differs
    from the learner's own, and ``why``."""
    setting = Setting(name=name, kind=type(default), default=default, help=help, group="learner",
                      tools=(("train", train, why),) if train is not None else (), **range_)
    # "declaration", not "setting": a document's learner fields keep their plain JSON types and
    # the dataclass's messages (hazard_sim.schemas reads "setting" as a scenario declaration)
    meta: dict = {"declaration": setting}
    if setting.choices:
        meta["choices"] = setting.choices
    return field(default=default, metadata=meta)


def _check(config) -> None:
    """Every field of ``config`` against its declaration (``ValueError`` naming it)."""
    for f in fields(config):
        s = f.metadata.get("declaration")
        if s is not None:
            s.check(getattr(config, f.name), s.name.replace("eps_", "epsilon "))


@dataclass(frozen=True)
class EpsilonSchedule:
    """start, floor in [0, 1]; decay in (0, 1]; decay_every ``episode`` or ``step``."""

    start: float = _opt("eps_start", 1.0, "epsilon at the start", low=0.0, high=1.0)
    decay: float = _opt("eps_decay", 0.999, "epsilon factor per decay", low=0.0, high=1.0,
                        low_open=True, train=0.995,
                        why="the training tools' global default (--settings none), kept so every "
                            "committed result regenerates: they decay once per episode, ten per "
                            "iteration, and 0.995 reaches the 0.05 floor after about 600 "
                            "episodes (60 iterations), 0.999 after about 3000")
    floor: float = _opt("eps_floor", 0.05, "lowest epsilon", low=0.0, high=1.0)
    decay_every: str = _opt("eps_decay_every", "episode", "when epsilon decays",
                            choices=("episode", "step"))

    def __post_init__(self) -> None:
        _check(self)


@dataclass(frozen=True)
class LearnerConfig:
    """Hyperparameters shared by both learners (saved with the Q-tables).

    alpha: learning rate (0, 1]. alpha_visits: omega >= 0 for ``alpha / n**omega`` (0 = constant).
    gamma: discount [0, 1]. q_init: initial value of every entry. bounded: the report's eq. 3.
    update_rule: Double-Q's table choice, ``random`` (coin) or ``alternate``.
    backoff: back-off levels (see the module docstring; ``none`` = plain tabular).

    The defaults, ranges and help of every field are declared here, once (each field's
    ``Setting``, :data:`LEARNER_SETTINGS`): ``LearnerConfig()`` is the plain tabular learner of
    any MDP; :data:`DEFAULT_LEARNER` is the same declarations with the training tools' defaults
    (``Setting.tools``, each with its reason); a settings file (``data/tuned-settings.json``) is
    searched data that ``train`` and ``benchmark`` apply over them per cell, not a default.
    """

    alpha: float = _opt("alpha", 0.2, "learning rate", low=0.0, high=1.0, low_open=True)
    alpha_visits: float = _opt("alpha_visits", 0.0, "omega for alpha / n(s,a)**omega", low=0.0,
                               zero="constant alpha")
    gamma: float = _opt("gamma", 0.95, "discount", low=0.0, high=1.0)
    q_init: float = _opt("q_init", 0.0, "initial value of every Q entry")
    bounded: bool = _opt("bounded", False, "the report's bounded TD step (eq. 3)")
    update_rule: str = _opt("update_rule", "random", "Double-Q table choice: a coin (van "
                            "Hasselt) or alternate (the report's interleaving)",
                            choices=UPDATE_RULES)
    backoff: str = _opt("backoff", "none", "back-off levels: coarser keys learned by the same "
                        "rule and read where the exact key is unknown (none; near: 3x3 cells + "
                        "water directions; layout: the window's obstacles + near; layout+near: "
                        "both; route: near + west-open rows + sonar bins, made to carry across "
                        "maps; route+near; plan: near + a local plan west in the window + sonar "
                        "bins; plan+near; plan+heading: heading = the plan + water only)",
                        choices=BACKOFF, train="near",
                        why="most exact keys of an evaluation episode were never updated; near "
                            "reads the coarse 3x3 key there (docs/learning.md). It needs the "
                            "hazard world's key abstraction, which a plain tabular learner on "
                            "another MDP has not")
    epsilon: EpsilonSchedule = field(default=EpsilonSchedule(),
                                     metadata={"help": "exploration schedule", "prefix": "eps"})

    def __post_init__(self) -> None:
        if isinstance(self.epsilon, dict):
            object.__setattr__(self, "epsilon", EpsilonSchedule(**self.epsilon))
        _check(self)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "LearnerConfig":
        check_known(cls, data, "learner parameter")
        return cls(**data)


def _settings(cls=None) -> dict[str, Setting]:
    out: dict[str, Setting] = {}
    for f in fields(cls or LearnerConfig):
        if "declaration" in f.metadata:
            out[f.metadata["declaration"].name] = f.metadata["declaration"]
        else:  # the nested epsilon schedule
            out.update(_settings(type(f.default)))
    return out


#: Every learner setting by its command-line name (``alpha``, ``eps_decay``, ...).
LEARNER_SETTINGS: dict[str, Setting] = _settings()


def learner_defaults(tool: str = "") -> LearnerConfig:
    """The config of the declared defaults for ``tool`` (``Setting.default_for``): ``""`` the
    plain learner's (``LearnerConfig()``), ``"train"`` the training tools' (``DEFAULT_LEARNER``)."""
    eps = {f.name: f.metadata["declaration"].default_for(tool) for f in fields(EpsilonSchedule)}
    top = {f.name: f.metadata["declaration"].default_for(tool) for f in fields(LearnerConfig)
           if "declaration" in f.metadata}
    return LearnerConfig(**top, epsilon=EpsilonSchedule(**eps))


#: The training tools' learner (train, benchmark, tune, flood_speed, premise; --settings none):
#: the declarations above with their ``train`` defaults, nothing typed again.
DEFAULT_LEARNER = learner_defaults("train")


class TabularLearner:
    """What both learners share: the (back-off) tables, epsilon-greedy, tie-breaking, counters,
    and the episode loop."""

    kind = "abstract"
    n_tables = 1  # estimators (Double-Q: 2)

    def __init__(self, n_actions: int, config: LearnerConfig | None = None, seed: int | None = 0,
                 abstraction: Callable[[State], tuple] | None = None,
                 action_count: Callable[[State], int] | None = None):
        if not isinstance(n_actions, int) or n_actions < 1:
            raise ValueError(f"n_actions must be an int >= 1, got {n_actions!r}")
        self.n_actions = n_actions
        self.config = config if config is not None else LearnerConfig()
        self.n_levels = backoff_levels(self.config.backoff)
        if self.n_levels > 1 and abstraction is None:
            raise ValueError(f"backoff {self.config.backoff!r} needs an abstraction (a callable "
                             f"state -> tuple of {self.n_levels - 1} coarser states)")
        self.abstraction = abstraction if self.n_levels > 1 else None
        self.action_count = action_count
        self.rng = random.Random(seed)
        self._pending: Callable[[], None] | None = None
        self.tables_version = 0
        self.tables = [{} for _ in range(self.n_tables * self.n_levels)]
        self.visits: list[dict] = [{} for _ in range(self.n_tables * self.n_levels)]
        self.epsilon = self.config.epsilon.start
        self.decays = 0
        self.episodes = 0
        self.updates = 0
        self._next_table = 0
        self._zero = (float(self.config.q_init),) * n_actions
        self._alpha_const = self.config.alpha if self.config.alpha_visits == 0.0 else None
        self._bounded = self.config.bounded

    # --- the tables ----------------------------------------------------------------------------
    @property
    def tables(self) -> list[dict]:
        """Every level's tables, level-major: ``tables[level * n_tables + X]`` maps a state to
        its row of ``n_actions`` values (the compiled kernel fills them on first access after a
        kernel run)."""
        if self._pending is not None:
            fill, self._pending = self._pending, None
            fill()
        return self._tables

    @tables.setter
    def tables(self, value: list[dict]) -> None:
        self._pending = None
        self._tables = value
        self.tables_version += 1

    def defer_tables(self, fill: Callable[[], None]) -> None:
        """Let ``fill()`` set :attr:`tables` when they are first read (the kernel's copy)."""
        self._pending = fill

    # --- levels --------------------------------------------------------------------------------
    def level_keys(self, state: State) -> tuple:
        """``(state, coarser, ..., coarsest)``: the key of ``state`` at every level."""
        if self.abstraction is None:
            return (state,)
        return (state, *self.abstraction(state))

    def estimator(self, e: int) -> list[dict]:
        """Estimator ``e``'s tables, finest level first."""
        return self.tables[e::self.n_tables]

    def _row(self, e: int, ks: tuple):
        """Estimator ``e``'s row for the level keys ``ks``: the finest level that has it."""
        for tab, k in zip(self.tables[e::self.n_tables], ks):
            row = tab.get(k)
            if row is not None:
                return row
        return self._zero

    def level_of(self, state: State) -> int:
        """The level whose values the policy reads at ``state`` (``n_levels`` if none has it)."""
        ks = self.level_keys(state)
        nt = self.n_tables
        for lv, k in enumerate(ks):
            if any(k in self.tables[lv * nt + e] for e in range(nt)):
                return lv
        return self.n_levels

    # --- values and actions ------------------------------------------------------------------
    def values(self, state: State) -> list[float]:
        """The action values the behaviour policy is greedy on (Double-Q: ``QA + QB``), over the
        state's actions (all ``n_actions`` unless ``action_count`` says fewer)."""
        raise NotImplementedError

    def _n(self, state: State) -> int:
        return self.n_actions if self.action_count is None else self.action_count(state)

    def _argmax(self, q) -> int:
        """Index of the largest value, ties broken uniformly at random (seeded)."""
        m = max(q)
        if q.count(m) == 1:  # the common case: no list built
            return q.index(m)
        best = [i for i, v in enumerate(q) if v == m]
        return best[int(self.rng.random() * len(best))]

    def argmax(self, q) -> int:
        """Index of the largest of the values ``q``, ties broken at random with this learner's
        RNG, as :meth:`act` breaks them (for policies that change the values first)."""
        return self._argmax(q)

    def greedy(self, state: State) -> int:
        return self._argmax(self.values(state))

    def act(self, state: State, explore: bool = True) -> int:
        """Epsilon-greedy action (``explore=False``: greedy)."""
        if explore:
            if self.config.epsilon.decay_every == "step":
                self._decay()
            if self.rng.random() < self.epsilon:
                return int(self.rng.random() * self._n(state))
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
        try:
            return self.config.alpha / counts[action] ** omega
        except OverflowError:  # n**omega beyond the largest float: the step is 0 to the last bit
            return 0.0

    def update(self, s: State, a: int, r: float, s2: State, terminal: bool) -> float:
        """Learn from one transition; returns the TD error (target - Q before the update) at the
        finest level."""
        raise NotImplementedError

    def _apply(self, e: int, ks: tuple, a: int, target: float) -> float:
        """Move estimator ``e``'s entry ``(s, a)`` toward ``target`` at every level."""
        nt = self.n_tables
        rows = []
        parent: Sequence[float] = self._zero
        for lv in range(len(ks) - 1, -1, -1):  # coarsest first: a new row copies its parent
            tab = self.tables[lv * nt + e]
            row = tab.get(ks[lv])
            if row is None:
                row = tab[ks[lv]] = list(parent)
            rows.append((lv, row))
            parent = row
        err0 = 0.0
        for lv, row in rows:
            q = row[a]
            err = target - q
            step = (self._alpha_const if self._alpha_const is not None
                    else self._alpha(lv * nt + e, ks[lv], a)) * err
            if self._bounded:
                step *= 1.0 - q
            row[a] = q + step
            if lv == 0:
                err0 = err
        self.updates += 1
        return err0

    # --- episodes --------------------------------------------------------------------------------
    def run_episode(self, step: Callable[[int], tuple], key: Callable[[], State]) -> None:
        """Play and learn one epsilon-greedy episode: ``step(a) -> (reward, terminated,
        truncated)`` acts on an already reset environment, ``key()`` is its current state. The
        reference loop (:meth:`act`, then :meth:`update` per transition; truncation bootstraps),
        ended by :meth:`end_episode`. The compiled kernel (:mod:`segway_agent.kernel`) is this
        loop's only fast path, checked against it by ``tests/test_kernel.py``."""
        s = key()
        while True:
            a = self.act(s)
            r, term, trunc = step(a)
            s2 = key()
            self.update(s, a, r, s2, term)
            if term or trunc:
                break
            s = s2
        self.end_episode()

    # --- saved state -----------------------------------------------------------------------------
    def get_state(self) -> dict:
        """Counters, epsilon and the RNG state (JSON-able), so training resumes exactly."""
        v, internal, gauss = self.rng.getstate()
        return {"epsilon": self.epsilon, "decays": self.decays, "episodes": self.episodes,
                "updates": self.updates, "next_table": self._next_table,
                "rng": [v, list(internal), gauss]}

    def set_state(self, st: dict) -> None:
        """Restore :meth:`get_state`'s output (``KeyError`` / ``TypeError`` / ``ValueError`` on a
        malformed one)."""
        epsilon = float(st["epsilon"])
        if not (0.0 <= epsilon <= 1.0 and math.isfinite(epsilon)):
            raise ValueError(f"epsilon {epsilon!r} out of [0, 1]")
        v, internal, gauss = st["rng"]
        self.rng.setstate((int(v), tuple(int(x) for x in internal), gauss))
        self.epsilon = epsilon
        self.decays = int(st["decays"])
        self.episodes = int(st["episodes"])
        self.updates = int(st["updates"])
        self._next_table = int(st.get("next_table", 0))

    # --- introspection -----------------------------------------------------------------------
    @property
    def n_states(self) -> int:
        """Distinct exact-key states in the tables (the union over estimators)."""
        if self.n_tables == 1:
            return len(self.tables[0])
        return len(self.tables[0].keys() | self.tables[1].keys())

    def states_per_level(self) -> list[int]:
        nt = self.n_tables
        return [len(set().union(*(self.tables[lv * nt + e].keys() for e in range(nt))))
                for lv in range(self.n_levels)]

    def stats(self) -> dict:
        return {"episodes": self.episodes, "updates": self.updates, "decays": self.decays,
                "epsilon": self.epsilon, "states": self.n_states,
                "states_per_level": self.states_per_level()}


class QLearner(TabularLearner):
    """Watkins' Q-learning: one table, target ``r + gamma * max Q(s', .)``."""

    kind = "q"
    n_tables = 1

    def values(self, state: State):
        if self.abstraction is None:
            q = self.tables[0].get(state, self._zero)
        else:
            q = self._row(0, self.level_keys(state))
        return q if self.action_count is None else list(q[:self.action_count(state)])

    def update(self, s, a, r, s2, terminal):
        if terminal:
            target = r
        else:
            q2 = self._row(0, self.level_keys(s2))
            if self.action_count is not None:
                q2 = q2[:self.action_count(s2)]
            target = r + self.config.gamma * max(q2)
        return self._apply(0, self.level_keys(s), a, target)


class DoubleQLearner(TabularLearner):
    """Double Q-learning (van Hasselt 2010); see the module docstring for the exact rule."""

    kind = "double_q"
    n_tables = 2

    def values(self, state: State):
        ks = self.level_keys(state)
        q = list(map(add, self._row(0, ks), self._row(1, ks)))
        return q if self.action_count is None else q[:self.action_count(state)]

    def update(self, s, a, r, s2, terminal):
        if self.config.update_rule == "random":
            t = 0 if self.rng.random() < 0.5 else 1
        else:
            t = self._next_table
            self._next_table = 1 - t
        if terminal:
            target = r
        else:
            ks2 = self.level_keys(s2)
            upd = self._row(t, ks2)
            other = self._row(1 - t, ks2)
            if self.action_count is not None:
                upd = upd[:self.action_count(s2)]
            target = r + self.config.gamma * other[self._argmax(upd)]
        return self._apply(t, self.level_keys(s), a, target)


LEARNERS = {"double_q": DoubleQLearner, "q": QLearner}


def make_learner(kind: str, n_actions: int, config: LearnerConfig | None = None,
                 seed: int | None = 0, abstraction: Callable[[State], tuple] | None = None,
                 action_count: Callable[[State], int] | None = None) -> TabularLearner:
    if kind not in LEARNERS:
        raise ValueError(f"learner must be one of {sorted(LEARNERS)}, got {kind!r}")
    return LEARNERS[kind](n_actions, config, seed, abstraction, action_count)
