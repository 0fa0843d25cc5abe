"""The compiled episode kernel: whole training and evaluation episodes in numba.

This is a fast path, never a second definition. The Python learner (:mod:`.learners`), world
(:mod:`hazard_sim.world`) and policy (:class:`.policies.LearnedPolicy`) stay the readable
reference; the kernel runs the same arithmetic on the same random numbers in the same order, so
a seeded run gives the same Q-tables entry for entry, the same curves and the same results
(``tests/test_kernel.py`` compares them on every flood type and both learners, and its sweep
asks every setting for a parity case; :func:`applies` is the gate). The engine's step is not
re-implemented: the kernel compiles :mod:`hazard_sim.core`'s functions, the ones
``HazardWorld.step`` calls, and reads the worlds through their public
:meth:`~hazard_sim.world.HazardWorld.view`.

What one kernel call does (:func:`_train_episodes`, driven by :class:`TrainSession`): for a
chunk of training episodes (one per map per iteration), the engine step (:mod:`hazard_sim.core`'s
move rule, status and reward; flooding by the arrival field), the sensors and the
observation key (the window read from the arrival field, then :mod:`hazard_sim.core`'s
``observation_key`` and ``station_codes``), its back-off keys (``core.level_key``, as
:func:`hazard_sim.sensors.key_abstraction`), epsilon-greedy on ``QA + QB`` (or ``Q``), and the
Double-Q (or Q) update at every level. The learner's random numbers are CPython's: the kernel
carries the learner's ``random.Random`` state (MT19937, 624 words and an index) and draws
``random()`` exactly as CPython does (two 32-bit outputs, 53 bits). What the reference draws
with NumPy (the training pairs, flood E's pings) the kernel draws from the same ``Generator``
in the same order, with numba's implementation of its methods; :func:`draws_match` checks once
per process that they give NumPy's numbers, and if not, Python draws them and passes them in.
Flood E's discs are stamped lazily (a ping only once its birth tick is near) into a per-map
working field and undone after the episode. :func:`_eval_episodes` plays the greedy episodes
of :class:`~segway_agent.policies.LearnedPolicy`, its loop-breaking memory included.

Tables (:class:`KernelTables`): one open-addressing hash (linear probing; a multiply-xor hash
of the level and the key's 64-bit words) over ``(level, key)`` entries; per entry and estimator
a row of ``n_actions`` values and an "in this estimator's table" flag, as the reference's
per-level dicts. They grow by doubling (load factor at most 1/2), are converted to and from a
learner's dicts (lazily: a learner trained here builds its dicts when they are first read), and
are saved in the same Q-table file format (:func:`.qtable.save_learner` with ``tables=``).
A lookup is a chain of dependent memory reads (the slot, then the entry's level, length and
key words, then its values), and at 128x128 most of them miss the caches: :func:`_lookup_ids`
starts every back-off level's reads together (prefetch hints, :func:`_prefetch`).

Records and inlining: the per-step functions that take the :class:`CellWorlds` record
(``_step``, ``_stamp_until``, ``_add_home``, ``_recall``) are inlined into the episode loops
(``inline="always"``, numba's IR inliner). As calls, each one passed the record of some
fifteen arrays, and the four calls together cost a fifth to a quarter of a training step:
128x128 A trained at 0.90M steps/s with them as calls and 1.18M with ``_step`` inlined (one
pinned core, same episodes).

Switch: ``HAZARD_KERNEL=0`` in the environment (or ``--no-kernel`` on ``train`` /
``evaluate`` / ``benchmark``) uses the reference loops (the learner's ``run_episode``, the
policy's ``act``). The first call compiles the kernel (19 s of CPU here: :func:`warm_up`
with an empty cache) and caches the machine code on disk (numba's ``cache=True``:
``__pycache__`` beside this file, or ``NUMBA_CACHE_DIR``); :func:`warm_up` reports which
happened. An edit to ``hazard_sim/core.py``, this file, the baseline episodes or the planner
recompiles them all (:mod:`._numba_cache`: numba itself only notices an edit to a
function's own file).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, NamedTuple

import numpy as np

from hazard_sim import core
from hazard_sim.core import FAILED, RUNNING, SUCCEEDED, TIMED_OUT, RewardTerms
from hazard_sim.floods import NEVER, disc_stencil
from hazard_sim.grid import HAZARD as HAZARD_CODE
from hazard_sim.sensors import HOME_LEVELS, ObservationStation
from hazard_sim.values import env_flag
from hazard_sim.world import ACTIONS, UNREACHABLE_DISTANCE

numba: Any
try:  # numba is a dependency (requirements.txt); the Python path still works without it
    import numba
except ImportError:  # pragma: no cover - exercised only where numba is missing
    numba = None
if numba is not None:  # before the first njit: edits to core.py etc. recompile (_numba_cache)
    from . import _numba_cache
    _numba_cache.install()


if numba is not None:
    from llvmlite import ir as _ir
    from numba.core import cgutils as _cgutils, types as _types
    from numba.extending import intrinsic as _intrinsic

    @_intrinsic
    def _prefetch(typingctx, arr, flat):
        """A hint (LLVM's ``prefetch``: read, high locality) that element ``flat`` of the
        C-contiguous ``arr`` (row-major flat index) will be read soon. Changes no value."""
        if not isinstance(arr, _types.Array) or arr.layout != "C" or \
                not isinstance(flat, _types.Integer):
            return None

        def codegen(context, builder, signature, args):
            ary = context.make_array(signature.args[0])(context, builder, args[0])
            i8p = _ir.IntType(8).as_pointer()
            i32 = _ir.IntType(32)
            # the intrinsic's name carries its pointer type: "ptr" (opaque pointers, newer
            # llvmlite) or "i8*" (typed pointers, older llvmlite)
            name = "llvm.prefetch.p0" if str(i8p) == "ptr" else "llvm.prefetch.p0i8"
            fn = _cgutils.get_or_insert_function(
                builder.module, _ir.FunctionType(_ir.VoidType(), [i8p, i32, i32, i32]), name)
            ptr = builder.bitcast(builder.gep(ary.data, [args[1]]), i8p)
            builder.call(fn, [ptr, i32(0), i32(3), i32(1)])
            return context.get_dummy_value()

        return _types.void(arr, flat), codegen
else:  # pragma: no cover - exercised only where numba is missing
    def _prefetch(arr, flat):  # type: ignore[misc]  # the intrinsic's stand-in: no hint
        return None


def njit(*args, **kwargs):
    """Compile with numba's ``njit`` (where numba is missing: the function as it is)."""
    if numba is not None:
        return numba.njit(*args, **kwargs)
    return (lambda f: f) if not args or not callable(args[0]) else args[0]


# A per-step helper that allocates no array and keeps none past its return: compiled without
# numba's runtime (NRT), so passing it arrays and slicing them costs no reference counting
# (numba's own option, as in its issue #2350's benchmark). An allocation inside one would be a
# compile error, not a leak.
_LEAF = {"cache": True, "_nrt": False}
_EMPTY = -1
# what a back-off level's key is (hazard_sim.core.level_key)
LEVEL_NEAR, LEVEL_LAYOUT, LEVEL_ROUTE, LEVEL_PLAN, LEVEL_HEADING, LEVEL_HOME, LEVEL_COMPASS = (
    core.LEVEL_NEAR, core.LEVEL_LAYOUT, core.LEVEL_ROUTE, core.LEVEL_PLAN, core.LEVEL_HEADING,
    core.LEVEL_HOME, core.LEVEL_COMPASS)
_LEVEL_KINDS = core.LEVEL_KINDS
CLOSED = -1  # a stamped field's obstacles and safe cells: below every arrival, read as never


def disabled_by_env() -> bool:
    """``HAZARD_KERNEL`` says false (the one boolean parser: ``0``, ``false``, ``no``, ``off``;
    a word that is no boolean is a ``ValueError`` naming the variable)."""
    return not env_flag("HAZARD_KERNEL", True)


def available() -> bool:
    """True when numba imports and ``HAZARD_KERNEL`` does not switch the kernel off."""
    return numba is not None and not disabled_by_env()


# The gate: every setting the kernel runs exactly as the reference, with the values it runs
# (ANY: every valid value). Settings are named as in the engine's configs: a world's
# ``flood.<field>`` (FloodConfig), ``sensors.<field>`` (SensorConfig), ``rewards.<field>``
# (Rewards) and ``max_steps``; a learner's LearnerConfig fields (``epsilon.<field>``:
# EpsilonSchedule). A setting not listed here (a field added to one of those configs) turns the
# kernel off, and tests/test_kernel.py's sweep fails until it has a parity case there (or a
# listed restriction with the reason).
ANY = None
WORLD_SETTINGS: dict[str, tuple | None] = {
    **{"flood." + n: ANY for n in ("kind", "speed", "onset", "edge", "ping_rate", "max_radius",
                                   "spread")},
    **{"sensors." + n: ANY for n in ("window", "sonar_range", "regions", "forecast", "station",
                                     "home", "recall", "recall_margin", "recall_margin_cost",
                                     "home_straight")},
    **{"rewards." + n: ANY for n in ("success", "failure", "step", "blocked", "timeout",
                                     "progress", "progress_prior", "potential",
                                     "potential_gamma")},
    "max_steps": ANY,
}
LEARNER_SETTINGS: dict[str, tuple | None] = {
    "alpha": ANY,
    "alpha_visits": (0.0,),  # per-visit learning rates: the reference only
    "gamma": ANY, "q_init": ANY, "bounded": ANY, "update_rule": ANY, "backoff": ANY,
    "epsilon.start": ANY, "epsilon.decay": ANY, "epsilon.floor": ANY,
    "epsilon.decay_every": ("episode",),  # per-step decay: the reference only
}


def settings_of(config, prefix: str = "") -> dict[str, Any]:
    """A config dataclass's fields as ``{name: value}``, nested dataclasses as
    ``outer.inner``."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(config):
        v = getattr(config, f.name)
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            out.update(settings_of(v, prefix + f.name + "."))
        else:
            out[prefix + f.name] = v
    return out


def world_settings(world) -> dict[str, Any]:
    """A world's settings under the names of :data:`WORLD_SETTINGS`."""
    return {**settings_of(world.flood, "flood."), **settings_of(world.sensors, "sensors."),
            **settings_of(world.rewards, "rewards."), "max_steps": world.max_steps}


def _within(allowed: dict[str, tuple | None], settings: dict[str, Any]) -> bool:
    for name, value in settings.items():
        if name not in allowed:
            return False
        values = allowed[name]
        if values is not ANY and value not in values:
            return False
    return True


def applies(learner, worlds=()) -> bool:
    """Whether the kernel runs this learner's training (and greedy evaluation) on ``worlds``
    exactly as the reference does: every setting of the learner and of each world is in the
    gate (:data:`LEARNER_SETTINGS`, :data:`WORLD_SETTINGS`) with a value the kernel runs, the
    learner has one or two estimators and no per-state action sets (bytes keys)."""
    if learner.action_count is not None or learner.n_tables not in (1, 2):
        return False
    if not _within(LEARNER_SETTINGS, settings_of(learner.config)):
        return False
    if learner.config.backoff in HOME_LEVELS and not all(w.sensors.home for w in worlds):
        return False  # its levels read the map prior, which these worlds' keys lack
    return all(_within(WORLD_SETTINGS, world_settings(w)) for w in worlds)


# --- CPython's random.Random (MT19937) --------------------------------------------------------
def mt_state(rng) -> np.ndarray:
    """``int64 (625,)``: a ``random.Random``'s 624 state words and its index."""
    version, internal, _ = rng.getstate()
    if version != 3 or len(internal) != 625:  # pragma: no cover - CPython's format since 2.4
        raise ValueError("unexpected random.Random state format")
    return np.array(internal, np.int64)


def set_mt_state(rng, mt: np.ndarray) -> None:
    """Put the kernel's MT19937 state back into ``rng`` (its Gaussian cache: none)."""
    rng.setstate((3, tuple(int(v) for v in mt), None))


@njit(cache=True, inline="always")
def _mt_twist(mt):
    """Refill the state as CPython's genrand_uint32 does (``_randommodule.c``), no modulo."""
    for kk in range(227):
        y = (mt[kk] & 0x80000000) | (mt[kk + 1] & 0x7FFFFFFF)
        mt[kk] = mt[kk + 397] ^ (y >> 1) ^ (0x9908B0DF if y & 1 else 0)
    for kk in range(227, 623):
        y = (mt[kk] & 0x80000000) | (mt[kk + 1] & 0x7FFFFFFF)
        mt[kk] = mt[kk - 227] ^ (y >> 1) ^ (0x9908B0DF if y & 1 else 0)
    y = (mt[623] & 0x80000000) | (mt[0] & 0x7FFFFFFF)
    mt[623] = mt[396] ^ (y >> 1) ^ (0x9908B0DF if y & 1 else 0)


@njit(cache=True, inline="always")
def _mt_u32(mt):
    i = mt[624]
    if i >= 624:
        _mt_twist(mt)
        i = 0
    y = mt[i]
    mt[624] = i + 1
    y ^= y >> 11
    y ^= (y << 7) & 0x9D2C5680
    y ^= (y << 15) & 0xEFC60000
    y ^= y >> 18
    return y & 0xFFFFFFFF


@njit(cache=True, inline="always")
def _rand(mt):
    """Draw as CPython's ``random()``: ``(a * 2**26 + b) / 2**53`` from two 32-bit outputs."""
    a = _mt_u32(mt) >> 5
    b = _mt_u32(mt) >> 6
    return (a * 67108864.0 + b) * (1.0 / 9007199254740992.0)


@njit(cache=True, inline="always")
def _hash(level, words, row, nw):
    """Of ``(level, key)``, the key as the ``nw`` 64-bit words ``words[row, :nw]`` (zero-padded):
    a multiply-xor per word and a final avalanche (splitmix64's), so the low bits the index
    uses mix all."""
    h = np.uint64(0x9E3779B97F4A7C15) ^ np.uint64(level)
    p = np.uint64(0xFF51AFD7ED558CCD)
    for j in range(nw):
        h = (h ^ words[row, j]) * p
        h ^= h >> np.uint64(29)
    h ^= h >> np.uint64(33)
    h *= np.uint64(0xC4CEB9FE1A85EC53)
    h ^= h >> np.uint64(33)
    return h


@njit(cache=True, inline="always")
def _find(index, ekw, elen, elev, level, words, row, nw, length, hv):
    """Entry id of ``(level, key)`` (the key: ``words[row, :nw]``; ``hv``: its :func:`_hash`),
    or ``-(slot + 2)`` for the free slot it would take."""
    mask = index.shape[0] - 1
    s = np.int64(hv & np.uint64(mask))
    while True:
        e = index[s]
        if e == _EMPTY:
            return -(s + 2)
        if elev[e] == level and elen[e] == length:
            same = True
            for j in range(nw):
                if ekw[e, j] != words[row, j]:
                    same = False
                    break
            if same:
                return e
        s = (s + 1) & mask


@njit(cache=True, inline="always")
def _insert(index, ekw, elen, elev, counts, level, words, row, nw, length, found):
    """Add the entry whose free slot :func:`_find` returned as ``found``; its id."""
    e = counts[0]
    counts[0] = e + 1
    index[-(found + 2)] = e
    for j in range(nw):
        ekw[e, j] = words[row, j]
    elen[e] = length
    elev[e] = level
    return e


@njit(cache=True)
def _reindex(index, elen, elev, ekeys, n):
    ekw = ekeys.view(np.uint64)
    index[:] = _EMPTY
    mask = index.shape[0] - 1
    for e in range(n):
        s = np.int64(_hash(elev[e], ekw, e, (elen[e] + 7) // 8) & np.uint64(mask))
        while index[s] != _EMPTY:
            s = (s + 1) & mask
        index[s] = e


class KernelTables:
    """The learner's (back-off) tables as arrays: entries ``(level, key)`` in one hash.

    ``rows[X, e]``: estimator ``X``'s values at entry ``e``; ``present[X, e]``: whether entry
    ``e`` is in ``X``'s table at its level (the reference's ``key in tables[level * nt + X]``).
    """

    def __init__(self, n_tables: int, n_actions: int, key_width: int, q_init: float,
                 capacity: int = 1 << 12):
        cap = 1 << max(4, int(math.ceil(math.log2(max(2, capacity)))))
        self.n_tables, self.n_actions, self.key_width = n_tables, n_actions, key_width
        self.q_init = float(q_init)
        self.index = np.full(2 * cap, _EMPTY, np.int64)
        self.ekeys = np.zeros((cap, key_width), np.uint8)
        self.elen = np.zeros(cap, np.int64)
        self.elev = np.zeros(cap, np.int64)
        self.rows = np.full((n_tables, cap, n_actions), self.q_init, np.float64)
        self.present = np.zeros((n_tables, cap), np.bool_)
        self.counts = np.zeros(1, np.int64)  # entries in use

    @property
    def n(self) -> int:
        return int(self.counts[0])

    @property
    def capacity(self) -> int:
        return self.ekeys.shape[0]

    def reserve(self, extra: int) -> None:
        """Make room for ``extra`` more entries (doubling, load factor <= 1/2)."""
        need = self.n + int(extra)
        if need <= self.capacity:
            return
        cap = self.capacity
        while cap < need:
            cap *= 2
        n = self.n

        ek = np.zeros((cap, self.key_width), np.uint8)
        ek[:n] = self.ekeys[:n]
        self.ekeys = ek
        for name in ("elen", "elev"):
            b = np.zeros(cap, np.int64)
            b[:n] = getattr(self, name)[:n]
            setattr(self, name, b)
        rows = np.full((self.n_tables, cap, self.n_actions), self.q_init, np.float64)
        rows[:, :n] = self.rows[:, :n]
        self.rows = rows
        pres = np.zeros((self.n_tables, cap), np.bool_)
        pres[:, :n] = self.present[:, :n]
        self.present = pres
        self.index = np.full(2 * cap, _EMPTY, np.int64)
        _reindex(self.index, self.elen, self.elev, self.ekeys, n)

    # --- to and from the reference learner's dicts -------------------------------------------
    @classmethod
    def from_learner(cls, learner, key_width: int) -> "KernelTables":
        nt, nl = learner.n_tables, learner.n_levels
        per_level: list[list] = []
        for lv in range(nl):
            seen: dict = {}
            for x in range(nt):
                for k in learner.tables[lv * nt + x]:
                    seen.setdefault(k, None)
            per_level.append(list(seen))
        total = sum(len(k) for k in per_level)
        kt = cls(nt, learner.n_actions, key_width, learner.config.q_init, capacity=total + 64)
        e = 0
        for lv, keys in enumerate(per_level):
            for k in keys:
                if not isinstance(k, (bytes, bytearray)) or len(k) > key_width:
                    raise ValueError("the kernel needs bytes states of the hazard world's key")
                kt.ekeys[e, :len(k)] = np.frombuffer(k, np.uint8)
                kt.elen[e], kt.elev[e] = len(k), lv
                for x in range(nt):
                    row = learner.tables[lv * nt + x].get(k)
                    if row is not None:
                        kt.rows[x, e] = row
                        kt.present[x, e] = True
                e += 1
        kt.counts[0] = total
        _reindex(kt.index, kt.elen, kt.elev, kt.ekeys, total)
        return kt

    def to_learner(self, learner) -> None:
        """Replace the learner's dicts by these tables' contents (entries in insertion order)."""
        nt, n = self.n_tables, self.n
        tables: list[dict] = [{} for _ in range(nt * learner.n_levels)]
        ekeys, elen, elev = self.ekeys, self.elen.tolist(), self.elev.tolist()
        rows = [self.rows[x, :n].tolist() for x in range(nt)]
        present = [self.present[x, :n].tolist() for x in range(nt)]
        raw = ekeys[:n].tobytes()
        w = self.key_width
        for e in range(n):
            k = raw[e * w:e * w + elen[e]]
            lv = elev[e]
            for x in range(nt):
                if present[x][e]:
                    tables[lv * nt + x][k] = rows[x][e]
        learner.tables = tables
        learner.visits = [{} for _ in range(nt * learner.n_levels)]


@njit(cache=True)
def file_rows(rows, present, elev, order, lv, q_init, out_q, out_in):
    """One table's members of the Q-table file (:func:`~segway_agent.qtable.save_learner`):
    row ``i`` is entry ``order[i]``'s values where the entry is in the table (``present``) at
    level ``lv``, else ``q_init``; ``out_in[i]`` says which. (NumPy's ``where`` over gathered
    copies did this in three passes.)"""
    A = out_q.shape[1]
    for i in range(order.shape[0]):
        e = order[i]
        if present[e] and elev[e] == lv:
            out_in[i] = True
            for a in range(A):
                out_q[i, a] = rows[e, a]
        else:
            out_in[i] = False
            for a in range(A):
                out_q[i, a] = q_init


@njit(cache=True)
def file_keys(ekeys, elen, order, out):
    """The file's states: entry ``order[i]``'s key bytes (its first ``elen`` bytes), one after
    the other into ``out``."""
    k = 0
    for i in range(order.shape[0]):
        e = order[i]
        for j in range(elen[e]):
            out[k] = ekeys[e, j]
            k += 1


# --- the world, as records ----------------------------------------------------------------------
class CellWorlds(NamedTuple):
    """One cell's worlds (same size, sensors and flood) for the kernel: their
    :class:`hazard_sim.core.WorldView` arrays stacked per map (``[m]``: map ``m``), the flood's
    per-map state and the shared limits. ``P``: padded cells."""

    static: np.ndarray    # uint8 (maps, P)
    allowed: np.ndarray   # uint8 (maps, P * 8)
    safe: np.ndarray      # uint8 (maps, P)
    sonar: np.ndarray     # uint8 (maps, h * w * 4)
    zone: np.ndarray      # float64 (maps, P), or (maps, 1) without shaping or the map prior
    work: np.ndarray      # int32 (maps, P): flood E's stamped working fields (kept clean)
    first: np.ndarray     # int64 (maps, k*k): per map the station's first arrivals [ticks]
    region: np.ndarray    # int64 (P,): station region per padded cell (-1: none)
    stencil: np.ndarray   # int32 (2r+1, 2r+1): flood E's disc (hazard_sim.floods.disc_stencil)
    spans: np.ndarray     # int64 (2r+1,): the disc's half-width per row
    steps: np.ndarray     # int64 (8,): padded-index change per action
    dx: np.ndarray        # int64 (8,)
    dy: np.ndarray        # int64 (8,)
    rewards: RewardTerms
    shaping: bool
    stamp: bool           # flood E's bounded Euclidean discs are stamped per episode
    fresh: bool           # a whole field per episode, from Python (E geodesic / unbounded)
    width: int
    height: int
    W: int
    pad: int
    n: int                # window side
    half: int
    use_station: bool
    kk: int               # station regions k * k
    forecast: int
    max_steps: int
    nA: int               # actions
    onset: int
    home: bool            # the map prior (hazard_sim.core.home_plan) ends the key
    recall: bool          # the map prior remembers the water seen (hazard_sim.core.recall_*)
    margin: int           # sensors.recall_margin [cells] (0 when recall_margin_cost is 0)
    margin_cost: int      # sensors.recall_margin_cost [moves]
    straight: bool        # sensors.home_straight: the prior's first move by a straight-line tie-break
    far: float            # what a cut-off cell's zone distance reads [moves]


class Episodes(NamedTuple):
    """Episodes to play: episode ``i`` on map ``map_of[i]`` from cell ``starts[i]`` reading
    arrival field ``fields[field_of[i]]``; flood E's pings ``counts[offs[i, 0]:offs[i+1, 0]]``
    (per tick) at cells ``cells[offs[i, 1]:offs[i+1, 1]]``."""

    map_of: np.ndarray    # int64 (n,)
    field_of: np.ndarray  # int64 (n,)
    starts: np.ndarray    # int64 (n, 2): (x, y)
    counts: np.ndarray    # int64
    cells: np.ndarray     # int64: flat map cells y * w + x
    offs: np.ndarray      # int64 (n + 1, 2)
    fields: np.ndarray    # int32 (fields, P)


class PairDraws(NamedTuple):
    """What the kernel needs to draw each training episode's pair and flood E's pings itself."""

    draw: bool
    pairs: np.ndarray     # int64 (maps, pairs, 4): sx, sy, gx, gy
    npairs: np.ndarray    # int64 (maps,)
    cand: np.ndarray      # int64 (maps, cells): the open cells a ping may start on
    ncand: np.ndarray     # int64 (maps,)
    ping_rate: float


class Tables(NamedTuple):
    """:class:`KernelTables`' arrays (rebuilt after every growth)."""

    slots: np.ndarray     # the hash index (``KernelTables.index``): an entry id per slot
    ekeys: np.ndarray
    elen: np.ndarray
    elev: np.ndarray
    rows: np.ndarray
    present: np.ndarray
    counts: np.ndarray


class LearnerParams(NamedTuple):
    """The learner's constants; its changing state is ``lstate`` = [epsilon, decays, episodes,
    updates, next_table] (float64, updated in place) and ``mt`` (its ``random.Random``)."""

    alpha: float
    gamma: float
    q_init: float
    bounded: bool
    coin: bool            # Double-Q's table by a coin (else alternate)
    eps_decay: float
    eps_floor: float
    nt: int               # estimators: 2 Double-Q, 1 Q
    kinds: np.ndarray     # int64: the back-off levels' kinds (LEVEL_NEAR / LEVEL_LAYOUT)
    near: bool            # every level near / layout (:func:`near_only`)


def learner_params(learner) -> LearnerParams:
    c = learner.config
    kinds = level_kinds(c.backoff)
    return LearnerParams(float(c.alpha), float(c.gamma), float(c.q_init), bool(c.bounded),
                         c.update_rule == "random", float(c.epsilon.decay),
                         float(c.epsilon.floor), int(learner.n_tables), kinds,
                         near_only(kinds))


def _tables(kt: "KernelTables") -> Tables:
    return Tables(kt.index, kt.ekeys, kt.elen, kt.elev, kt.rows, kt.present, kt.counts)


class WorldArrays:
    """Builds :class:`CellWorlds` from one cell's worlds (their public
    :meth:`~hazard_sim.world.HazardWorld.view`, ``flood_field`` and ``flood_draws``), and per
    map the arrival field (flood types A-D: fixed) or its base (E: the map's initial hazard,
    pings stamped per episode)."""

    def __init__(self, worlds):
        w0 = worlds[0]
        self.worlds = worlds
        views = [wd.view() for wd in worlds]
        v0 = views[0]
        margin, margin_cost = worlds[0].sensors.recall_margins
        h, w = v0.height, v0.width
        self.h, self.w, self.pad, self.W = h, w, v0.pad, v0.W
        self.max_steps = v0.max_steps
        sc = w0.sensors
        self.key_len = sc.key_size
        m = len(worlds)
        P = v0.static.size
        kk = v0.regions
        fc = w0.flood
        self.kind = fc.kind
        cap = fc.radius_cap(w0.map)
        stamp = fc.kind == "E" and fc.spread == "euclidean" and math.isfinite(cap)
        self.stamp = stamp
        self.fresh = fc.kind == "E" and not stamp  # a field per episode, from Python
        self.fields = np.full((m, P), NEVER, np.int32)
        first = np.full((m, kk), NEVER, np.int64)
        for i, wd in enumerate(worlds):
            if stamp:  # the base field: the initial hazard; pings stamped per episode
                base = np.full(wd.map.shape, NEVER, np.int32)
                base[wd.map.hazard] = 0
                base[wd.map.obstacles | wd.map.safe] = CLOSED  # no ping floods them
                self.fields[i] = self._padded(base)
                base[base == CLOSED] = NEVER
                field = base
            elif fc.kind != "E":  # A-D draw nothing: one field per map, as the world caches it
                field = wd.flood_field(None)
                self.fields[i] = self._padded(field)
            else:
                continue
            stn = ObservationStation(wd.map.shape, sc.regions, sc.forecast)
            stn.prepare(field)
            first[i] = stn.first_arrival
        if stamp:
            stencil = disc_stencil(cap, fc.speed)
            r = stencil.shape[0] // 2
            # the disc's half-width per row (a disc row is one run of cells)
            spans = np.array([int((row < 2**30).sum()) // 2 for row in stencil], np.int64)
            assert all((stencil[dy, r - sp:r + sp + 1] < 2**30).all()
                       for dy, sp in enumerate(spans))
            work = self.fields.copy()
        else:
            stencil, spans = np.zeros((1, 1), np.int32), np.zeros(1, np.int64)
            work = np.zeros((m, 1), np.int32)
        self.cell = CellWorlds(
            static=np.stack([v.static for v in views]).astype(np.uint8),
            allowed=np.stack([v.allowed for v in views]).astype(np.uint8),
            safe=np.stack([v.safe for v in views]).astype(np.uint8),
            sonar=np.stack([v.sonar for v in views]).astype(np.uint8),
            zone=(np.stack([v.zone for v in views]).astype(np.float64) if v0.zone.size
                  else np.zeros((m, 1), np.float64)),
            work=work, first=first, region=v0.region, stencil=stencil, spans=spans,
            steps=v0.steps, dx=v0.dx, dy=v0.dy, rewards=v0.rewards, shaping=bool(v0.shaping),
            stamp=bool(stamp), fresh=bool(self.fresh), width=int(w), height=int(h), W=int(v0.W),
            pad=int(v0.pad), n=int(v0.window), half=int(v0.half),
            use_station=bool(v0.use_station), kk=int(kk), forecast=int(v0.forecast),
            max_steps=int(v0.max_steps), nA=len(ACTIONS), onset=int(v0.onset),
            home=bool(v0.home), recall=bool(worlds[0].sensors.recall),
            margin=int(margin), margin_cost=int(margin_cost), straight=bool(sc.home_straight),
            far=float(UNREACHABLE_DISTANCE * (w + h)))

    def _padded(self, field, fill=NEVER):
        p = self.pad
        out = np.full((self.h + 2 * p, self.W), fill, np.int32)
        out[p:p + self.h, p:p + self.w] = field
        return out.ravel()

    def draw(self, m: int, rng):
        """The random part of map ``m``'s next episode, drawn from ``rng`` exactly as
        ``HazardWorld.reset(rng, ...)`` draws it: flood E's ``(counts, cells)``
        (:meth:`~hazard_sim.world.HazardWorld.flood_draws`), or for E's geodesic or unbounded
        pings the whole padded field; ``None`` for A-D, which draw nothing."""
        if self.kind != "E":
            return None
        wd = self.worlds[m]
        if self.stamp:
            return wd.flood_draws(rng)
        return self._padded(wd.flood_field(rng))

    def pack(self, map_ids, draws, starts) -> Episodes:
        """The :class:`Episodes` on maps ``map_ids`` from cells ``starts`` with the
        :meth:`draw` results ``draws``."""
        map_of = np.asarray(map_ids, np.int64)
        n = len(map_of)
        starts = np.asarray(starts, np.int64).reshape(n, 2)
        offs = np.zeros((n + 1, 2), np.int64)
        none = np.zeros(0, np.int64)
        if self.stamp:
            np.cumsum([len(d[0]) for d in draws], out=offs[1:, 0])
            np.cumsum([len(d[1]) for d in draws], out=offs[1:, 1])
            counts = np.concatenate([d[0] for d in draws]).astype(np.int64) if n else none
            cells = np.concatenate([d[1] for d in draws]).astype(np.int64) if n else none
            return Episodes(map_of, map_of, starts, counts, cells, offs, self.fields)
        if self.fresh:
            return Episodes(map_of, np.arange(n, dtype=np.int64), starts, none, none, offs,
                            np.stack(draws))
        return Episodes(map_of, map_of, starts, none, none, offs, self.fields)


def level_kinds(backoff: str) -> np.ndarray:
    return np.array(_LEVEL_KINDS[backoff], np.int64)


# --- the episode ------------------------------------------------------------------------------
@njit(**_LEAF)
def _ping_due(sp, counts, onset, limit):
    """Move the stamping cursor ``sp`` (as in :func:`_stamp_until`) past the ticks born at
    ``<= limit`` that bore no ping; whether a ping born at ``<= limit`` is left to stamp. The
    episode loops call this every tick and :func:`_stamp_until` only when it says so: entering
    that (inlined, it binds the ``CellWorlds`` record's arrays) every tick cost 16
    reference-count calls a step on flood E. A leaf: it calls nothing compiled."""
    k = sp[0]
    while k < sp[1] and counts[k] == 0 and onset + 1 + k - sp[4] <= limit:
        k += 1
    sp[0] = k
    return k < sp[1] and onset + 1 + k - sp[4] <= limit


@njit(cache=True, inline="always")
def _stamp_until(cw, limit, sp, counts, cells, field, first):
    """Stamp flood E's pings born at ticks <= ``limit`` that are not stamped yet (``sp`` =
    [next tick index, its end, next cell, cells end, first tick index]) into ``field``, and
    (with the station in the key) keep ``first``, the station's per-region first arrival, up
    to date. A ping born at ``b`` only sets arrivals >= ``b``, so the field is exact for every
    test ``arrival <= t`` with ``t <= limit``. Closed cells hold ``CLOSED`` and are never
    lowered."""
    stencil, spans, region = cw.stencil, cw.spans, cw.region
    w, h, W, pad, onset, use_first = cw.width, cw.height, cw.W, cw.pad, cw.onset, cw.use_station
    r = (stencil.shape[0] - 1) // 2
    k, kend, q = sp[0], sp[1], sp[2]
    while k < kend and onset + 1 + (k - sp[4]) <= limit:
        born = onset + 1 + (k - sp[4])
        for _ in range(counts[k]):
            cell = cells[q]
            q += 1
            cx, cy = cell % w, cell // w
            for dy in range(max(-r, -cy), min(r, h - 1 - cy) + 1):  # the disc, clipped
                half = spans[dy + r]
                row = (cy + dy + pad) * W + cx + pad
                srow = stencil[dy + r]
                for dx in range(max(-half, -cx), min(half, w - 1 - cx) + 1):
                    v = srow[dx + r] + born
                    idx = row + dx
                    if v < field[idx]:
                        field[idx] = v
                        if use_first:
                            g = region[idx]
                            if g >= 0 and v < first[g]:
                                first[g] = v
        k += 1
    sp[0], sp[2] = k, q


@njit(cache=True)
def _unstamp(cw, sp, cells, field, base):
    """Undo this episode's stamps: copy ``base`` back over every disc stamped so far (``sp``
    as in :func:`_stamp_until`, from the episode's first ping), so ``field`` is the map's base
    field again without copying the whole map."""
    spans, w, h, W, pad = cw.spans, cw.width, cw.height, cw.W, cw.pad
    r = (cw.stencil.shape[0] - 1) // 2
    q0, q1 = sp[5], sp[2]
    for q in range(q0, q1):
        cell = cells[q]
        cx, cy = cell % w, cell // w
        for dy in range(max(-r, -cy), min(r, h - 1 - cy) + 1):
            half = spans[dy + r]
            row = (cy + dy + pad) * W + cx + pad
            for dx in range(max(-half, -cx), min(half, w - 1 - cx) + 1):
                field[row + dx] = base[row + dx]


@njit(cache=True)
def _episode_start(cw, ev, ep, m, first, sp):
    """Episode ``ep``'s arrival field (a fixed row of ``ev.fields``, or map ``m``'s working
    copy of its base row, to stamp into) and its station first arrivals; ``sp``: the stamping
    cursor of :func:`_stamp_until`."""
    kk = cw.kk
    first[:kk] = cw.first[m, :kk]
    if not cw.stamp:
        field = ev.fields[ev.field_of[ep]]
        if cw.fresh and cw.use_station:  # a fresh field per episode: its first arrivals
            _first_arrivals(field, cw.region, first)
        return field
    offs = ev.offs
    sp[0], sp[1] = offs[ep, 0], offs[ep + 1, 0]
    sp[2], sp[3] = offs[ep, 1], offs[ep + 1, 1]
    sp[4], sp[5] = offs[ep, 0], offs[ep, 1]
    return cw.work[m]  # map m's working copy of its base field, clean (see _unstamp)


@njit(cache=True)
def _first_arrivals(field, region, out):
    out[:] = NEVER
    for i in range(field.shape[0]):
        g = region[i]
        if g >= 0 and field[i] < out[g]:
            out[g] = field[i]


_observation_key = njit(cache=True, inline="always")(core.observation_key)
_station_codes = njit(cache=True, inline="always")(core.station_codes)


@njit(**_LEAF)
def _make_key(kb, row, svec, static, field, sonar, first, tick, i, x, y, w, W, n, half,
              use_station, kk, forecast, wet):
    """The observation key (``HazardWorld.key``: :func:`hazard_sim.core.observation_key`)
    into row ``row`` of ``kb``, but for the map prior (:func:`_add_home`); its length. The window is read
    from the static codes and the arrival field (``HazardWorld`` keeps a live code array
    instead; the parity tests hold the two equal): a cell reads hazard (2) once its arrival
    tick has come (water only enters free cells, code 0, so the code is ``static | 2``; a
    stamped field's closed cells hold ``CLOSED``). Bit ``r`` of ``wet[0]`` / bit ``c`` of
    ``wet[1]``: whether window row ``r`` / column ``c`` holds hazard (for the back-off keys'
    water directions). ``svec``: a work array for the station's region codes
    (:func:`hazard_sim.core.station_codes`)."""
    buf = kb[row]
    r0 = i - half * W - half
    L = 0
    rows = np.uint64(0)
    cols = np.uint64(0)
    for r in range(n):
        base = r0 + r * W
        for c in range(n):
            j = base + c
            f = field[j]
            if f <= tick and f >= 0:
                buf[L] = static[j] | HAZARD_CODE
                rows |= np.uint64(1) << np.uint64(r)
                cols |= np.uint64(1) << np.uint64(c)
            else:
                v = static[j]
                buf[L] = v
                if v == HAZARD_CODE:  # pragma: no cover - hazard cells arrive at tick 0
                    rows |= np.uint64(1) << np.uint64(r)
                    cols |= np.uint64(1) << np.uint64(c)
            L += 1
    wet[0] = rows
    wet[1] = cols
    ks = 0
    if use_station:
        _station_codes(svec, first, kk, tick, forecast)
        ks = kk
    return _observation_key(buf, L, sonar, (y * w + x) * 4, svec, ks)


@njit(cache=True, inline="always")
def _add_home(cw, buf, L, static, saf, zone, rc, rst, i):
    """With ``home``, the map prior ends the key (``buf[:L]``, its window first, as
    :func:`_make_key` wrote it): :func:`hazard_sim.core.home_plan` of that window on the map's
    padded ``zone`` distances, or with recall (``cw.recall``) on the distances without the
    water seen so far (:func:`_recall`; called once per tick, as ``HazardWorld`` observes), its
    first move by ``cw.straight``. Returns the key's length."""
    W, n = cw.W, cw.n
    r0 = i - cw.half * W - cw.half
    zuse = zone
    if cw.recall:
        zuse = _recall(cw, buf, static, saf, zone, rc, rst, i, r0)
    a, g = _home_plan(buf, zuse, r0, W, n, cw.straight)
    buf[L] = a
    buf[L + 1] = g
    return L + 2


_sonar_bins = njit(cache=True)(core.sonar_bins)


# the engine's window search and the two plans' choices (hazard_sim.core), compiled
_window_search = njit(cache=True)(core.window_search)
_west_target = njit(cache=True)(core.west_target)
_home_choice = njit(cache=True)(core.home_choice)
_straight_first = njit(cache=True)(core.straight_first)
_wet_ring = njit(cache=True)(core.wet_ring)
_WEST_ORDER = core.WEST_ORDER
_HOME_ORDER = core.HOME_ORDER


@njit(cache=True)
def _work(nn):
    """A window search's work arrays: dist (-1), first (NO_WAY), queue."""
    return np.full(nn, -1, np.int64), np.full(nn, core.NO_WAY, np.int64), np.empty(nn, np.int64)


@njit(cache=True)
def _west_plan(src, n):
    """:func:`hazard_sim.core.west_plan` of the window ``src[:n*n]``."""
    dist, first, queue = _work(n * n)
    tail = _window_search(src, n, _WEST_ORDER, dist, first, queue)
    return _west_target(n, dist, first, queue, tail)


@njit(cache=True, inline="always")
def _water_dirs(wet, c):
    """The water-directions byte of the ``near`` key from the window's wet rows / columns."""
    below = (np.uint64(1) << np.uint64(c)) - np.uint64(1)  # rows / columns 0 .. c-1
    north = 1 if wet[0] & below else 0
    west = 1 if wet[1] & below else 0
    south = 1 if wet[0] >> np.uint64(c + 1) else 0
    east = 1 if wet[1] >> np.uint64(c + 1) else 0
    return north | (east << 1) | (south << 2) | (west << 3)


@njit(cache=True)
def _home_plan(win, zone, z0, zs, n, straight):
    """:func:`hazard_sim.core.home_plan`: the map prior."""
    dist, first, queue = _work(n * n)
    tail = _window_search(win, n, _HOME_ORDER, dist, first, queue)
    k, gain = _home_choice(zone, z0, zs, n, dist, queue, tail)
    if k == 0:
        return core.NO_WAY, 0
    if straight:
        return _straight_first(win, n, dist, queue, k, first), gain
    return first[queue[k]], gain


_open_moves = njit(cache=True)(core.open_moves)  # the shield's open moves
_recall_observe = njit(cache=True)(core.recall_observe)
_recall_distance = njit(cache=True)(core.recall_distance)


@njit(cache=True)
def _recall_work(cw):
    """:func:`_recall`'s memory and scratch (``rc``, ``rst``; one-element dummies without
    recall)."""
    P = cw.static.shape[1] if cw.recall else 1
    H = 9 * P if cw.margin_cost else 1  # the margin's Dijkstra: its bucket queue's entries
    rst = np.zeros(3, np.int64)
    return (np.zeros(P, np.uint8), np.zeros(P, np.float64), np.zeros(P, np.int64),
            np.zeros(H, np.int64), np.zeros(H, np.int64)), rst


@njit(cache=True, inline="always")
def _recall(cw, win, static, saf, zone, rc, rst, i, r0):
    """``HazardWorld._observe`` then ``_prior_zone``: the window into the memory of water
    (``rc[0]``: seen, one per padded cell; ``cw.margin`` round it), the distances without it
    (``rc[1]``, ``cw.margin_cost``) recomputed when a newly seen cell was on a way home; the
    static ``zone`` until then and where the robot (padded cell ``i``) is cut off. ``rst`` =
    [dirty, recomputed, whether the key read ``rc[1]``]; a new episode sets ``rc[0]`` and
    ``rst[:2]`` to 0. ``rc[3]``, ``rc[4]``: the margin's bucket-queue scratch."""
    seen = rc[0]
    known = rc[1]
    W, far = cw.W, cw.far
    if _recall_observe(win, seen, known if rst[1] else zone, r0, W, cw.n, far, cw.margin):
        rst[0] = 1
    if rst[0]:
        _recall_distance(static, seen, saf, W, far, known, rc[2], cw.margin_cost, rc[3], rc[4])
        rst[0] = 0
        rst[1] = 1
    if rst[1] and known[i] < far:
        rst[2] = 1
        return known
    rst[2] = 0
    return zone


_level_key_of = njit(cache=True, inline="always")(core.level_key)


@njit(cache=True)
def _level_key(kind, src, n, out, wet, hoff):
    """Back-off key of kind ``kind`` of the exact key ``src`` (window ``src[:n*n]``, then the 4
    sonar ranges; with the map prior, its two bytes at ``src[hoff:hoff + 2]``) into ``out``:
    :func:`hazard_sim.core.level_key`, with the water directions read off ``wet`` (the wet rows
    and columns :func:`_make_key` noted) and the other inputs computed only for the kinds that
    read them."""
    wd = _water_dirs(wet, n // 2)
    ring = _wet_ring(src, n) if kind == LEVEL_HEADING or kind == LEVEL_COMPASS else 0
    fa, prog = 0, 0
    if kind == LEVEL_PLAN or kind == LEVEL_HEADING:
        fa, prog = _west_plan(src, n)
    bins = 0
    if kind == LEVEL_ROUTE or kind == LEVEL_PLAN or kind == LEVEL_HOME:
        bins = _sonar_bins(src, n * n)
    return _level_key_of(kind, src, n, out, wd, ring, fa, prog, bins, hoff)


# The per-step helpers below take the key buffers whole with a row (``kb[row]``: level
# ``lv`` of buffer set ``p`` is row ``p * nl + lv``) and, but for ``_levels`` (the back-offs
# other than near / layout), call no other compiled function (their callees are inlined).
# A numba function increments and decrements (an atomic instruction and a call each) the
# reference count of every array argument it is passed and of every view it makes. These
# leaves, and _make_key and _ping_due, allocate nothing and keep no array beyond the call, so
# they are compiled without numba's runtime (``_nrt=False``, see _LEAF): their reference-count
# operations are no-ops. A gdb count on 128x128 E: 27.4 of those calls per training step
# before, 1.1 after (the rest are _train_episodes' own).


@njit(cache=True)
def _levels(kinds, kb, klen, base, n, wet):
    """Fill the back-off keys (rows ``base + 1 ..``) from the exact key in row ``base`` (the
    map prior, when the key has one, is its last two bytes)."""
    for lv in range(1, kinds.shape[0] + 1):
        klen[base + lv] = _level_key(kinds[lv - 1], kb[base], n, kb[base + lv], wet,
                                     klen[base] - 2)


@njit(**_LEAF)
def _levels_near(kinds, kb, klen, base, n, wet):
    """:func:`_levels` for keys whose levels are all ``near`` or ``layout`` (they read only the
    window and the water directions)."""
    wd = _water_dirs(wet, n // 2)
    for lv in range(1, kinds.shape[0] + 1):
        klen[base + lv] = _level_key_of(kinds[lv - 1], kb[base], n, kb[base + lv], wd, 0, 0,
                                        0, 0, klen[base] - 2)


def near_only(kinds) -> bool:
    """Whether :func:`_levels_near` serves the back-off ``kinds``."""
    return all(int(k) in (LEVEL_NEAR, LEVEL_LAYOUT) for k in kinds)


@njit(**_LEAF)
def _lookup_ids(index, ekw, elen, elev, kw64, klen, base, nl, ids, kh, rows, present):
    """Every level's entry id (or free slot) of the keys in rows ``base ..`` of ``kw64``;
    ``kh``: their hashes (same rows). Each read of the tables waits on the one before (the
    slot, then the entry's level, length and key, then its values), so the levels' reads are
    started together: every level's slot first, then every first candidate's entry and values
    (:func:`_prefetch`: hints only), then the searches."""
    mask = index.shape[0] - 1
    for lv in range(nl):
        row = base + lv
        kh[row] = _hash(lv, kw64, row, (klen[row] + 7) // 8)
        _prefetch(index, np.int64(kh[row] & np.uint64(mask)))
    nt, cap, nA = rows.shape[0], rows.shape[1], rows.shape[2]
    kw = ekw.shape[1]
    for lv in range(nl):
        e = index[np.int64(kh[base + lv] & np.uint64(mask))]
        if e >= 0:
            _prefetch(elev, e)
            _prefetch(elen, e)
            _prefetch(ekw, e * kw)
            for x in range(nt):
                _prefetch(present, x * cap + e)
                _prefetch(rows, (x * cap + e) * nA)
                _prefetch(rows, (x * cap + e) * nA + nA - 1)
    for lv in range(nl):
        row = base + lv
        nw = (klen[row] + 7) // 8
        ids[row] = _find(index, ekw, elen, elev, lv, kw64, row, nw, klen[row], kh[row])


@njit(cache=True, inline="always")
def _row_of(rows, present, x, ids, base, nl):
    """Estimator ``x``'s row: the finest level whose entry (``ids[base + lv]``) is in ``x``'s
    table; -1 if none."""
    for lv in range(nl):
        e = ids[base + lv]
        if e >= 0 and present[x, e]:
            return e
    return -1


@njit(cache=True, inline="always")
def _value(rows, x, e, a, q_init):
    return q_init if e < 0 else rows[x, e, a]


@njit(**_LEAF)
def _argmax(q, nA, mt):
    """Index of the largest ``q[:nA]``, ties at random (``best[int(random() * len(best))]``)."""
    m = q[0]
    for a in range(1, nA):
        if q[a] > m:
            m = q[a]
    cnt = 0
    first = -1
    for a in range(nA):
        if q[a] == m:
            if cnt == 0:
                first = a
            cnt += 1
    if cnt == 1:
        return first
    pick = int(_rand(mt) * cnt)
    for a in range(nA):
        if q[a] == m:
            if pick == 0:
                return a
            pick -= 1
    return first  # pragma: no cover


@njit(**_LEAF)
def _values(rows, present, nt, ids, base, nl, q_init, nA, q):
    """The policy's values (Double-Q: ``QA + QB``) into ``q``, for the entries
    ``ids[base : base + nl]``."""
    e0 = _row_of(rows, present, 0, ids, base, nl)
    if nt == 2:
        e1 = _row_of(rows, present, 1, ids, base, nl)
        for a in range(nA):
            q[a] = _value(rows, 0, e0, a, q_init) + _value(rows, 1, e1, a, q_init)
    else:
        for a in range(nA):
            q[a] = _value(rows, 0, e0, a, q_init)


# the engine's step (hazard_sim.core), compiled: the same functions HazardWorld.step calls
_move = njit(cache=True)(core.move)
_status_after_move = njit(cache=True)(core.status_after_move)
_status_after_tick = njit(cache=True)(core.status_after_tick)
_reward = njit(cache=True)(core.reward)


@njit(cache=True, inline="always")
def _step(cw, sta, allo, saf, field, zon, zpr, st, a):
    """``HazardWorld.step`` on map arrays ``sta`` (codes), ``allo`` (moves), ``saf`` (safe),
    ``zon`` (zone distance), ``zpr`` (the distances the map prior read before the step: ``zon``
    without recall) and the episode's arrival ``field``: move, advance a tick, reward,
    with :mod:`hazard_sim.core`'s functions. ``st`` = [i, x, y, tick, status, blocked].
    Returns the reward."""
    i0 = st[0]
    tick = st[3]
    i, blocked = _move(allo, cw.steps, i0, a)
    if blocked:
        st[5] = 1
    else:
        st[5] = 0
        st[0] = i
        st[1] += cw.dx[a]
        st[2] += cw.dy[a]
    # a cell is hazard at tick t once its arrival tick has come (initial hazard: arrival 0)
    status = _status_after_move(saf[i], field[i] <= tick or sta[i] == HAZARD_CODE)
    tick += 1
    st[3] = tick
    status = _status_after_tick(status, field[i] <= tick, tick, cw.max_steps)
    st[4] = status
    if cw.shaping:
        if cw.rewards.progress_prior != 0.0:
            return _reward(cw.rewards, status, blocked, True, zon[i0], zon[i], zpr[i0], zpr[i])
        return _reward(cw.rewards, status, blocked, True, zon[i0], zon[i], 0.0, 0.0)
    return _reward(cw.rewards, status, blocked, False, 0.0, 0.0, 0.0, 0.0)


@njit(cache=True)
def _train_episodes(cw, ev, pd, rng, tb, lp, lstate, mt, ep_start, out_status):
    """One call = the episodes of one training iteration; see the module docstring.

    cw: :class:`CellWorlds`; ev: :class:`Episodes`; pd: :class:`PairDraws`, with ``pd.draw``
    each episode draws its pair index and (flood E) its pings from ``rng`` exactly as
    ``train`` and ``HazardWorld.reset`` draw them (numba's NumPy ``Generator`` methods, checked
    against NumPy's by :func:`draws_match`); otherwise they come in ``ev``. tb:
    :class:`Tables`; lp: :class:`LearnerParams`; lstate = [epsilon, decays, episodes, updates,
    next_table] (float64; updated in place); mt: the learner's MT19937 state.
    Plays episodes ``ep_start ..``; returns the index of the first one not played, early when
    the tables might fill during the next (the caller grows them and calls again).
    """
    index, ekeys, elen, elev, rows, present, counts = (tb.slots, tb.ekeys, tb.elen, tb.elev,
                                                       tb.rows, tb.present, tb.counts)
    w, W, n, half = cw.width, cw.W, cw.n, cw.half
    use_station, kk, forecast, max_steps, nA = cw.use_station, cw.kk, cw.forecast, \
        cw.max_steps, cw.nA
    stamp = cw.stamp
    alpha, gamma, q_init = lp.alpha, lp.gamma, lp.q_init
    bounded, coin, nt, kinds = lp.bounded, lp.coin, lp.nt, lp.kinds
    draw = pd.draw
    map_of = ev.map_of
    nl = kinds.shape[0] + 1
    kw = ekeys.shape[1]
    # two sets of key rows, s's and s2's (set p: rows p * nl ..), swapped by index, not by
    # rebinding arrays (each rebinding costs reference-count atomics)
    kbuf = np.zeros((2 * nl, kw), np.uint8)
    kw64, ekw = kbuf.view(np.uint64), ekeys.view(np.uint64)
    klen = np.zeros(2 * nl, np.int64)
    ids = np.zeros(2 * nl, np.int64)
    kh = np.zeros(2 * nl, np.uint64)
    near = lp.near
    q = np.zeros(nA, np.float64)
    first = np.zeros(max(kk, 1), np.int64)
    st = np.zeros(6, np.int64)
    wet = np.zeros(2, np.uint64)
    svec = np.zeros(max(kk, 1), np.uint8)  # _make_key's work array
    sp = np.zeros(6, np.int64)
    rc, rst = _recall_work(cw)
    onset = cw.onset
    n_ticks = max(0, max_steps - onset)  # E's Poisson draws: one per tick 1 .. max_steps
    look = forecast if use_station else 0  # the station reads arrivals up to tick + forecast
    eps = lstate[0]
    next_table = int(lstate[4])
    for ep in range(ep_start, map_of.shape[0]):
        if counts[0] + max_steps * nl > ekeys.shape[0]:
            return ep
        updates = 0
        m = map_of[ep]
        if draw:  # train's pair draw, then reset's flood draws, in their order
            j = rng.integers(0, pd.npairs[m])
            x, y = pd.pairs[m, j, 0], pd.pairs[m, j, 1]
            first[:kk] = cw.first[m, :kk]
            if stamp:
                ecounts = rng.poisson(pd.ping_rate, n_ticks)
                ecells = pd.cand[m][rng.integers(0, pd.ncand[m], ecounts.sum())]
                sp[0], sp[1], sp[2], sp[3], sp[4], sp[5] = 0, n_ticks, 0, ecells.shape[0], 0, 0
                field = cw.work[m]
            else:
                ecounts, ecells = ev.counts, ev.cells
                field = ev.fields[m]
        else:
            x, y = ev.starts[ep, 0], ev.starts[ep, 1]
            ecounts, ecells = ev.counts, ev.cells
            field = _episode_start(cw, ev, ep, m, first, sp)
        if stamp:
            _stamp_until(cw, 1 + look, sp, ecounts, ecells, field, first)
        st[0] = (y + cw.pad) * W + x + cw.pad
        st[1], st[2], st[3], st[4], st[5] = x, y, 0, RUNNING, 0
        sta, allo, saf, zon, son = cw.static[m], cw.allowed[m], cw.safe[m], cw.zone[m], \
            cw.sonar[m]
        if cw.recall:  # a new episode: nothing seen yet
            rc[0][:] = 0
            rst[0] = 0
            rst[1] = 0
        b0 = 0  # s's key rows; s2's: b1
        b1 = nl
        klen[b0] = _make_key(kbuf, b0, svec, sta, field, son, first, 0, st[0], x, y, w, W,
                             n, half, use_station, kk, forecast, wet)
        if cw.home:
            klen[b0] = _add_home(cw, kbuf[b0], klen[b0], sta, saf, zon, rc, rst, st[0])
        if near:
            _levels_near(kinds, kbuf, klen, b0, n, wet)
        else:
            _levels(kinds, kbuf, klen, b0, n, wet)
        _lookup_ids(index, ekw, elen, elev, kw64, klen, b0, nl, ids, kh, rows, present)
        while True:
            # act: epsilon-greedy on QA + QB (or Q), ties at random
            if _rand(mt) < eps:
                a = int(_rand(mt) * nA)
            else:
                _values(rows, present, nt, ids, b0, nl, q_init, nA, q)
                a = _argmax(q, nA, mt)
            # progress_prior reads the distances the map prior read at s (core.reward)
            if cw.recall and rst[2]:
                r = _step(cw, sta, allo, saf, field, zon, rc[1], st, a)
            else:
                r = _step(cw, sta, allo, saf, field, zon, zon, st, a)
            if stamp and _ping_due(sp, ecounts, onset, st[3] + 1 + look):
                _stamp_until(cw, st[3] + 1 + look, sp, ecounts, ecells, field, first)
            status = st[4]
            term = status == SUCCEEDED or status == FAILED
            trunc = status == TIMED_OUT
            klen[b1] = _make_key(kbuf, b1, svec, sta, field, son, first, st[3], st[0],
                                 st[1], st[2], w, W, n, half, use_station, kk, forecast, wet)
            if cw.home:
                klen[b1] = _add_home(cw, kbuf[b1], klen[b1], sta, saf, zon, rc, rst, st[0])
            if near:
                _levels_near(kinds, kbuf, klen, b1, n, wet)
            else:
                _levels(kinds, kbuf, klen, b1, n, wet)
            _lookup_ids(index, ekw, elen, elev, kw64, klen, b1, nl, ids, kh, rows, present)
            # update
            if nt == 2:
                if coin:
                    t = 0 if _rand(mt) < 0.5 else 1
                else:
                    t = next_table
                    next_table = 1 - t
            else:
                t = 0
            if term:
                target = r
            elif nt == 2:
                eu = _row_of(rows, present, t, ids, b1, nl)
                for b in range(nA):
                    q[b] = _value(rows, t, eu, b, q_init)
                bb = _argmax(q, nA, mt)
                eo = _row_of(rows, present, 1 - t, ids, b1, nl)
                target = r + gamma * _value(rows, 1 - t, eo, bb, q_init)
            else:
                eu = _row_of(rows, present, 0, ids, b1, nl)
                mx = _value(rows, 0, eu, 0, q_init)
                for b in range(1, nA):
                    v = _value(rows, 0, eu, b, q_init)
                    if v > mx:
                        mx = v
                target = r + gamma * mx
            # rows of estimator t at s, coarsest first: a new row copies its parent's
            parent = -1
            for lv in range(nl - 1, -1, -1):
                row = b0 + lv
                e = ids[row]
                if e < 0:
                    nw = (klen[row] + 7) // 8
                    e = _find(index, ekw, elen, elev, lv, kw64, row, nw, klen[row], kh[row])
                    if e < 0:
                        e = _insert(index, ekw, elen, elev, counts, lv, kw64, row, nw, klen[row],
                                    e)
                    ids[row] = e
                if not present[t, e]:
                    present[t, e] = True
                    for b in range(nA):
                        rows[t, e, b] = q_init if parent < 0 else rows[t, parent, b]
                parent = e
            for lv in range(nl):
                e = ids[b0 + lv]
                qsa = rows[t, e, a]
                d = alpha * (target - qsa)
                if bounded:
                    d *= 1.0 - qsa
                rows[t, e, a] = qsa + d
            updates += 1
            if term or trunc:
                break
            # s2 becomes s: swap the row sets; re-find the levels s2 did not have (the update
            # may just have added them)
            b0, b1 = b1, b0
            for lv in range(nl):
                row = b0 + lv
                if ids[row] < 0:
                    ids[row] = _find(index, ekw, elen, elev, lv, kw64, row, (klen[row] + 7) // 8,
                                     klen[row], kh[row])
        if stamp:
            _unstamp(cw, sp, ecells, field, ev.fields[m if draw else ev.field_of[ep]])
        out_status[ep] = st[4]
        # end_episode: count, decay epsilon
        lstate[2] += 1
        lstate[1] += 1
        eps2 = eps * lp.eps_decay
        eps = lp.eps_floor if lp.eps_floor >= eps2 else eps2
        lstate[0] = eps
        lstate[3] += updates
        lstate[4] = next_table
    return map_of.shape[0]


@njit(cache=True)
def _eval_episodes(cw, ev, tb, lp, memory, shield, mt, out_status, out_ticks, out_broken):
    """Greedy episodes of :class:`~segway_agent.policies.LearnedPolicy` (``memory``: its
    loop-breaking memory of (key, action) pairs; ``shield``: moves the window shows closed
    read ``-inf`` while one is open), no learning; records as in :func:`_train_episodes`."""
    index, ekeys, elen, elev, rows, present = (tb.slots, tb.ekeys, tb.elen, tb.elev, tb.rows,
                                               tb.present)
    w, W, n, half = cw.width, cw.W, cw.n, cw.half
    use_station, kk, forecast, nA = cw.use_station, cw.kk, cw.forecast, cw.nA
    stamp = cw.stamp
    kinds, nt, q_init = lp.kinds, lp.nt, lp.q_init
    map_of = ev.map_of
    nl = kinds.shape[0] + 1
    near = lp.near
    kw = ekeys.shape[1]
    kbuf = np.zeros((nl, kw), np.uint8)
    kw64, ekw = kbuf.view(np.uint64), ekeys.view(np.uint64)
    klen = np.zeros(nl, np.int64)
    ids = np.zeros(nl, np.int64)
    kh = np.zeros(nl, np.uint64)
    q = np.zeros(nA, np.float64)
    first = np.zeros(max(kk, 1), np.int64)
    st = np.zeros(6, np.int64)
    wet = np.zeros(2, np.uint64)
    svec = np.zeros(max(kk, 1), np.uint8)  # _make_key's work array
    sp = np.zeros(6, np.int64)
    rc, rst = _recall_work(cw)
    onset = cw.onset
    look = forecast if use_station else 0  # the station reads arrivals up to tick + forecast
    M = max(memory, 1)
    mem_keys = np.zeros((M, kw), np.uint8)
    mem_len = np.zeros(M, np.int64)
    mem_act = np.zeros(M, np.int64)
    tried = np.zeros(nA, np.bool_)
    broken = 0
    for ep in range(map_of.shape[0]):
        m = map_of[ep]
        x, y = ev.starts[ep, 0], ev.starts[ep, 1]
        field = _episode_start(cw, ev, ep, m, first, sp)
        if stamp:
            _stamp_until(cw, 1 + look, sp, ev.counts, ev.cells, field, first)
        st[0] = (y + cw.pad) * W + x + cw.pad
        st[1], st[2], st[3], st[4], st[5] = x, y, 0, RUNNING, 0
        sta, allo, saf, zon, son = cw.static[m], cw.allowed[m], cw.safe[m], cw.zone[m], \
            cw.sonar[m]
        if cw.recall:  # a new episode: nothing seen yet
            rc[0][:] = 0
            rst[0] = 0
            rst[1] = 0
        held = 0   # items in the memory ring
        head = 0   # oldest item
        while st[4] == RUNNING:
            klen[0] = _make_key(kbuf, 0, svec, sta, field, son, first, st[3], st[0],
                                st[1], st[2], w, W, n, half, use_station, kk, forecast, wet)
            if cw.home:
                klen[0] = _add_home(cw, kbuf[0], klen[0], sta, saf, zon, rc, rst, st[0])
            if near:
                _levels_near(kinds, kbuf, klen, 0, n, wet)
            else:
                _levels(kinds, kbuf, klen, 0, n, wet)
            _lookup_ids(index, ekw, elen, elev, kw64, klen, 0, nl, ids, kh, rows, present)
            _values(rows, present, nt, ids, 0, nl, q_init, nA, q)
            if shield:
                ok = _open_moves(kbuf[0], n)
                if ok != 0:
                    for b in range(nA):
                        if not (ok >> b) & 1:
                            q[b] = -np.inf
            a = _argmax(q, nA, mt)
            if memory > 0:
                # which actions this key took within the memory
                for b in range(nA):
                    tried[b] = False
                L = klen[0]
                for u in range(held):
                    slot = (head + u) % M
                    if mem_len[slot] != L:
                        continue
                    same = True
                    for j in range(L):
                        if mem_keys[slot, j] != kbuf[0, j]:
                            same = False
                            break
                    if same:
                        tried[mem_act[slot]] = True
                if tried[a]:
                    mx = -np.inf
                    cnt = 0
                    for b in range(nA):
                        if not tried[b] and q[b] > -np.inf:
                            if cnt == 0 or q[b] > mx:
                                mx = q[b]
                            cnt += 1
                    if cnt > 0:
                        nb = 0
                        for b in range(nA):
                            if not tried[b] and q[b] == mx and q[b] > -np.inf:
                                nb += 1
                        if nb > 1:
                            pick = int(_rand(mt) * nb)
                        else:
                            pick = 0
                        for b in range(nA):
                            if not tried[b] and q[b] == mx and q[b] > -np.inf:
                                if pick == 0:
                                    a = b
                                    break
                                pick -= 1
                        broken += 1
                # remember (key, a); forget the oldest beyond the memory
                if held < memory:
                    slot = (head + held) % M
                    held += 1
                else:
                    slot = head
                    head = (head + 1) % M
                for j in range(L):
                    mem_keys[slot, j] = kbuf[0, j]
                mem_len[slot] = L
                mem_act[slot] = a
            _step(cw, sta, allo, saf, field, zon, zon, st, a)
            if stamp and _ping_due(sp, ev.counts, onset, st[3] + 1 + look):
                _stamp_until(cw, st[3] + 1 + look, sp, ev.counts, ev.cells, field, first)
        if stamp:
            _unstamp(cw, sp, ev.cells, field, ev.fields[ev.field_of[ep]])
        out_status[ep] = st[4]
        out_ticks[ep] = st[3]
    out_broken[0] += broken


# --- NumPy's draws in the kernel ----------------------------------------------------------------
@njit(cache=True)
def _probe_draws(rng, k):
    out = np.zeros(3 * k, np.int64)
    for i in range(k):
        out[3 * i] = rng.integers(0, 100)
        c = rng.poisson(0.3, 64)
        cells = rng.integers(0, 15_000, c.sum())
        out[3 * i + 1] = c.sum()
        out[3 * i + 2] = cells.sum()
    return out


_DRAWS_MATCH: bool | None = None
_DUMMY_RNG = np.random.default_rng(0)  # the kernel's rng argument when Python drew


def draws_match() -> bool:
    """Whether numba's ``Generator.integers`` / ``poisson`` give NumPy's numbers here (checked
    once per process on a fixed seed; if not, the pairs and pings are drawn in Python)."""
    global _DRAWS_MATCH
    if _DRAWS_MATCH is None:
        a = _probe_draws(np.random.default_rng(20261214), 200).tolist()
        rng = np.random.default_rng(20261214)
        b = []
        for _ in range(200):
            b.append(int(rng.integers(100)))
            c = rng.poisson(0.3, size=64)
            b += [int(c.sum()), int(rng.integers(0, 15_000, size=int(c.sum())).sum())]
        _DRAWS_MATCH = a == b
    return _DRAWS_MATCH


# --- driving it from Python -------------------------------------------------------------------
def key_width(sensors) -> int:
    """Bytes a table entry's key needs: the exact key, or a layout level's window + near."""
    w = max(sensors.key_size, sensors.window ** 2 + 10)
    return (w + 7) // 8 * 8  # whole 64-bit words, zero-padded


def _cache_stamp(learner) -> tuple:
    """What says the learner is as a kernel copy left it: its counters (learning bumps them)
    and its tables' version (replacing them bumps it). Editing the dicts by hand does not."""
    return (learner.updates, learner.episodes, learner.decays, learner.tables_version,
            learner._pending is not None)


def tables_for(learner, sensors) -> KernelTables:
    """The learner's tables as :class:`KernelTables`, reusing the copy a kernel run left on it
    while the learner has not changed since (same counters and table sizes)."""
    cached = getattr(learner, "_kernel_tables", None)
    if cached is not None and cached[0] == _cache_stamp(learner) and \
            cached[1].key_width >= key_width(sensors):
        return cached[1]
    kt = KernelTables.from_learner(learner, key_width(sensors))
    learner._kernel_tables = (_cache_stamp(learner), kt)
    return kt


class TrainSession:
    """A learner trained by the kernel on one cell's worlds. ``run`` plays episodes; ``sync``
    writes the tables, counters and RNG state back into the learner (before it is saved or
    used by Python code)."""

    def __init__(self, learner, worlds, pairs=None) -> None:
        if not applies(learner, worlds):
            raise ValueError("the kernel does not apply to this learner configuration or world")
        self.learner = learner
        self.wa = WorldArrays(worlds)
        self.tables = tables_for(learner, worlds[0].sensors)
        self.mt = mt_state(learner.rng)
        self.params = learner_params(learner)
        st = learner.get_state()
        self.lstate = np.array([st["epsilon"], st["decays"], st["episodes"], st["updates"],
                                st["next_table"]], np.float64)
        self._synced = True
        # the pairs (and flood E's pings) are drawn in the kernel when numba's draws are NumPy's
        self.can_draw = (pairs is not None and not self.wa.fresh and draws_match()
                         and len({len(p) for p in pairs}) == 1)
        if self.can_draw:
            assert pairs is not None
            cands = [np.flatnonzero(~(wd.map.obstacles | wd.map.safe).ravel()) for wd in worlds]
            cand = np.zeros((len(cands), max(len(cd) for cd in cands)), np.int64)
            for i, cd in enumerate(cands):
                cand[i, :len(cd)] = cd
            self.pair_draws = PairDraws(
                True, np.ascontiguousarray(np.stack([np.asarray(p, np.int64) for p in pairs])),
                np.array([len(p) for p in pairs], np.int64), cand,
                np.array([len(cd) for cd in cands], np.int64), float(worlds[0].flood.ping_rate))
        else:
            self.pair_draws = PairDraws(False, np.zeros((1, 1, 4), np.int64),
                                        np.zeros(1, np.int64), np.zeros((1, 1), np.int64),
                                        np.zeros(1, np.int64), 0.0)

    def run(self, map_ids, starts, draws) -> np.ndarray:
        """Episodes on maps ``map_ids`` from cells ``starts`` (``(x, y)`` each) with the flood
        draws of :meth:`WorldArrays.draw`; returns each episode's final status."""
        return self._run(map_ids, starts, draws, None)

    def run_drawn(self, map_ids, rng) -> np.ndarray:
        """Episodes on maps ``map_ids`` whose pair (and flood) the kernel draws from ``rng``, a
        NumPy ``Generator``, in the order ``train``'s loop and ``HazardWorld.reset`` draw them
        (requires :attr:`can_draw`); returns each episode's final status."""
        if not self.can_draw:
            raise ValueError("this session cannot draw in the kernel (see can_draw)")
        return self._run(map_ids, None, None, rng)

    def _run(self, map_ids, starts, draws, rng) -> np.ndarray:
        wa, kt = self.wa, self.tables
        n = len(map_ids)
        if rng is not None:
            none = np.zeros(0, np.int64)
            map_of = np.asarray(map_ids, np.int64)
            ev = Episodes(map_of, map_of, np.zeros((n, 2), np.int64), none, none,
                          np.zeros((n + 1, 2), np.int64), wa.fields)
            pd = self.pair_draws
        else:
            ev = wa.pack(map_ids, draws, starts)
            pd = self.pair_draws._replace(draw=False)
            rng = _DUMMY_RNG
        out = np.zeros(n, np.int64)
        done = 0
        while done < n:
            kt.reserve(wa.max_steps * (len(self.params.kinds) + 1) + 1)
            done = _train_episodes(wa.cell, ev, pd, rng, _tables(kt), self.params, self.lstate,
                                   self.mt, done, out)
            if done < n:  # the tables might fill during the next episode: grow them
                kt.reserve(kt.capacity)
        self._synced = False
        return out

    def sync_state(self) -> None:
        """Write epsilon, the counters and the RNG state back into the learner (not the
        tables: :func:`~segway_agent.qtable.save_learner` takes them as ``tables=``)."""
        st = self.lstate
        self.learner.set_state({"epsilon": float(st[0]), "decays": int(st[1]),
                                "episodes": int(st[2]), "updates": int(st[3]),
                                "next_table": int(st[4]),
                                "rng": [3, [int(v) for v in self.mt], None]})

    def sync(self, lazy: bool = False) -> None:
        """Write everything back, the tables as the learner's dicts included (``lazy``: when the
        learner's :attr:`~segway_agent.learners.TabularLearner.tables` are first read; a
        128x128 run's conversion takes a few tenths of a second that evaluation and saving on
        the kernel do not need)."""
        if self._synced:
            return
        self.sync_state()
        lr, kt = self.learner, self.tables

        def fill() -> None:
            kt.to_learner(lr)
            lr._kernel_tables = (_cache_stamp(lr), kt)

        if lazy:
            lr.defer_tables(fill)
            lr._kernel_tables = (_cache_stamp(lr), kt)
        else:
            fill()
        self._synced = True

    @property
    def epsilon(self) -> float:
        return float(self.lstate[0])

    @property
    def n_states(self) -> int:
        """The learner's ``n_states`` (exact-key states in either table)."""
        kt = self.tables
        n = kt.n
        return int(np.count_nonzero((kt.elev[:n] == 0) & kt.present[:, :n].any(axis=0)))


def evaluate_episodes(learner, world, memory: int, starts, rngs, shield: bool = False):
    """:class:`~segway_agent.policies.LearnedPolicy`'s greedy episodes (``memory``: its loop
    breaking; ``shield``: its safety shield) on one world, from cells ``starts``, episode ``i``'s flood drawn from
    ``rngs[i]`` as ``world.reset(rngs[i], ...)`` draws it. Uses and advances ``learner.rng``.
    Returns ``(status, ticks, repeats_broken)``, per episode its final status and tick."""
    if not applies(learner, [world]):
        raise ValueError("the kernel does not apply to this learner configuration or world")
    wa = WorldArrays([world])
    kt = tables_for(learner, world.sensors)
    n = len(starts)
    ev = wa.pack([0] * n, [wa.draw(0, rng) for rng in rngs], starts)
    status = np.zeros(n, np.int64)
    ticks = np.zeros(n, np.int64)
    broken = np.zeros(1, np.int64)
    mt = mt_state(learner.rng)
    _eval_episodes(wa.cell, ev, _tables(kt), learner_params(learner), int(memory), bool(shield),
                   mt, status, ticks, broken)
    set_mt_state(learner.rng, mt)
    return status, ticks, int(broken[0])


def warm_up() -> dict:
    """Compile (or load from the disk cache) the kernel by running one tiny training and
    evaluation episode; returns ``{"seconds": ..., "cached": bool}``."""
    from hazard_sim.generator import benchmark_map
    from hazard_sim.floods import FloodConfig
    from hazard_sim.world import HazardWorld
    from .learners import DoubleQLearner

    t0 = time.perf_counter()
    before = _train_episodes.stats.cache_hits if hasattr(_train_episodes, "stats") else None
    bm = benchmark_map(32, "sparse", 0)
    world = HazardWorld(bm.map, FloodConfig("A"))
    lr = DoubleQLearner(8)
    sx, sy, _, _ = (int(v) for v in bm.pairs[0])
    ts = TrainSession(lr, [world])
    ts.run([0], [(sx, sy)], [None])
    ts.sync()
    evaluate_episodes(lr, world, 4, [(sx, sy)], [None])
    cached = None
    if before is not None:
        hits = _train_episodes.stats.cache_hits
        cached = bool(sum(hits.values()) if isinstance(hits, dict) else hits)
    return {"seconds": time.perf_counter() - t0, "cached": cached}
