"""Policies with one interface: ``reset(world)`` at episode start, ``act(world) -> action``.

=================  ===========  ===============================================================
policy             observation  what it reads
=================  ===========  ===============================================================
``AStarPolicy``    full         the grid, the hazard now (and the forecast, if asked), its cell
``LearnedPolicy``  partial      only the observation key: proximity window, sonar, station
``RandomPolicy``   none         nothing
=================  ===========  ===============================================================

The ``act_*`` methods take plain arrays / bytes so the ROS agent node can drive the same
policies from messages without a ``HazardWorld``.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from hazard_sim.core import open_moves
from hazard_sim.gridgraph import chebyshev_distance_to
from hazard_sim.runs import SEED
from hazard_sim.scenario import Setting
from hazard_sim.world import N_ACTIONS, HazardWorld

from .learners import TabularLearner
from .qtable import check_observation, observation_meta
from .planner import _DUMMY_I as _NO_FIELD
from .planner import Plan, _path_ok, action_towards, best_effort_action, plan


class Policy:
    name = "policy"

    def reset(self, world: HazardWorld | None = None) -> None:
        pass

    def act(self, world: HazardWorld) -> int:
        raise NotImplementedError


class RandomPolicy(Policy):
    """Uniformly random moves (seeded)."""

    name = "random"

    def __init__(self, seed: int | np.random.Generator | None = SEED.default) -> None:
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)

    def act(self, world: HazardWorld) -> int:
        return int(self.rng.integers(N_ACTIONS))


#: A learned policy's loop-breaking memory, declared once: the deployed Insurance policy's 32
#: steps (the agent node, evaluate, train's final evaluation, the benchmark's +mem rows; chosen
#: on validation pairs, docs/learning.md), and where another default is used, why.
MAX_MEMORY = 10_000  # [steps] the largest memory any tool or node accepts
MEMORY = Setting(
    "memory", int, 32, "loop-breaking memory, the policy's own recent (observation, action) "
    "pairs it will not repeat", "policy", "steps", 0, MAX_MEMORY, zero="the plain greedy policy",
    tools=(("flood_speed", 0, "the study scores what the learners learned, their greedy "
            "policies, unless --memory asks for the deployed one"),
           ("library", 0, "LearnedPolicy and make_policy are the plain greedy policy unless "
            "given a memory (the reference the memory is measured against)")))
DEFAULT_MEMORY = MEMORY.default


class LearnedPolicy(Policy):
    """Greedy (or epsilon-greedy with ``explore``) on a tabular learner's values, from the
    partial observation only.

    memory: loop breaking, the number of the policy's own recent steps it remembers (0 = off,
    the plain greedy policy). It remembers the pairs (observation key, action) it took; when it
    is at a key again it takes the best action (by the learner's values, ties at random) that
    it has not taken from that key within the memory, and the greedy one if it tried them all.
    A greedy policy on aliased local keys otherwise repeats a cycle (or a blocked move: the key
    stays the same) until the water arrives. It uses only the keys and its own actions, nothing
    a robot with failed sensors lacks.

    shield: the side ``n`` of the keys' proximity window (0 = off): a safety shield (Alshiekh
    et al. 2018) that never takes a move the window shows blocked or wet
    (:func:`hazard_sim.core.open_moves` of the key's first ``n * n`` bytes) while another one is
    open: those moves' values read ``-inf``, for the greedy choice and the memory's. A table
    records whether it is deployed with it (:func:`deployed_policy`).

    observation: the Q-table file's observation record (``meta["observation"]``), if the
    learner came from one (:func:`deployed_policy` passes it): every world the policy is reset
    on or shielded for must observe the same way (``qtable.check_observation``), since a key of
    the same size can still mean another thing (the map prior's settings).
    """

    def __init__(self, learner: TabularLearner, explore: bool = False,
                 memory: int = MEMORY.default_for("library"), shield: int = 0,
                 observation: dict | None = None) -> None:
        if not isinstance(memory, int) or memory < 0:
            raise ValueError(f"memory must be an int >= 0, got {memory!r}")
        if isinstance(shield, bool) or not isinstance(shield, int) or shield < 0 or \
                shield in (1, 2):
            raise ValueError(f"shield must be 0 (off) or the keys' window side, at least 3 (a "
                             f"window that shows every neighbour), got {shield!r}")
        self.learner = learner
        self.explore = explore
        self.memory = memory
        self.shield = shield
        self.observation = observation
        self._fits: object = None  # the last world's sensors found to fit
        self._recent: deque = deque()
        self._counts: dict = {}
        self.repeats_broken = 0
        base = {"double_q": "double-q", "q": "q-learning"}.get(learner.kind, learner.kind)
        self.name = base + (f"+memory{memory}" if memory else "")

    def reset(self, world: HazardWorld | None = None) -> None:
        if world is not None:
            self.check_world(world)
        self._recent.clear()
        self._counts.clear()

    def check_world(self, world: HazardWorld) -> None:
        """Raise ``QTableError`` naming every observation setting where ``world`` differs from
        the table's record (nothing without a record)."""
        if self.observation is None or world.sensors is self._fits:
            return
        check_observation({"observation": self.observation}, observation_meta(world.sensors),
                          "the policy's Q-table")
        self._fits = world.sensors

    def act(self, world: HazardWorld) -> int:
        return self.act_key(world.key())

    def shield_for(self, world: HazardWorld) -> bool:
        """Whether the shield is on for ``world`` (whose window must be the shield's)."""
        self.check_world(world)
        if self.shield and self.shield != world.sensors.window:
            raise ValueError(f"the policy's shield reads {self.shield}x{self.shield} windows, "
                             f"the world's window is {world.sensors.window}")
        return bool(self.shield)

    def _shielded(self, key: bytes) -> list | None:
        """The learner's values with the moves the window shows closed at ``-inf`` (None when
        the shield is off, exploring, or no move is open)."""
        if not self.shield or self.explore:
            return None
        ok = open_moves(key, self.shield)
        if not ok:
            return None
        return [v if ok >> a & 1 else -math.inf for a, v in enumerate(self.learner.values(key))]

    def act_key(self, key: bytes) -> int:
        qs = self._shielded(key)
        if not self.memory:
            return self.learner.act(key, self.explore) if qs is None else self.learner.argmax(qs)
        a = self.learner.act(key, self.explore) if qs is None else self.learner.argmax(qs)
        counts = self._counts
        if (key, a) in counts:
            q = self.learner.values(key) if qs is None else qs
            fresh = [i for i in range(len(q)) if (key, i) not in counts and q[i] > -math.inf]
            if fresh:
                m = max(q[i] for i in fresh)
                best = [i for i in fresh if q[i] == m]
                a = best[int(self.learner.rng.random() * len(best))] if len(best) > 1 else best[0]
                self.repeats_broken += 1
        item = (key, a)
        counts[item] = counts.get(item, 0) + 1
        self._recent.append(item)
        if len(self._recent) > self.memory:
            old = self._recent.popleft()
            c = counts[old] - 1
            if c:
                counts[old] = c
            else:
                del counts[old]
        return a


def deploys_shield(meta: dict) -> bool:
    """Whether a Q-table file says it is deployed with the shield (its training record's
    ``deploy.shield``; files without one: no)."""
    return bool(((meta.get("training") or {}).get("deploy") or {}).get("shield", False))


def deployed_policy(learner: TabularLearner, meta: dict, memory: int) -> LearnedPolicy:
    """The greedy policy of a Q-table file as it is deployed: ``memory`` steps of loop
    breaking, and the shield when the file says so (:func:`deploys_shield`), on its keys'
    window (``meta["observation"]["window"]``)."""
    obs = meta.get("observation")
    obs = obs if isinstance(obs, dict) and obs else None
    if not deploys_shield(meta):
        return LearnedPolicy(learner, memory=memory, observation=obs)
    window = (obs or {}).get("window")
    if not isinstance(window, int) or isinstance(window, bool):
        raise ValueError("a table deployed with the shield needs its observation's window, "
                         f"got {window!r}")
    return LearnedPolicy(learner, memory=memory, shield=window, observation=obs)


class AStarPolicy(Policy):
    """Follow an A* plan on the full observation, replanning when the flood makes it unsafe.

    forecast: plan with the flood's arrival-time field (an oracle for E's future pings); without
    it, plan on the hazard now and replan as it grows. margin: safety margin [ticks with a
    forecast, cells without]. target: ``zone`` (nearest safe cell) or ``goal`` (the pair's safe
    point). ``replans`` counts plans made; ``fallbacks`` counts best-effort moves.
    """

    def __init__(self, forecast: bool = True, margin: int = 0, target: str = "zone",
                 seed: int | None = SEED.default) -> None:
        if target not in ("zone", "goal"):
            raise ValueError(f"target must be 'zone' or 'goal', got {target!r}")
        if not isinstance(margin, int) or margin < 0:
            raise ValueError(f"margin must be an int >= 0, got {margin!r}")
        self.forecast, self.margin, self.target = forecast, margin, target
        self.name = "a*" + ("" if forecast else "-now")
        self.rng = np.random.default_rng(seed)
        self._path: list[tuple[int, int]] = []  # the current plan's cells; _k: the next one
        self._flat: np.ndarray | None = None     # the same as flat indices (compiled plans)
        self._k = 0
        self._zone_cache: tuple[np.ndarray, np.ndarray] | None = None
        self.replans = self.fallbacks = 0
        self.last_plan: Plan | None = None

    def reset(self, world: HazardWorld | None = None) -> None:
        self._path = []
        self._flat = None
        self._k = 0

    def _zone(self, safe: np.ndarray) -> np.ndarray:
        """The zone distance of the safe mask ``safe``, cached for that array object (held
        here: an id alone could be a new array's once the old one is freed)."""
        if self._zone_cache is None or self._zone_cache[0] is not safe:
            self._zone_cache = (safe, chebyshev_distance_to(safe))
        return self._zone_cache[1]

    def act(self, world: HazardWorld) -> int:
        return self.act_full(world.codes(), world.agent, world.map.safe, world.goal,
                             world.arrival if self.forecast else None, world.tick)

    def _still_good(self, codes, agent, arrival, tick) -> bool:
        """Whether the rest of the plan still holds: it starts next to the agent, no cell of it
        is closed now, and (with a forecast) each cell is entered before its water arrives."""
        if self._flat is not None:  # the compiled plan's flat indices: the same test, compiled
            return _path_ok(codes, self._flat, self._k, agent[0], agent[1], arrival is not None,
                            _NO_FIELD if arrival is None else arrival, tick, self.margin)
        path = self._path[self._k:]
        if not path or max(abs(path[0][0] - agent[0]), abs(path[0][1] - agent[1])) != 1:
            return False
        for k, (x, y) in enumerate(path, start=1):
            if codes[y, x] != 0:
                return False
            if arrival is not None and arrival[y, x] <= tick + k + self.margin:
                return False
        return True

    def act_full(self, codes: np.ndarray, agent: tuple[int, int], safe: np.ndarray,
                 goal: tuple[int, int] | None = None, arrival: np.ndarray | None = None,
                 tick: int = 0) -> int:
        """One action from arrays: ``codes`` now, the agent's cell, the safe mask, the goal
        safe point, the forecast field (or None) and the current tick."""
        if not self._still_good(codes, agent, arrival, tick):
            zone = self._zone(safe)
            found = self.last_plan = plan(codes, agent, safe,
                                          goal=goal if self.target == "goal" else None,
                                          arrival=arrival, t0=tick, margin=self.margin,
                                          zone_distance=zone)
            self.replans += 1
            self._path, self._flat, self._k = found.path, found.flat, 0
            if not found.found:
                self.fallbacks += 1
                return best_effort_action(codes, agent, safe, arrival, zone, self.rng)
            if not self._path:  # already safe
                return 0
        nxt = self._path[self._k]
        self._k += 1
        return action_towards(agent, nxt)


ALIASES = {"astar": "a*", "astar-now": "a*-now"}  # shell-safe spellings


def make_policy(name: str, learner: TabularLearner | None = None, seed: int = SEED.default,
                memory: int = MEMORY.default_for("library")) -> Policy:
    """``double-q`` / ``q-learning`` (need ``learner``; ``memory``: loop breaking, see
    :class:`LearnedPolicy`), ``a*`` (or ``astar``), ``a*-now`` (``astar-now``), ``random``."""
    name = ALIASES.get(name, name)
    if name in ("double-q", "q-learning"):
        if learner is None:
            raise ValueError(f"policy {name!r} needs a trained learner")
        return LearnedPolicy(learner, memory=memory)
    if name == "a*":
        return AStarPolicy(forecast=True, seed=seed)
    if name == "a*-now":
        return AStarPolicy(forecast=False, seed=seed)
    if name == "random":
        return RandomPolicy(seed)
    raise ValueError(f"unknown policy {name!r}; known: double-q, q-learning, astar (a*), "
                     f"astar-now (a*-now), random")
