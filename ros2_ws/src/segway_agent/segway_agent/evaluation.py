"""Success rates on the standard benchmark pairs, the same for every method.

Episode ``(map i, pair j)`` of a cell always starts from the map's standard pair ``j`` and draws
its flood (E's pings) from ``SeedSequence([seed, size, density, flood, i, j])``, so every method
faces exactly the same episodes. Success rate = successes / episodes; the 95 % interval is
Wilson's.

Validation pairs (``split="validation"``): per benchmark map, 100 more (start, safe point) pairs
drawn, seeded, from the same start and safe pools, none equal to a standard pair, with their own
flood draws. Every design and hyperparameter choice is made on them; the standard pairs are
only for the final numbers, so nothing is tuned on the episodes it is scored on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Callable

import numpy as np

from hazard_sim import build
from hazard_sim.generator import FILE_ENTROPY, BenchmarkMap, benchmark_map
from hazard_sim.runs import MAPS, PAIRS, SEED
from hazard_sim.scenario import Scenario
from hazard_sim.world import HazardWorld, Status

from . import baseline_episodes
from .policies import LearnedPolicy, Policy


def wilson(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, c - h), min(1.0, c + h))


@dataclass
class EvalResult:
    successes: int
    episodes: int
    mean_ticks: float          # over successful episodes (nan if none)
    outcomes: dict
    steps: int = field(default=-1, compare=False)  # ticks of all episodes (not in to_dict)

    @property
    def rate(self) -> float:
        return self.successes / self.episodes if self.episodes else float("nan")

    @property
    def ci95(self) -> tuple[float, float]:
        return wilson(self.successes, self.episodes)

    def to_dict(self) -> dict:
        lo, hi = self.ci95
        return {"success_rate": self.rate, "successes": self.successes, "episodes": self.episodes,
                "ci95_low": lo, "ci95_high": hi, "mean_ticks": self.mean_ticks,
                "outcomes": self.outcomes}


SPLITS = ("standard", "validation")
VALIDATION_ENTROPY = 0x7A11D  # the validation pairs' own seed stream


def episode_rng(seed: int, size: int, density: str, flood: str, map_index: int,
                pair_index: int, split: str = "standard") -> np.random.Generator:
    key = [seed, size, ("sparse", "dense").index(density), ord(flood), map_index, pair_index]
    if split == "validation":
        key.append(VALIDATION_ENTROPY)
    return np.random.default_rng(np.random.SeedSequence(key))


def episode_rng_of(bm: BenchmarkMap, seed: int, flood: str, pair_index: int,
                   split: str = "standard") -> np.random.Generator:
    """:func:`episode_rng` of a benchmark map; a map file's episodes are keyed by its content
    digest instead of (size, density, index): ``[seed, FILE_ENTROPY, key0, key1, flood, j]``."""
    if not bm.is_file:
        return episode_rng(seed, bm.size, bm.density, flood, bm.index, pair_index, split)
    key = [seed, FILE_ENTROPY, bm.key[0], bm.key[1], ord(flood), pair_index]
    if split == "validation":
        key.append(VALIDATION_ENTROPY)
    return np.random.default_rng(np.random.SeedSequence(key))


@lru_cache(maxsize=256)
def _validation_pairs(size: int, density: str, index: int, n: int) -> np.ndarray:
    bm = benchmark_map(size, density, index)
    return _draw_validation(bm, [VALIDATION_ENTROPY, size, ("sparse", "dense").index(density),
                                 index], n)


def _draw_validation(bm: BenchmarkMap, entropy: list, n: int) -> np.ndarray:
    rng = np.random.default_rng(np.random.SeedSequence(entropy))
    standard = {tuple(int(v) for v in p) for p in bm.pairs}
    out, seen = [], set()
    for _ in range(1000 * n):
        si, gi = rng.integers(len(bm.start_pool)), rng.integers(len(bm.safe_pool))
        p = (*(int(v) for v in bm.start_pool[si]), *(int(v) for v in bm.safe_pool[gi]))
        if p in standard or p in seen:
            continue
        seen.add(p)
        out.append(p)
        if len(out) == n:
            break
    arr = np.array(out, np.int16).reshape(-1, 4)
    arr.setflags(write=False)
    return arr


def validation_pairs(size: int, density: str, index: int, n: int = 100) -> np.ndarray:
    """``int16 (n, 4)`` validation pairs ``(start_x, start_y, safe_x, safe_y)`` of benchmark map
    ``index``: drawn (seeded) from its start and safe pools, distinct, none a standard pair."""
    return _validation_pairs(int(size), density, int(index), int(n))


def pairs_of(bm, split: str, n: int = 100) -> np.ndarray:
    """The map's standard pairs or its validation pairs (a map file's: drawn the same way from
    its pools, seeded by its content digest)."""
    if split not in SPLITS:
        raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
    if split == "standard":
        return bm.pairs
    if bm.is_file:
        return _draw_validation(bm, [VALIDATION_ENTROPY, FILE_ENTROPY, *bm.key], n)
    return validation_pairs(bm.size, bm.density, bm.index, n)


def cases_of(scenario: Scenario, maps) -> list[BenchmarkMap]:
    """``maps`` as :class:`BenchmarkMap` s: an int is benchmark map ``i`` of the scenario's size
    and density; a :class:`BenchmarkMap` (a map file's, see
    :func:`hazard_sim.generator.file_case`) stays as it is."""
    return [m if isinstance(m, BenchmarkMap) else benchmark_map(scenario.size, scenario.density, m)
            for m in maps]


def _on_kernel(policy: Policy, kernel: bool | None, world: HazardWorld) -> bool:
    """A greedy learned policy runs on the compiled kernel unless ``kernel`` is False (or,
    for ``None``, ``HAZARD_KERNEL=0``, no numba, or a setting outside the kernel's gate)."""
    if kernel is False or not isinstance(policy, LearnedPolicy) or policy.explore:
        return False
    from .training import use_kernel
    return use_kernel(policy.learner, kernel, [world])


def evaluate(make: Callable[[], Policy], scenario: Scenario, maps=MAPS.default,
             pairs: int = PAIRS.default, seed: int = SEED.default, split: str = "standard",
             kernel: bool | None = None,
             rng_of: Callable[[BenchmarkMap, int], np.random.Generator] | None = None
             ) -> EvalResult:
    """Run ``make()``'s policy on ``pairs`` standard (or validation) pairs of each map in
    ``maps`` (benchmark indices of the scenario's size and density, or
    :class:`BenchmarkMap` s: map files', generated map sets', see :func:`cases_of`), under its
    flood, sensors, rewards and step limit. Episode ``j`` of map ``bm`` draws its flood from
    ``rng_of(bm, j)`` (default :func:`episode_rng_of` with ``seed`` and ``split``). A greedy
    :class:`LearnedPolicy` plays on the compiled kernel (``kernel``: as for
    :func:`~segway_agent.training.train`), an :class:`~.policies.AStarPolicy` or the
    :class:`~.policies.RandomPolicy` on :mod:`.baseline_episodes` (unless ``kernel`` is
    False, or for A* the planner is not compiled), with the same results."""
    fc = build.flood_config(scenario)
    sensors, rewards = build.sensor_config(scenario), build.reward_config(scenario)
    max_steps = scenario.steps_limit
    if rng_of is None:
        def rng_of(bm: BenchmarkMap, j: int) -> np.random.Generator:
            return episode_rng_of(bm, seed, fc.kind, j, split)
    outcomes = {s.name.lower(): 0 for s in Status if s != Status.RUNNING}
    ends: list[tuple[int, int]] = []  # per episode (final status, final tick)
    for bm in cases_of(scenario, maps):
        world = HazardWorld(bm.map, fc, sensors, rewards, max_steps)
        policy = make()
        pp = pairs_of(bm, split, max(pairs, 100))
        js = range(min(pairs, len(pp)))
        if _on_kernel(policy, kernel, world):
            from .kernel import evaluate_episodes
            assert isinstance(policy, LearnedPolicy)
            status, tk, broken = evaluate_episodes(
                policy.learner, world, policy.memory, [(int(pp[j][0]), int(pp[j][1])) for j in js],
                [rng_of(bm, j) for j in js],
                shield=policy.shield_for(world))
            policy.repeats_broken += broken
            ends += zip(status.tolist(), tk.tolist())
            continue
        if kernel is not False and baseline_episodes.applies(policy, world):
            status, tk = baseline_episodes.episodes(
                policy, world, [pp[j] for j in js], [rng_of(bm, j) for j in js])
            ends += zip(status.tolist(), tk.tolist())
            continue
        for j in js:
            sx, sy, gx, gy = (int(v) for v in pp[j])
            world.reset(rng_of(bm, j), start=(sx, sy), goal=(gx, gy))
            policy.reset(world)
            act = policy.act
            while not world.done:
                world.step(act(world))
            ends.append((int(world.status), world.tick))
    for st, t in ends:
        outcomes[Status(st).name.lower()] += 1
    ticks = [t for st, t in ends if st == Status.SUCCEEDED]
    ok, n, steps = len(ticks), len(ends), sum(t for _, t in ends)
    return EvalResult(ok, n, float(np.mean(ticks)) if ticks else float("nan"), outcomes, steps)
