"""Training Double-Q (or Q) on the hazard world, as the report's experiment does it.

One *iteration* is one episode on every map of the map set (the 10 benchmark maps of a size and
density by default), each from a (start, safe point) pair drawn, seeded, from that map's 100
standard pairs. An *epoch* is 50 iterations (the report's definition); the *historic success
rate* of an epoch is the share of its episodes that ended in the safe zone, with exploration on.
The report runs 1000 iterations (20 epochs).

Runs are seeded (same config, same Q-tables, bit for bit), checkpoint by the clock (every
``checkpoint_seconds``, default 30 s, between kernel chunks; optionally also every
``checkpoint_every`` iterations), atomically, at the end, and on Ctrl-C / SIGTERM (the signal is
held until the running chunk of episodes finishes, then the checkpoint is written and the
interruption raised), and resume from the last checkpoint exactly as if never stopped: where
the checkpoints fall changes nothing in the results. Outputs in ``out_dir``: ``qtable.npz`` (the learner,
see :mod:`segway_agent.qtable`), ``curve.csv`` and ``curve.png`` (success rate per epoch),
``config.json`` and ``summary.json``.
"""

from __future__ import annotations

import copy
import csv
import io
import json
import os
import random
import signal
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from hazard_sim import build, runs
from hazard_sim.clierrors import is_python_sigint
from hazard_sim.floods import FloodConfig
from hazard_sim.generator import BENCHMARK_MAPS_PER_DENSITY, BenchmarkMap, benchmark_map, file_cases
from hazard_sim.fileio import atomic_write_bytes, atomic_write_text
from hazard_sim.scenario import Scenario
from hazard_sim.schemas import read_json
from hazard_sim.sensors import SENSOR_SETTINGS, SensorConfig, key_abstraction
from hazard_sim.world import N_ACTIONS, HazardWorld, Rewards, Status

from .learners import (DEFAULT_LEARNER, LEARNERS, LearnerConfig, TabularLearner,  # noqa: F401
                       make_learner)
from .qtable import load_learner, observation_meta, save_learner, table_members
from .schemas import checkpoint_record, load_run_config

# SeedSequence entropy word of a training run's (start, safe point) draws, beside the seed
PAIR_DRAWS = 0x7EA1
KERNEL_CHUNK = 10  # iterations per kernel call (progress and Ctrl-C between calls)
# DEFAULT_LEARNER (re-exported): the learner declarations' training defaults, see learners.py


def table_scenario(meta: dict) -> Scenario:
    """The scenario a saved Q-table was trained on, from its metadata (the sensors from its
    observation record; the rest from the training config when the file has one)."""
    cfg = meta.get("training", {}).get("config", {})
    sc = cfg.get("scenario")
    if isinstance(sc, dict):
        base = Scenario.from_dict(sc)
    else:  # a table written before the scenario existed: size/flood/rewards fields
        old = cfg.get("rewards", {}) if isinstance(cfg.get("rewards"), dict) else {}
        base = Scenario(**{"reward_" + k: v for k, v in old.items()})
    obs = {"station": True, **meta.get("observation", {})}  # older files carry the station
    return base.with_(**{k: obs[k] for k in SENSOR_SETTINGS if k in obs})


@dataclass(frozen=True)
class TrainConfig:
    """Everything that determines a training run (saved as ``config.json``).

    scenario: map size and density, flood, sensors, episode limit and rewards
    (:class:`hazard_sim.scenario.Scenario`; its ``map_index`` / ``map_file`` are not used:
    training plays the benchmark maps ``maps``, or the map set ``map_files`` when given, any
    format, see :mod:`hazard_sim.mapformats`). iterations: one episode per map each. epoch:
    iterations per point of the convergence curve (the report's 50).
    """

    OMITTED_AT_DEFAULT = ("map_files",)  # not a field (no annotation); see to_dict

    scenario: Scenario = Scenario()
    maps: tuple = runs.MAPS.default
    map_files: tuple = ()  # map files to train on instead of the benchmark maps (then maps = their indices)
    iterations: int = runs.ITERATIONS.default
    epoch: int = runs.EPOCH.default
    learner: str = "double_q"
    learner_config: LearnerConfig = DEFAULT_LEARNER
    seed: int = runs.SEED.default

    def __post_init__(self) -> None:
        if self.learner not in LEARNERS:
            raise ValueError(f"learner must be one of {sorted(LEARNERS)}, got {self.learner!r}")
        for name in ("iterations", "epoch"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ValueError(f"{name} must be an int >= 1, got {v!r}")
        files = tuple(str(f) for f in self.map_files)
        object.__setattr__(self, "map_files", files)
        if files:  # a map set from files: every file, once per iteration
            object.__setattr__(self, "maps", tuple(range(len(files))))
        maps = tuple(int(m) for m in self.maps)
        if files:
            pass  # indices into map_files, set above
        elif not maps or any(not 0 <= m < BENCHMARK_MAPS_PER_DENSITY for m in maps):
            raise ValueError(f"maps must be benchmark map indices in [0, 9], got {self.maps!r}")
        object.__setattr__(self, "maps", maps)
        for name, cls in (("learner_config", LearnerConfig), ("scenario", Scenario)):
            v = getattr(self, name)
            if isinstance(v, dict):
                object.__setattr__(self, name, cls.from_dict(v))
        sc, lc = self.scenario, self.learner_config
        if sc.reward_potential and sc.reward_potential_gamma != lc.gamma:
            raise ValueError(f"reward_potential_gamma ({sc.reward_potential_gamma}) must equal the "
                             f"learner's gamma ({lc.gamma}) for potential-based shaping")

    # shortcuts into the scenario
    @property
    def size(self) -> int:
        return self.scenario.size

    @property
    def density(self) -> str:
        return self.scenario.density

    @property
    def flood(self) -> str:
        return self.scenario.flood_type

    @property
    def sensors(self) -> SensorConfig:
        return build.sensor_config(self.scenario)

    @property
    def rewards(self) -> Rewards:
        return build.reward_config(self.scenario)

    def flood_config(self) -> FloodConfig:
        return build.flood_config(self.scenario)

    def to_dict(self) -> dict:
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["maps"] = list(self.maps)
        if self.map_files:  # left out without: the records of benchmark runs stay as they were
            d["map_files"] = list(self.map_files)
        else:
            del d["map_files"]
        d["learner_config"] = self.learner_config.to_dict()
        d["scenario"] = self.scenario.to_dict()
        return d

    @classmethod
    def from_dict(cls, data: dict, source: str = "run config") -> "TrainConfig":
        """From :meth:`to_dict`'s output, every field present and strictly typed
        (:func:`segway_agent.schemas.run_config_model`); ``SchemaError`` names the field."""
        return load_run_config(data, source)


@dataclass
class TrainResult:
    learner: TabularLearner
    config: TrainConfig
    successes: list[bool]          # one per episode, in order
    curve: list[dict]              # one row per finished epoch
    out_dir: Path | None = None
    n_states: int = -1             # the learner's exact-key states at the end
    writes: list = field(default_factory=list, repr=False)  # final files still being written

    def wait_for_writes(self) -> None:
        """Block until the final files are on disk (``train(..., wait=False)``); a write's
        error is raised here."""
        while self.writes:
            self.writes.pop(0).join()

    @property
    def final_epoch_success(self) -> float:
        return self.curve[-1]["success_rate"] if self.curve else float("nan")


def _curve(successes: list[bool], cfg: TrainConfig, eps_by_epoch: list[float],
           states_by_epoch: list[int]) -> list[dict]:
    per_epoch = cfg.epoch * len(cfg.maps)
    rows = []
    for e in range(len(successes) // per_epoch):
        chunk = successes[e * per_epoch:(e + 1) * per_epoch]
        rows.append({"epoch": e + 1, "iterations": (e + 1) * cfg.epoch,
                     "episodes": (e + 1) * per_epoch, "success_rate": sum(chunk) / len(chunk),
                     "epsilon": eps_by_epoch[e] if e < len(eps_by_epoch) else float("nan"),
                     "states": states_by_epoch[e] if e < len(states_by_epoch) else -1})
    return rows


def _write_curve(rows: list[dict], path: Path) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=["epoch", "iterations", "episodes", "success_rate",
                                        "epsilon", "states"])
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    atomic_write_text(path, buf.getvalue())


def plot_curve(rows: list[dict], path: Path, title: str) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=100)
    ax.plot([r["epoch"] for r in rows], [r["success_rate"] for r in rows], marker="o")
    ax.set_xlabel("epoch (50 iterations over all maps)")
    ax.set_ylabel("historic success rate")
    ax.set_ylim(-0.02, 1.02)
    from matplotlib.ticker import MaxNLocator
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.grid(alpha=0.3)
    ax.set_title(title)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def map_cases(cfg: TrainConfig) -> list[BenchmarkMap]:
    """The maps ``cfg`` plays: its map files' cases (edge bands per the scenario's
    ``safe_edge`` / ``start_edge``), else benchmark maps ``maps`` of its size and density."""
    if cfg.map_files:
        sc = cfg.scenario
        return file_cases(cfg.map_files, sc.safe_edge, sc.start_edge)
    return [benchmark_map(cfg.size, cfg.density, i) for i in cfg.maps]


def make_worlds(cfg: TrainConfig) -> list[tuple[BenchmarkMap, HazardWorld]]:
    fc = cfg.flood_config()
    out = []
    for bm in map_cases(cfg):
        out.append((bm, HazardWorld(bm.map, fc, cfg.sensors, cfg.rewards,
                                    cfg.scenario.steps_limit)))
    return out


def learner_abstraction(config: LearnerConfig, sensors: SensorConfig):
    """The key abstraction the learner's back-off levels need (``None`` without back-off)."""
    return None if config.backoff == "none" else key_abstraction(config.backoff, sensors)


def new_learner(cfg: "TrainConfig") -> TabularLearner:
    """A fresh learner for ``cfg`` (its seed, its back-off levels on the scenario's sensors)."""
    return make_learner(cfg.learner, N_ACTIONS, cfg.learner_config, seed=cfg.seed,
                        abstraction=learner_abstraction(cfg.learner_config, cfg.sensors))


def run_training_episode(world: HazardWorld, learner: TabularLearner) -> bool:
    """One epsilon-greedy episode with learning on an already reset world; True on success
    (the learner's reference loop, :meth:`TabularLearner.run_episode`)."""
    learner.run_episode(world.step, world.key)
    return world.status == Status.SUCCEEDED


def use_kernel(learner: TabularLearner, kernel: bool | None, worlds=()) -> bool:
    """Whether training / evaluation runs on the compiled kernel: ``kernel`` True or False, or
    ``None`` for the default (on when numba is there, ``HAZARD_KERNEL`` does not say 0, and the
    learner's configuration and the ``worlds``' settings are ones the kernel runs exactly:
    :func:`segway_agent.kernel.applies`)."""
    from . import kernel as kmod
    if kernel is False:
        return False
    ok = kmod.numba is not None and kmod.applies(learner, worlds)
    if kernel is True and not ok:
        raise ValueError("the compiled kernel cannot run this learner or world (it needs numba, "
                         "a constant alpha, epsilon decayed per episode, settings in its gate: "
                         "segway_agent.kernel.applies); use kernel=False")
    return ok and (kernel is True or not kmod.disabled_by_env())


CHECKPOINT_SECONDS = 30.0  # train's default: a checkpoint at most this often [s wall]
_clock = time.monotonic     # the wall clock of the checkpoints (a test replaces it)


def _final_files(learner: TabularLearner, out: Path, obs_meta: dict, training: dict, tables,
                 summary: dict | None, cfg_dict: dict) -> None:
    """The last checkpoint (stored) and, for a finished run (``summary``), ``qtable.npz``
    (deflated): the tables' arrays made once for both."""
    members = table_members(learner, tables)
    save_learner(learner, out / "checkpoint.npz", obs_meta, training, tables=tables,
                 compress=False, members=members)
    if summary is not None:
        save_learner(learner, out / "qtable.npz", obs_meta, {"config": cfg_dict, "summary": summary},
                     tables=tables, members=members)


class _Write(threading.Thread):
    """One final file written beside the caller's work (zlib releases the GIL, so compressing
    a Q-table archive overlaps the evaluation that follows); :meth:`join` re-raises its error."""

    def __init__(self, fn, *args, **kwargs) -> None:
        super().__init__(name="train-write", daemon=False)
        self._call = (fn, args, kwargs)
        self.error: BaseException | None = None

    def run(self) -> None:
        fn, args, kwargs = self._call
        try:
            fn(*args, **kwargs)
        except BaseException as exc:  # noqa: BLE001 - handed to the joining thread
            self.error = exc

    def join(self, timeout: float | None = None) -> None:
        super().join(timeout)
        if self.error is not None:
            err, self.error = self.error, None
            raise err


def _frozen(learner: TabularLearner) -> TabularLearner:
    """A shallow copy with its own RNG: what a background write reads of the learner (its
    counters and RNG state) stays as it is now, whatever the caller does with the learner
    meanwhile (an evaluation draws from its RNG). The tables are shared, read-only."""
    snap = copy.copy(learner)
    snap.rng = random.Random()
    snap.rng.setstate(learner.rng.getstate())
    return snap


class _HeldSignals:
    """Ctrl-C / SIGTERM held during the training loop (see :func:`_hold_interrupts`)."""

    def __init__(self) -> None:
        self.pending: list[tuple[int, object]] = []  # (signal number, the handler it displaced)

    def reraise(self) -> None:
        """Deliver the first held signal to the handler it displaced (which raises)."""
        signum, old = self.pending[0]
        if callable(old):
            old(signum, None)
        raise KeyboardInterrupt  # pragma: no cover - only callable handlers are displaced


@contextmanager
def _hold_interrupts():
    """While inside, SIGINT (when Python's default handler is installed) and SIGTERM (when a
    Python handler is installed, as the CLIs' ``sigterm_as_interrupt``) are recorded instead of
    raised, so the loop can stop between chunks with its state whole. A second signal of the
    same kind raises at once. Outside the main thread: nothing is held."""
    held = _HeldSignals()
    if threading.current_thread() is not threading.main_thread():
        yield held
        return
    saved = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        old = signal.getsignal(signum)
        if not callable(old) or (signum == signal.SIGINT and not is_python_sigint(old)):
            continue  # ignored, default (SIGTERM kills) or a caller's own: left alone

        def hold(num, frame, old=old):
            if any(n == num for n, _ in held.pending):
                old(num, frame)  # asked twice: stop now
            held.pending.append((num, old))

        signal.signal(signum, hold)
        saved.append((signum, old))
    try:
        yield held
    finally:
        for signum, old in saved:
            signal.signal(signum, old)


def train(cfg: TrainConfig, out_dir: str | os.PathLike | None = None, checkpoint_every: int = 0,
          resume: bool = True, progress: bool = True, stop_after: int | None = None,
          kernel: bool | None = None,
          checkpoint_seconds: float | None = CHECKPOINT_SECONDS, wait: bool = True) -> TrainResult:
    """Train per ``cfg``. With ``out_dir``: checkpoint, resume and write the outputs there.
    ``checkpoint_seconds``: checkpoint when that much wall time [s] passed since the last one
    (``None``: not by the clock); ``checkpoint_every``: also every that many iterations (0: not
    by count). Either way, a checkpoint at the end and on Ctrl-C / SIGTERM, which are then
    re-raised. ``stop_after`` ends the run after that many iterations (a simulated interruption).
    ``wait=False``: the final checkpoint and ``qtable.npz`` are still being compressed in
    threads when this returns (the ``train`` command evaluates meanwhile); call
    :meth:`TrainResult.wait_for_writes` before relying on them.
    ``kernel``: run the episodes on the compiled kernel (:mod:`.kernel`; ``None``: when it
    applies, see :func:`use_kernel`); the results are the same either way."""
    out = Path(out_dir) if out_dir is not None else None
    cfg_dict = cfg.to_dict()
    obs_meta = observation_meta(cfg.sensors)
    learner = new_learner(cfg)
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, PAIR_DRAWS]))
    successes: list[bool] = []
    eps_by_epoch: list[float] = []
    states_by_epoch: list[int] = []
    start_it = 0
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        ck = out / "checkpoint.npz"
        saved_cfg = out / "config.json"
        if saved_cfg.exists() and resume:
            old = load_run_config(read_json(saved_cfg, "run config"), str(saved_cfg))
            if old != cfg:
                raise ValueError(f"{out} holds a run with a different configuration "
                                 f"(see {saved_cfg}); use another output folder (train: --out)")
        atomic_write_text(saved_cfg, json.dumps(cfg_dict, indent=2, sort_keys=True) + "\n")
        if ck.exists() and resume:
            learner, meta = load_learner(ck, expect_observation=obs_meta, expect_learner=cfg.learner)
            t = checkpoint_record(meta["training"], str(ck), cfg)  # every field, consistent
            start_it = t.iteration
            successes = [c == "1" for c in t.successes]
            eps_by_epoch = list(t.epsilon_by_epoch)
            states_by_epoch = list(t.states_by_epoch)
            rng.bit_generator.state = t.rng.model_dump()

    worlds = make_worlds(cfg)
    session = None
    if use_kernel(learner, kernel, [w for _, w in worlds]):
        from .kernel import TrainSession
        session = TrainSession(learner, [w for _, w in worlds], [bm.pairs for bm, _ in worlds])

    def checkpoint(it: int, final: dict | None = None) -> _Write | None:
        """Write the checkpoint of iteration ``it``. ``final``: in a thread (returned), and then
        (a dict: the finished run's summary) ``qtable.npz`` too, from the same arrays."""
        if out is None:
            return None
        training = {"iteration": it, "successes": "".join("1" if s else "0" for s in successes),
                    "epsilon_by_epoch": eps_by_epoch, "states_by_epoch": states_by_epoch,
                    "rng": rng.bit_generator.state, "config": cfg_dict}
        tables = None
        if session is not None:
            session.sync_state()
            tables = session.tables
        _write_curve(_curve(successes, cfg, eps_by_epoch, states_by_epoch), out / "curve.csv")
        # stored, not deflated: a checkpoint is for resuming, and deflating a 128x128 run's
        # tables (34 MB) took longer than the run's last thousand iterations
        if final is not None:
            job = _Write(_final_files, _frozen(learner), out, obs_meta, training, tables,
                         final.get("summary"), cfg_dict)
            job.start()
            return job
        save_learner(learner, out / "checkpoint.npz", obs_meta, training, tables=tables,
                     compress=False)
        return None

    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=cfg.iterations, initial=start_it, unit="it", dynamic_ncols=True,
                   desc=f"{cfg.learner} {cfg.size}x{cfg.size} {cfg.density} {cfg.flood}")
    end = cfg.iterations if stop_after is None else min(cfg.iterations, start_it + stop_after)
    per_epoch = cfg.epoch * len(cfg.maps)
    last_checkpoint = _clock()

    def stop_now(it: int, saved_it: int) -> None:
        """A held Ctrl-C / SIGTERM: checkpoint iteration ``it`` (unless just saved), raise it."""
        if saved_it != it:
            checkpoint(it)
        if bar is not None:
            bar.close()
        held.reraise()

    it = saved_it = start_it
    with _hold_interrupts() as held:  # Ctrl-C / SIGTERM: finish the chunk, checkpoint, raise
        while it < end:
            # a chunk of iterations: up to the next epoch end, checkpoint, or KERNEL_CHUNK
            stop = min(end, (it // cfg.epoch + 1) * cfg.epoch,
                       (it // checkpoint_every + 1) * checkpoint_every if checkpoint_every else end,
                       it + (KERNEL_CHUNK if session is not None else 1))
            if session is None:
                for bm, world in worlds:
                    sx, sy, gx, gy = (int(v) for v in bm.pairs[rng.integers(len(bm.pairs))])
                    world.reset(rng, start=(sx, sy), goal=(gx, gy))
                    successes.append(run_training_episode(world, learner))
                epsilon, n_states = learner.epsilon, (lambda: learner.n_states)
            elif session.can_draw:  # the kernel draws the pairs and pings, in the same order
                map_ids = list(range(len(worlds))) * (stop - it)
                successes.extend((session.run_drawn(map_ids, rng) == Status.SUCCEEDED).tolist())
                epsilon, n_states = session.epsilon, (lambda: session.n_states)
            else:  # the same draws in the same order, made here; the kernel plays the episodes
                map_ids, starts, draws = [], [], []
                for _ in range(it, stop):
                    for m, (bm, world) in enumerate(worlds):
                        sx, sy, gx, gy = (int(v) for v in bm.pairs[rng.integers(len(bm.pairs))])
                        map_ids.append(m)
                        starts.append((sx, sy))
                        draws.append(session.wa.draw(m, rng))
                successes.extend((session.run(map_ids, starts, draws) == Status.SUCCEEDED).tolist())
                epsilon, n_states = session.epsilon, (lambda: session.n_states)
            done_before, it = it, stop
            if len(successes) % per_epoch == 0:
                eps_by_epoch.append(epsilon)
                states_by_epoch.append(n_states())
            if bar is not None:
                bar.update(it - done_before)
                recent = successes[-per_epoch:]
                bar.set_postfix(success=f"{sum(recent) / len(recent):.2f}", eps=f"{epsilon:.3f}",
                                states=n_states(), refresh=False)
            if held.pending:
                stop_now(it, saved_it)
            due = (checkpoint_every and it % checkpoint_every == 0) or (
                checkpoint_seconds is not None and _clock() - last_checkpoint >= checkpoint_seconds)
            if due and it < end:
                checkpoint(it)
                saved_it, last_checkpoint = it, _clock()
        if held.pending:  # asked during the last chunk's bookkeeping
            stop_now(it, saved_it)
    if bar is not None:
        bar.close()
    curve = _curve(successes, cfg, eps_by_epoch, states_by_epoch)
    done = len(successes) == cfg.iterations * len(cfg.maps)
    states = session.n_states if session is not None else learner.n_states
    if session is not None:
        session.sync(lazy=True)  # the dicts are built if and when something reads them
    result = TrainResult(learner, cfg, successes, curve, out, states)
    if out is not None:  # the two archives are written in a thread, beside the plot (and the caller)
        try:
            summary = None
            if done:
                summary = {"episodes": len(successes), "successes": int(sum(successes)),
                           "final_epoch_success": curve[-1]["success_rate"] if curve else None,
                           "states": states, "updates": learner.updates,
                           "epsilon": learner.epsilon}
            result.writes.append(checkpoint(len(successes) // len(cfg.maps),
                                            final={"summary": summary}))
            if done:
                atomic_write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
                if curve:
                    plot_curve(curve, out / "curve.png",
                               f"{cfg.learner} {cfg.size}x{cfg.size} {cfg.density}, flood {cfg.flood}")
        finally:
            if wait:
                result.wait_for_writes()
    return result
