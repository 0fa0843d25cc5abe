"""Q-table files: a documented, non-executable format with metadata, written atomically.

A Q-table file is a NumPy ``.npz`` archive (a zip of ``.npy`` arrays), always read with
``allow_pickle=False``, so loading a file can never run code. Its members:

==================  =================  ========================================================
member              dtype, shape       meaning
==================  =================  ========================================================
``meta``            uint8 (M,)         UTF-8 JSON: see below
``keys``            uint8 (N, L)       the N states, when they are bytes of one length L
``key_data``        uint8 (total,)     the N states, when they are bytes of varying length:
``key_offsets``     int64 (N + 1,)     state i is ``key_data[key_offsets[i]:key_offsets[i+1]]``
``int_keys``        int64 (N,)         the N states, when they are ints
``q0`` [, ``q1``]   float64 (N, A)     each table's values, rows aligned with the states
``in0`` [, ``in1``] bool (N,)          whether the state is in that table (Double-Q's two tables
                                       need not hold the same states); with back-off levels
                                       the tables are numbered level-major (``q2``, ``q3``:
                                       level 1's QA, QB), and the states are the union over all
``visits0`` [...]   int64 (N, A)       per-entry update counts (visit-based learning rate only)
==================  =================  ========================================================

``meta`` holds ``format`` (``"hazard-relocation-qtable"``), ``version`` (1), ``learner``
(``double_q`` or ``q``), ``n_actions``, ``key_kind`` (``bytes``/``int``), ``config`` (the
:class:`LearnerConfig`), ``state`` (epsilon, counters and the RNG state, so training resumes
exactly), ``observation`` (how states were made: the sensor configuration, which must match
at load time) and ``training`` (free-form statistics).
"""

from __future__ import annotations

import io
import math
import json
import os
import re
import zipfile
import zlib
from pathlib import Path
from typing import NamedTuple

import numpy as np

from hazard_sim.fileio import atomic_write_bytes, read_bounded, signals_deferred
from hazard_sim.schemas import SchemaError, parse_json
from hazard_sim.scenario import SETTINGS
from hazard_sim.sensors import OMITTED_UNSET, SENSOR_SETTINGS, SensorConfig, key_abstraction
from hazard_sim.world import N_ACTIONS

from .learners import LEARNERS, TabularLearner
from .schemas import MAX_ACTIONS, MAX_STATES, LearnerDoc, load_qtable_meta

FORMAT = "hazard-relocation-qtable"
VERSION = 1
OBSERVATION_ENCODING = "hazard_sim.key/v1"  # window codes + sonar + station, see HazardWorld.key
DEFLATE_LEVEL = 1  # zlib's fastest: a 128x128 run's 34 MB of members deflate in 0.34 s, not 0.71


def observation_meta(sensors: SensorConfig) -> dict:
    """What a Q-table's states mean (the file's ``observation``); a table only fits worlds with
    the same. Files written before the ``station`` option have no ``station`` field: their keys
    include the station (:func:`check_observation` reads a missing field as true)."""
    return {"encoding": OBSERVATION_ENCODING, "n_actions": N_ACTIONS, **sensors.to_dict()}


class QTableError(ValueError):
    """A Q-table file is unreadable, corrupt, or does not fit what it is loaded for."""


def save_learner(learner: TabularLearner, path: str | os.PathLike, observation: dict | None = None,
                 training: dict | None = None, tables=None, compress: bool = True,
                 members: "Members | None" = None) -> Path:
    """Write ``learner`` to ``path`` atomically (a reader never sees half a file).

    ``tables``: the compiled kernel's :class:`~segway_agent.kernel.KernelTables` holding the
    learner's tables (its counters and RNG state are the learner's); the file is the same as
    for the learner with those tables as dicts. Ctrl-C and SIGTERM wait until it is written.
    ``compress=False``: the zip members are stored, not deflated (5x the size, a tenth of the
    time: training's checkpoints); readers do not care. ``members``: :func:`table_members` of
    this learner (and ``tables``), made once for several files of the same tables (``train``'s
    last checkpoint and ``qtable.npz``: sorting and gathering a 128x128 run's 100,000 states
    took a third of a second per file)."""
    with signals_deferred():
        return _save(learner, path, observation, training, tables, compress, members)


class Members(NamedTuple):
    """A learner's tables as the file's arrays (everything but ``meta``)."""

    key_kind: str
    n_states: int
    arrays: dict


def table_members(learner: TabularLearner, tables=None) -> Members:
    """The arrays :func:`save_learner` writes for ``learner`` (its tables, or the kernel's
    ``tables``); read only."""
    arrays: dict[str, np.ndarray] = {}
    if tables is not None:
        return Members("bytes", _kernel_arrays(tables, learner, arrays), arrays)
    key_kind, n_states = _dict_arrays(learner, arrays)
    return Members(key_kind, n_states, arrays)


def _save(learner, path, observation, training, tables, compress: bool = True,
          members: Members | None = None) -> Path:
    key_kind, n_states, arrays = members if members is not None else \
        table_members(learner, tables)
    arrays = dict(arrays)
    meta = {
        "format": FORMAT, "version": VERSION, "learner": learner.kind,
        "n_actions": learner.n_actions, "key_kind": key_kind, "n_states": n_states,
        "config": learner.config.to_dict(),
        "state": learner.get_state(),
        "observation": observation or {},
        "training": training or {},
    }
    arrays["meta"] = np.frombuffer(json.dumps(meta, sort_keys=True).encode("utf-8"), np.uint8)
    return atomic_write_bytes(path, npz_bytes(arrays, compress))


def npz_bytes(arrays: dict, compress: bool = True) -> bytes:
    """``arrays`` as an ``.npz`` archive (what :func:`numpy.savez` / ``savez_compressed``
    write, read back by :func:`numpy.load`), each member deflated at :data:`DEFLATE_LEVEL`
    (``savez_compressed`` uses zlib's default, 6: twice the time for a file 9 % smaller) or,
    with ``compress=False``, stored. Never pickles: an object array is an error."""
    buf = io.BytesIO()
    mode = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    with zipfile.ZipFile(buf, "w", compression=mode, allowZip64=True,
                         compresslevel=DEFLATE_LEVEL if compress else None) as zf:
        for name, value in arrays.items():
            with zf.open(name + ".npy", "w", force_zip64=True) as f:
                np.lib.format.write_array(f, np.asanyarray(value), allow_pickle=False)
    return buf.getvalue()


def _kernel_arrays(kt, learner: TabularLearner, arrays: dict) -> int:
    """The file's members from kernel tables: states sorted as Python sorts bytes (zero-padded
    big-endian words, then length), one row per entry (distinct levels have distinct key
    lengths, so no state is in two levels)."""
    n, nt, A = kt.n, kt.n_tables, kt.n_actions
    elen, elev = kt.elen[:n], kt.elev[:n]
    pairs = set(zip(elev.tolist(), elen.tolist())) if n else set()
    if len({length for _, length in pairs}) != len(pairs):  # pragma: no cover - not the hazard key
        raise QTableError("kernel tables whose levels share a key length cannot be saved")
    words = kt.ekeys[:n].view(">u8")
    order = np.lexsort((elen,) + tuple(words[:, j] for j in range(words.shape[1] - 1, -1, -1)))
    lengths = elen[order]
    from . import kernel
    compiled = kernel.numba is not None  # one pass per member instead of NumPy's three
    if n == 0 or (lengths == lengths[0]).all():
        if compiled and n:
            keys = np.empty((n, int(lengths[0])), np.uint8)
            kernel.file_keys(kt.ekeys, kt.elen, order, keys.reshape(-1))
            arrays["keys"] = keys
        else:
            arrays["keys"] = np.ascontiguousarray(kt.ekeys[:n][order, :int(lengths[0]) if n else 0])
    else:
        if compiled:
            data = np.empty(int(lengths.sum()), np.uint8)
            kernel.file_keys(kt.ekeys, kt.elen, order, data)
            arrays["key_data"] = data
        else:
            mask = np.arange(kt.key_width)[None, :] < elen[order][:, None]
            arrays["key_data"] = kt.ekeys[:n][order][mask]
        arrays["key_offsets"] = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
    lev = elev[order]
    for lv in range(learner.n_levels):
        at = lev == lv
        for x in range(nt):
            if compiled:
                q = np.empty((n, A), np.float64)
                inx = np.empty(n, np.bool_)
                kernel.file_rows(kt.rows[x], kt.present[x], kt.elev, order, lv,
                                 float(learner.config.q_init), q, inx)
            else:
                inx = kt.present[x, :n][order] & at
                q = np.where(inx[:, None], kt.rows[x, :n][order], learner.config.q_init)
            arrays[f"q{lv * nt + x}"] = q.reshape(n, A)
            arrays[f"in{lv * nt + x}"] = inx
    return n


def _dict_arrays(learner: TabularLearner, arrays: dict) -> tuple[str, int]:
    states = list(set().union(*(tab.keys() for tab in learner.tables)))
    if all(isinstance(s, (bytes, bytearray)) for s in states):
        key_kind = "bytes"
        states.sort()
        lengths = {len(s) for s in states}
        if len(lengths) <= 1:
            L = lengths.pop() if lengths else 0
            arrays["keys"] = np.frombuffer(b"".join(states), np.uint8).reshape(len(states), L)
        else:
            arrays["key_data"] = np.frombuffer(b"".join(states), np.uint8)
            arrays["key_offsets"] = np.concatenate([[0], np.cumsum([len(s) for s in states])]).astype(np.int64)
    elif all(isinstance(s, (int, np.integer)) and not isinstance(s, bool) for s in states):
        key_kind = "int"
        states = sorted(int(s) for s in states)
        arrays["int_keys"] = np.array(states, np.int64)
    else:
        raise QTableError("only bytes or int states can be saved (got other state types)")
    zero = [learner.config.q_init] * learner.n_actions
    for t in range(len(learner.tables)):
        tab = learner.tables[t]
        arrays[f"q{t}"] = np.array([tab.get(s, zero) for s in states], np.float64).reshape(
            len(states), learner.n_actions)
        arrays[f"in{t}"] = np.array([s in tab for s in states], bool)
        if learner.config.alpha_visits:
            vis = learner.visits[t]
            arrays[f"visits{t}"] = np.array([vis.get(s, [0] * learner.n_actions) for s in states],
                                            np.int64).reshape(len(states), learner.n_actions)
    return key_kind, len(states)


def read_meta(path: str | os.PathLike) -> dict:
    """Only the metadata of a Q-table file (validated)."""
    with _open(path) as z:
        return _meta(z, path)


# Sizes are bounded before anything is allocated (from the members' .npy headers).
# MAX_ACTIONS: n_actions of a file (the hazard world has 8); MAX_STATES: states of a file
# (a 128x128 run under flood E has about 1e6); declared with the metadata's schema
MAX_KEY_BYTES = 1 << 16     # length of one bytes state (the hazard key is at most 8196)
MAX_META_BYTES = 64 << 20   # the JSON metadata


def _open(path):
    """The open ``NpzFile`` (use it in ``with``), or ``QTableError`` naming the file."""
    path = Path(path)
    head = read_bounded(path, 4, "Q-table file", QTableError)  # the zip magic
    if head != b"PK\x03\x04" and head != b"PK\x05\x06":
        raise QTableError(f"{path}: not a Q-table file (not an .npz archive)")
    try:
        z = np.load(path, allow_pickle=False)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, ValueError, OSError, EOFError,
            NotImplementedError, zlib.error) as exc:
        raise QTableError(f"{path}: not a Q-table file (corrupt or not an .npz archive: {exc})") from None
    if not isinstance(z, np.lib.npyio.NpzFile):  # pragma: no cover - the magic check above
        raise QTableError(f"{path}: not a Q-table file (not an .npz archive)")
    return z


def _header(z, name: str, path) -> tuple[tuple, np.dtype]:
    """``(shape, dtype)`` of member ``name`` from its .npy header, without loading it."""
    entry = f"{name}.npy"
    if entry not in z.zip.namelist():
        raise QTableError(f"{path}: member {name!r} is not a NumPy array")
    fmt = np.lib.format
    try:
        with z.zip.open(entry) as fh:
            version = fmt.read_magic(fh)
            if version == (1, 0):
                shape, _, dtype = fmt.read_array_header_1_0(fh)
            elif version == (2, 0):
                shape, _, dtype = fmt.read_array_header_2_0(fh)
            else:
                raise QTableError(f"{path}: member {name!r}: unsupported .npy version {version}")
    except QTableError:
        raise
    except Exception as exc:  # noqa: BLE001 - numpy's header parser raises SyntaxError,
        # tokenize.TokenError, ValueError, ... on garbage; all mean the same here
        raise QTableError(f"{path}: member {name!r} is corrupt ({type(exc).__name__}: {exc})") from None
    return shape, dtype


def _load_member(z, name: str, path) -> np.ndarray:
    """``z[name]`` after :func:`_header` has vetted it; any failure reading it is corruption."""
    try:
        arr = z[name]
    except MemoryError:
        raise QTableError(f"{path}: member {name!r} is too large to load") from None
    except Exception as exc:  # noqa: BLE001 - zlib.error, BadZipFile (CRC), EOFError, ...
        raise QTableError(f"{path}: member {name!r} is corrupt ({type(exc).__name__}: {exc})") from None
    if not isinstance(arr, np.ndarray):  # pragma: no cover - _header checked it is an .npy
        raise QTableError(f"{path}: member {name!r} is not a NumPy array")
    return arr


def _array(z, name: str, path, kind: str, shape: tuple) -> np.ndarray:
    """Member ``name``, checked before loading: dtype kind (``f`` float64, ``i`` int64, ``u``
    uint8, ``b`` bool; real only) and ``shape`` (``-1`` = any length, but bounded)."""
    if name not in z.files:
        raise QTableError(f"{path}: Q-table file lacks member {name!r}")
    got_shape, dtype = _header(z, name, path)
    want = {"f": "float64", "i": "int64", "u": "uint8", "b": "bool"}[kind]
    size = {"f": 8, "i": 8, "u": 1, "b": 1}[kind]
    if dtype.kind != kind or dtype.itemsize != size or dtype.hasobject or dtype.fields:
        raise QTableError(f"{path}: {name!r} must hold {want} values, got {dtype}")
    if len(got_shape) != len(shape) or any(w not in (-1, g) for w, g in zip(shape, got_shape)):
        want_shape = "(" + ", ".join("n" if w == -1 else str(w) for w in shape) + \
            ("," if len(shape) == 1 else "") + ")"
        raise QTableError(f"{path}: {name!r} has shape {tuple(got_shape)}, expected {want_shape}")
    n = math.prod(got_shape)
    if n > MAX_STATES * max(MAX_ACTIONS, 8):
        raise QTableError(f"{path}: {name!r} is too large ({n} values)")
    arr = _load_member(z, name, path)
    if arr.shape != tuple(got_shape) or arr.dtype != dtype:  # pragma: no cover - same header
        raise QTableError(f"{path}: member {name!r} is corrupt")
    if arr.dtype.byteorder not in ("=", "|", "<" if np.little_endian else ">"):
        arr = arr.astype(arr.dtype.newbyteorder("="))
    return arr


def _meta(z, path) -> dict:
    if "meta" not in z.files:
        raise QTableError(f"{path}: not a Q-table file (no 'meta' member)")
    shape, dtype = _header(z, "meta", path)
    if dtype != np.uint8 or len(shape) != 1 or shape[0] > MAX_META_BYTES:
        raise QTableError(f"{path}: corrupt Q-table metadata (not UTF-8 JSON bytes)")
    try:
        meta = parse_json(bytes(_load_member(z, "meta", path)).decode("utf-8"), str(path))
    except (ValueError, UnicodeDecodeError) as exc:
        raise QTableError(f"{path}: corrupt Q-table metadata ({exc})") from None
    try:  # one schema: types, ranges, version, observation and n_actions consistent
        return load_qtable_meta(meta, str(path))
    except SchemaError as exc:
        raise QTableError(str(exc)) from None


_MEMBER = re.compile(r"^(q|in|visits)(\d+)$")


def _check_members(z, path, learner: str, n_tables: int, alpha_visits: float) -> None:
    """The tables' members are exactly ``q0 .. q{n-1}`` and ``in0 ..`` (``visits*`` likewise
    when present): a file whose ``learner`` or ``backoff`` was changed has too many or too
    few, and must not load with one estimator read as another's back-off level."""
    got: dict[str, set[int]] = {"q": set(), "in": set(), "visits": set()}
    for name in z.files:
        m = _MEMBER.match(name)
        if m is not None:
            got[m[1]].add(int(m[2]))
    want = set(range(n_tables))
    for kind in ("q", "in") + (("visits",) if alpha_visits or got["visits"] else ()):
        if got[kind] != want:
            raise QTableError(
                f"{path}: holds tables {kind}{sorted(got[kind])}, but a {learner!r} learner "
                f"with these back-off levels has {n_tables} ({kind}0-{kind}{n_tables - 1}); "
                f"the metadata's learner or backoff does not match the tables")


def _key_size(obs: dict) -> int | None:
    """Bytes per observation key (``SensorConfig.key_size``) if the file's observation says."""
    if "encoding" not in obs or "window" not in obs or "regions" not in obs:
        return None
    station = obs.get("station", True)  # files before the option carry the station
    home = obs.get("home", False)  # ... and no map prior
    return obs["window"] ** 2 + 4 + (obs["regions"] ** 2 if station else 0) + (2 if home else 0)


def observation_sensors(meta: dict, path="Q-table") -> SensorConfig:
    """The sensor settings a file's keys were made with (its ``observation``; a field it does
    not record reads at its default, as files written before the field did), validated."""
    obs = meta.get("observation") or {}
    try:
        return SensorConfig.from_dict({k: obs[k] for k in SENSOR_SETTINGS if k in obs})
    except (TypeError, ValueError) as exc:
        raise QTableError(f"{path}: bad observation configuration ({exc})") from None


def check_observation(meta: dict, expected: dict, path="Q-table") -> None:
    """Raise naming every field where the file's observation configuration differs."""
    # files before the station option carry the station; files before the map prior lack it
    unset = {k: SETTINGS[k].default for k in OMITTED_UNSET}
    got = {"station": True, **unset, **meta.get("observation", {})}
    # a table with the map prior (or its memory of water) fits only worlds with it
    expected = {**unset, **expected}
    diffs = [f"{k}: file has {got.get(k)!r}, expected {v!r}" for k, v in sorted(expected.items())
             if got.get(k) != v]
    if diffs:
        raise QTableError(f"{path}: observation configuration does not match ({'; '.join(diffs)})")


def _states(z, meta: dict, path, lengths: set | None = None) -> list:
    """The file's states, validated: dtype, shape, length against the observation's key size
    (or ``lengths``: the exact and back-off keys' sizes), no duplicates, at most
    ``MAX_STATES``."""
    if meta["key_kind"] == "int":
        keys = _array(z, "int_keys", path, "i", (-1,))
        if len(keys) > MAX_STATES:
            raise QTableError(f"{path}: {len(keys)} states, more than {MAX_STATES}")
        states = keys.tolist()
    elif "keys" in z.files:
        L = _key_size(meta["observation"])
        shape, _ = _header(z, "keys", path)
        if len(shape) == 2 and (shape[0] > MAX_STATES or shape[1] > MAX_KEY_BYTES):
            raise QTableError(f"{path}: 'keys' is too large, shape {shape}")
        # one width for every state: the exact key's, or (a table that keeps only some back-off
        # levels, e.g. a deployed transfer table) one of the back-off keys'
        width = shape[1] if len(shape) == 2 and lengths is not None and shape[1] in lengths else L
        keys = _array(z, "keys", path, "u", (-1, -1 if width is None else width))
        states = [bytes(row) for row in keys] if keys.shape[1] else [b""] * len(keys)
    else:
        off = _array(z, "key_offsets", path, "i", (-1,))
        if len(off) < 1 or len(off) - 1 > MAX_STATES:
            raise QTableError(f"{path}: 'key_offsets' must hold n + 1 offsets (n <= {MAX_STATES}), "
                              f"got {len(off)}")
        data = _array(z, "key_data", path, "u", (-1,))
        d = np.diff(off)
        if off[0] != 0 or off[-1] != len(data) or (d < 0).any() or (d > MAX_KEY_BYTES).any():
            raise QTableError(f"{path}: inconsistent key offsets (they must rise from 0 to the "
                              f"length of 'key_data', {len(data)})")
        L = _key_size(meta["observation"])
        allowed = lengths if lengths is not None else ({L} if L is not None else None)
        if allowed is not None and not set(d.tolist()) <= allowed:
            raise QTableError(f"{path}: states must be {sorted(allowed)} bytes long for this "
                              f"observation (window, sonar, station, back-off levels), got "
                              f"lengths {sorted(set(d.tolist()))[:5]}")
        raw = data.tobytes()
        bounds = off.tolist()
        states = [raw[bounds[i]:bounds[i + 1]] for i in range(len(bounds) - 1)]
    if len(set(states)) != len(states):
        raise QTableError(f"{path}: {len(states) - len(set(states))} duplicate state(s)")
    if "n_states" in meta and meta["n_states"] != len(states):
        raise QTableError(f"{path}: metadata says {meta['n_states']!r} states, the file holds "
                          f"{len(states)}")
    return states


def load_learner(path: str | os.PathLike, expect_observation: dict | None = None,
                 expect_learner: str | None = None) -> tuple[TabularLearner, dict]:
    """Load a learner saved by :func:`save_learner`; returns ``(learner, meta)``.

    ``expect_observation`` (e.g. the sensor configuration) must match the file's, field by field.
    Every way a file can be wrong (not an archive, corrupt, a member of the wrong dtype or
    shape, states of the wrong length or repeated, sizes out of bounds, bad metadata) is a
    :class:`QTableError` naming the file; nothing in it is executed (``allow_pickle=False``).
    """
    with _open(path) as z:
        try:
            return _load(z, path, expect_observation, expect_learner)
        except KeyError as exc:
            raise QTableError(f"{path}: Q-table file lacks member {exc}") from None
        except MemoryError:
            raise QTableError(f"{path}: too large to load into memory") from None
        except (zipfile.BadZipFile, ValueError, OSError, EOFError, NotImplementedError,
                zlib.error) as exc:
            if isinstance(exc, QTableError):
                raise
            raise QTableError(f"{path}: corrupt Q-table data ({exc})") from None


def _load(z, path, expect_observation, expect_learner):
    meta = _meta(z, path)
    if expect_learner is not None and meta["learner"] != expect_learner:
        raise QTableError(f"{path}: holds a {meta['learner']!r} learner, expected {expect_learner!r}")
    if expect_observation is not None:
        check_observation(meta, expect_observation, path)
    config = LearnerDoc.model_validate(meta["config"]).value()  # validated by _meta
    n_actions = meta["n_actions"]
    abstraction, lengths = None, None
    if config.backoff != "none":  # the back-off levels' keys come from the observation
        if not isinstance(meta.get("observation"), dict):  # the levels' keys need it
            raise QTableError(f"{path}: bad observation configuration (no 'observation' record "
                              f"for the back-off levels' keys)")
        sensors = observation_sensors(meta, path)
        try:
            abstraction = key_abstraction(config.backoff, sensors)
        except ValueError as exc:
            raise QTableError(f"{path}: bad observation configuration ({exc})") from None
        # exact keys and each level's coarser keys
        level_lengths = [sensors.key_size] + [len(k) for k in abstraction(bytes(sensors.key_size))]
        lengths = set(level_lengths)
    learner = LEARNERS[meta["learner"]](n_actions, config, seed=0, abstraction=abstraction)
    _check_members(z, path, meta["learner"], len(learner.tables), config.alpha_visits)
    states = _states(z, meta, path, lengths)
    N = len(states)
    nt = learner.n_tables
    for t in range(len(learner.tables)):  # each estimator at each back-off level
        q = _array(z, f"q{t}", path, "f", (N, n_actions))
        if not np.isfinite(q).all():
            raise QTableError(f"{path}: table q{t} holds non-finite values")
        present = _array(z, f"in{t}", path, "b", (N,))
        keep = np.flatnonzero(present).tolist()
        if lengths is not None:  # each level holds keys of its own length only
            want = level_lengths[t // nt]
            bad = next((i for i in keep if len(states[i]) != want), None)
            if bad is not None:
                raise QTableError(f"{path}: table q{t} (back-off level {t // nt}) holds a "
                                  f"{len(states[bad])}-byte state; that level's keys are "
                                  f"{want} bytes")
        # only the rows this table holds become lists (a back-off level holds few of them)
        learner.tables[t] = dict(zip([states[i] for i in keep], q[keep].tolist()))
        if config.alpha_visits or f"visits{t}" in z.files:
            vis = _array(z, f"visits{t}", path, "i", (N, n_actions))
            if (vis < 0).any():
                raise QTableError(f"{path}: visits{t} holds negative counts")
            learner.visits[t] = dict(zip([states[i] for i in keep], vis[keep].tolist()))
    try:  # the schema checked every field of the state (LearnerState)
        learner.set_state(meta["state"])
    except (KeyError, TypeError, ValueError, OverflowError) as exc:  # pragma: no cover
        raise QTableError(f"{path}: bad learner state in metadata ({exc})") from None
    return learner, meta
