"""One Insurance policy for every map: trained on generated training maps, scored on maps it
never saw.

The report's protocol trains a policy per cell on the ten benchmark maps and scores it on the
same maps. This module is the transfer protocol beside it (the benchmark stays test data of the
report protocol; nothing here trains or tunes on it):

* **Maps** come from :func:`hazard_sim.generator.map_set_map`: disjoint seed ranges
  ``train`` (1,000,000-1,999,999), ``validation`` (2,000,000-...) and ``test`` (3,000,000-...),
  from a seed root the benchmark does not use, in two styles (``blocks``: the benchmark's
  rectangular city; ``streets``: carved irregular streets with dead ends).
* **Training** (:func:`train_transfer`): one learner, Double Q-learning (van Hasselt 2010,
  "Double Q-learning", NIPS: two estimators, one selects the next action, the other evaluates
  it; :class:`~segway_agent.learners.DoubleQLearner`), over a stream of *blocks*: each block is
  ``maps_per_block`` fresh training maps of one (size, density, style), played ``iterations``
  episodes per map under each flood type of ``floods``. Sizes, densities and styles cycle, so
  the learner sees every kind of map throughout; every map is new (no map is replayed after its
  block). Episodes run on the compiled kernel (:mod:`.kernel`), one session per (block, flood),
  all sharing one set of tables and one RNG state.
* **Deployment** (:func:`deployable`): the table keeps only the back-off levels named by
  ``deploy_levels`` (the exact 72-byte key of a training map almost never recurs on another
  map; a key seen a few times there holds stale values, so the shipped policy reads the coarse
  levels only), with the loop-breaking memory (:class:`~segway_agent.policies.LearnedPolicy`).
* **Scoring** (:func:`evaluate_maps`): any policy on any list of maps with pairs, every method
  on the same episodes (flood draws from ``SeedSequence([seed, size, density, flood, map seed,
  pair, EVAL_ENTROPY])``).
"""

from __future__ import annotations

import time
from pathlib import Path
from dataclasses import asdict, dataclass, field
from typing import Callable, Sequence

import numpy as np

from hazard_sim import build, runs
from hazard_sim.generator import BenchmarkMap, map_set_map
from hazard_sim.scenario import Scenario
from hazard_sim.world import N_ACTIONS, HazardWorld, Status

from .evaluation import EvalResult, evaluate
from .learners import EpsilonSchedule, LearnerConfig, TabularLearner, make_learner
from .policies import LearnedPolicy, Policy
from .training import learner_abstraction

# the shipped Insurance policy (evaluate --policy insurance; see docs/insurance-transfer.md)
INSURANCE_QTABLE = Path(__file__).resolve().parent / "data" / "insurance_qtable.npz"
EVAL_ENTROPY = 0x7E57  # the map-set episodes' own flood-draw stream
TIE_ENTROPY = 0x71E5  # a learned policy's tie-breaking stream, per scored cell
FLOODS = ("A", "B", "C", "D", "E")
PAIR_DRAWS = 0x7EA2


@dataclass(frozen=True)
class TransferConfig:
    """Everything that determines a transfer training run (see the module docstring).

    sizes / densities / styles: the kinds of training map, cycled block by block. blocks:
    number of blocks. maps_per_block: fresh training maps per block. iterations: episodes per
    map and flood in its block. floods: the flood types every block plays. scenario: sensors,
    rewards and flood settings (its size / density are replaced by each block's).
    deploy_levels: the back-off levels the deployed table keeps (0 = the exact key).
    shield: whether the table is deployed with the safety shield (recorded in the file; only
    deployment reads it, training does not).
    """

    sizes: tuple = (32, 64, 128)
    densities: tuple = ("sparse", "dense")
    styles: tuple = ("blocks", "streets")
    floods: tuple = FLOODS
    blocks: int = 24
    maps_per_block: int = 8
    iterations: int = runs.ITERATIONS.default_for("transfer")
    learner: str = "double_q"
    # the declared learner defaults (alpha 0.2, gamma 0.95, epsilon from 1 to a floor of 0.05)
    # but for the keys and a slower decay: epsilon reaches its floor after ~2/3 of the episodes
    learner_config: LearnerConfig = LearnerConfig(
        backoff="home+compass", epsilon=EpsilonSchedule(decay=0.99991))
    # the map prior (home) in the key: the robot keeps its map and pose when its sensors fail,
    # remembers the water its window showed (recall) and keeps its way home off it (a move
    # within 4 cells of water seen costs 6 more), and breaks ties between equally short first
    # moves by straight-line distance to its target (home_straight); the progress reward is
    # measured on the distances that prior reads, 0.1 per cell (chosen on validation maps,
    # docs/insurance-transfer.md)
    scenario: Scenario = Scenario(reward_failure=-0.5, reward_progress=0.0,
                                  reward_progress_prior=0.1, home=True, recall=True,
                                  recall_margin=4, recall_margin_cost=6, home_straight=True)
    deploy_levels: tuple = (1, 2)
    shield: bool = True  # deployed with the safety shield (policies.LearnedPolicy)
    seed: int = runs.SEED.default

    def __post_init__(self) -> None:
        for name in ("blocks", "maps_per_block", "iterations"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ValueError(f"{name} must be an int >= 1, got {v!r}")
        if isinstance(self.learner_config, dict):
            object.__setattr__(self, "learner_config", LearnerConfig.from_dict(self.learner_config))
        if isinstance(self.scenario, dict):
            object.__setattr__(self, "scenario", Scenario.from_dict(self.scenario))
        for name in ("sizes", "densities", "styles", "floods", "deploy_levels"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        if not isinstance(self.shield, bool):
            raise ValueError(f"shield must be true or false, got {self.shield!r}")
        if self.shield and self.scenario.window < 3:
            raise ValueError(f"the shield needs a window of at least 3 cells (every neighbour "
                             f"in view), got window {self.scenario.window}")
        bad = [f for f in self.floods if f not in FLOODS]
        if bad or not self.floods:
            raise ValueError(f"floods must be among {FLOODS}, got {self.floods!r}")

    @property
    def kinds(self) -> list[tuple[int, str, str]]:
        """The (size, density, style) of block ``b`` is ``kinds[b % len(kinds)]``."""
        return [(s, d, st) for s in self.sizes for d in self.densities for st in self.styles]

    @property
    def episodes(self) -> int:
        return self.blocks * self.maps_per_block * self.iterations * len(self.floods)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["scenario"] = self.scenario.to_dict()
        d["learner_config"] = self.learner_config.to_dict()
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}


def _world(bm: BenchmarkMap, sc: Scenario) -> HazardWorld:
    return build.world(sc, bm.map)


def new_transfer_learner(cfg: TransferConfig) -> TabularLearner:
    return make_learner(cfg.learner, N_ACTIONS, cfg.learner_config, seed=cfg.seed,
                        abstraction=learner_abstraction(cfg.learner_config,
                                                        build.sensor_config(cfg.scenario)))


@dataclass
class TransferResult:
    learner: TabularLearner
    config: TransferConfig
    successes: int = 0
    episodes: int = 0
    seconds: float = 0.0
    map_count: int = 0  # training maps played
    curve: list = field(default_factory=list)  # per block: its training success rate
    tables: object = None  # the kernel's tables (KernelTables)


def train_transfer(cfg: TransferConfig, progress: bool = False) -> TransferResult:
    """Train one learner on the stream of training-map blocks (module docstring), on the
    kernel. Training maps are ``map_set_map("train", size, density, index, style)`` with
    indices ``0, 1, ...`` per (size, density, style), each used in one block only."""
    from .kernel import TrainSession

    learner = new_transfer_learner(cfg)
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, PAIR_DRAWS]))
    kinds = cfg.kinds
    next_index = {k: 0 for k in kinds}
    shared = None  # (tables, mt, lstate) of the first session: every session uses them
    res = TransferResult(learner, cfg)
    t0 = time.perf_counter()
    last = None
    for b in range(cfg.blocks):
        kind = kinds[b % len(kinds)]
        size, density, style = kind
        i0 = next_index[kind]
        next_index[kind] = i0 + cfg.maps_per_block
        bms = [map_set_map("train", size, density, i, style) for i in range(i0, i0 + cfg.maps_per_block)]
        res.map_count += len(bms)
        ok = n = 0
        for flood in cfg.floods:
            sc = cfg.scenario.with_(size=size, density=density, flood_type=flood)
            worlds = [_world(bm, sc) for bm in bms]
            sess = TrainSession(learner, worlds, [bm.pairs for bm in bms])
            if shared is None:
                shared = (sess.tables, sess.mt, sess.lstate)
            sess.tables, sess.mt, sess.lstate = shared
            ids = list(range(len(bms))) * cfg.iterations
            if sess.can_draw:
                st = sess.run_drawn(ids, rng)
            else:
                starts, draws = [], []
                for m in ids:
                    sx, sy, _, _ = (int(v) for v in bms[m].pairs[rng.integers(len(bms[m].pairs))])
                    starts.append((sx, sy))
                    draws.append(sess.wa.draw(m, rng))
                st = sess.run(ids, starts, draws)
            ok += int((st == Status.SUCCEEDED).sum())
            n += len(st)
            last = sess
        res.successes += ok
        res.episodes += n
        assert shared is not None
        eps = float(shared[2][0])
        res.curve.append({"block": b, "size": size, "density": density, "style": style,
                          "success_rate": ok / n, "epsilon": eps})
        if progress:
            print(f"block {b + 1}/{cfg.blocks} {size} {density} {style}: train success "
                  f"{ok / n:.2f} eps {eps:.3f} entries {shared[0].n} "
                  f"({time.perf_counter() - t0:.0f} s)", flush=True)
    assert last is not None and shared is not None
    last.sync()
    res.tables = shared[0]
    res.seconds = time.perf_counter() - t0
    return res


def deployable(learner: TabularLearner, levels: Sequence[int]) -> TabularLearner:
    """A copy of ``learner`` whose tables keep only the back-off ``levels`` (0 = the exact key;
    the others empty): the policy then reads the finest kept level that knows a key. Same
    learner class, configuration and RNG state (Double-Q stays Double-Q)."""
    out = make_learner(learner.kind, learner.n_actions, learner.config, seed=0,
                       abstraction=learner.abstraction)
    out.set_state(learner.get_state())
    nt = learner.n_tables
    keep = set(levels)
    out.tables = [dict(t) if i // nt in keep else {} for i, t in enumerate(learner.tables)]
    return out


def episode_rng(seed: int, bm: BenchmarkMap, flood: str, pair: int) -> np.random.Generator:
    key = [seed, bm.size, ("sparse", "dense").index(bm.density), ord(flood),
           int(bm.label.rsplit("-", 1)[-1]) if bm.label else bm.index,  # the map seed
           pair, EVAL_ENTROPY]
    return np.random.default_rng(np.random.SeedSequence(key))


def evaluate_maps(make: Callable[[], Policy], scenario: Scenario, maps: Sequence[BenchmarkMap],
                  pairs: int = runs.PAIRS.default, seed: int = runs.SEED.default,
                  kernel: bool | None = None) -> EvalResult:
    """``make()``'s policy on the first ``pairs`` pairs of every map in ``maps`` (all of the
    scenario's size), under the scenario's flood, sensors, rewards and step limit: that is
    :func:`~segway_agent.evaluation.evaluate`, with the map sets' own flood draws
    (:func:`episode_rng`), so every method faces the same episodes. A learned policy's
    tie-breaking RNG is reseeded from (``seed``, size, density, flood) first, so a cell's score
    does not depend on what the learner played before it (``transfer score`` of one cell,
    ``evaluate --map-set unseen`` and the full table agree)."""
    kind = build.flood_config(scenario).kind
    probe = make()
    if isinstance(probe, LearnedPolicy):
        probe.learner.rng.seed(int(np.random.SeedSequence(
            [seed, scenario.size, ("sparse", "dense").index(scenario.density), ord(kind),
             TIE_ENTROPY]).generate_state(1)[0]))
    return evaluate(make, scenario, maps=maps, pairs=pairs, kernel=kernel,
                    rng_of=lambda bm, j: episode_rng(seed, bm, kind, j))


def map_set(split: str, size: int, density: str, count: int, style: str = "blocks",
            first: int = 0) -> list[BenchmarkMap]:
    """Maps ``first .. first + count - 1`` of a generated split."""
    return [map_set_map(split, size, density, i, style) for i in range(first, first + count)]
