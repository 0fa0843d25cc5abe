"""Success rates on the standard benchmark pairs, the same for every method.

Episode ``(map i, pair j)`` of a cell always starts from the map's standard pair ``j`` and draws
its flood (E's pings) from ``SeedSequence([seed, size, density, flood, i, j])``, so every method
faces exactly the same episodes. Success rate = successes / episodes; the 95 % interval is
Wilson's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from hazard_sim.generator import benchmark_map
from hazard_sim.scenario import Scenario
from hazard_sim.world import HazardWorld, Status

from .policies import Policy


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


def episode_rng(seed: int, size: int, density: str, flood: str, map_index: int,
                pair_index: int) -> np.random.Generator:
    ss = np.random.SeedSequence([seed, size, ("sparse", "dense").index(density), ord(flood),
                                 map_index, pair_index])
    return np.random.default_rng(ss)


def evaluate(make: Callable[[], Policy], scenario: Scenario, maps=range(10), pairs: int = 100,
             seed: int = 0) -> EvalResult:
    """Run ``make()``'s policy on ``pairs`` standard pairs of each benchmark map in ``maps`` of
    the scenario's size and density, under its flood, sensors, rewards and step limit."""
    fc = scenario.flood_config()
    size, density = scenario.size, scenario.density
    sensors, rewards, max_steps = scenario.sensor_config(), scenario.reward_config(), scenario.steps_limit
    ok, ticks = 0, []
    outcomes = {s.name.lower(): 0 for s in Status if s != Status.RUNNING}
    n = 0
    for i in maps:
        bm = benchmark_map(size, density, i)
        world = HazardWorld(bm.map, fc, sensors, rewards, max_steps)
        policy = make()
        for j in range(min(pairs, len(bm.pairs))):
            sx, sy, gx, gy = (int(v) for v in bm.pairs[j])
            world.reset(episode_rng(seed, size, density, fc.kind, i, j), start=(sx, sy), goal=(gx, gy))
            policy.reset(world)
            act = policy.act
            while not world.done:
                world.step(act(world))
            n += 1
            outcomes[world.status.name.lower()] += 1
            if world.status == Status.SUCCEEDED:
                ok += 1
                ticks.append(world.tick)
    return EvalResult(ok, n, float(np.mean(ticks)) if ticks else float("nan"), outcomes)
