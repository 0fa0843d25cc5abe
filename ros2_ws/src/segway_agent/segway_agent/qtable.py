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
import json
import os
import zipfile
from pathlib import Path

import numpy as np

from hazard_sim.fileio import atomic_write_bytes
from hazard_sim.sensors import SensorConfig, key_abstraction
from hazard_sim.world import N_ACTIONS

from .learners import LEARNERS, LearnerConfig, TabularLearner

FORMAT = "hazard-relocation-qtable"
VERSION = 1
OBSERVATION_ENCODING = "hazard_sim.key/v1"  # window codes + sonar + station, see HazardWorld.key


def observation_meta(sensors: SensorConfig) -> dict:
    """What a Q-table's states mean (the file's ``observation``); a table only fits worlds with
    the same. Files written before the ``station`` option have no ``station`` field: their keys
    include the station (:func:`check_observation` reads a missing field as true)."""
    return {"encoding": OBSERVATION_ENCODING, "n_actions": N_ACTIONS, **sensors.to_dict()}


class QTableError(ValueError):
    """A Q-table file is unreadable, corrupt, or does not fit what it is loaded for."""


def save_learner(learner: TabularLearner, path: str | os.PathLike, observation: dict | None = None,
                 training: dict | None = None) -> Path:
    """Write ``learner`` to ``path`` atomically (a reader never sees half a file)."""
    states = list(set().union(*(tab.keys() for tab in learner.tables)))
    arrays: dict[str, np.ndarray] = {}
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
    meta = {
        "format": FORMAT, "version": VERSION, "learner": learner.kind,
        "n_actions": learner.n_actions, "key_kind": key_kind, "n_states": len(states),
        "config": learner.config.to_dict(),
        "state": learner.get_state(),
        "observation": observation or {},
        "training": training or {},
    }
    arrays["meta"] = np.frombuffer(json.dumps(meta, sort_keys=True).encode("utf-8"), np.uint8)
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return atomic_write_bytes(path, buf.getvalue())


def read_meta(path: str | os.PathLike) -> dict:
    """Only the metadata of a Q-table file (validated)."""
    with _open(path) as z:
        return _meta(z, path)


def _open(path):
    path = Path(path)
    if not path.exists():
        raise QTableError(f"{path}: no such Q-table file")
    try:
        return np.load(path, allow_pickle=False)
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as exc:
        raise QTableError(f"{path}: not a Q-table file (corrupt or not an .npz archive: {exc})") from None


def _meta(z, path) -> dict:
    try:
        if "meta" not in z.files:
            raise QTableError(f"{path}: not a Q-table file (no 'meta' member)")
        meta = json.loads(bytes(z["meta"]).decode("utf-8"))
    except (ValueError, UnicodeDecodeError, zipfile.BadZipFile) as exc:
        if isinstance(exc, QTableError):
            raise
        raise QTableError(f"{path}: corrupt Q-table metadata ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise QTableError(f"{path}: not a Q-table file (format {meta.get('format')!r} "
                          f"if any, expected {FORMAT!r})" if isinstance(meta, dict) else
                          f"{path}: corrupt Q-table metadata")
    if meta.get("version") != VERSION:
        raise QTableError(f"{path}: Q-table format version {meta.get('version')!r} is not "
                          f"supported (this program reads version {VERSION})")
    for k in ("learner", "n_actions", "key_kind", "config", "state", "observation"):
        if k not in meta:
            raise QTableError(f"{path}: Q-table metadata lacks {k!r}")
    if meta["learner"] not in LEARNERS:
        raise QTableError(f"{path}: unknown learner {meta['learner']!r}")
    return meta


def check_observation(meta: dict, expected: dict, path="Q-table") -> None:
    """Raise naming every field where the file's observation configuration differs."""
    got = {"station": True, **meta.get("observation", {})}  # files before the station option
    diffs = [f"{k}: file has {got.get(k)!r}, expected {v!r}" for k, v in sorted(expected.items())
             if got.get(k) != v]
    if diffs:
        raise QTableError(f"{path}: observation configuration does not match ({'; '.join(diffs)})")


def load_learner(path: str | os.PathLike, expect_observation: dict | None = None,
                 expect_learner: str | None = None) -> tuple[TabularLearner, dict]:
    """Load a learner saved by :func:`save_learner`; returns ``(learner, meta)``.

    ``expect_observation`` (e.g. the sensor configuration) must match the file's, field by field.
    """
    with _open(path) as z:
        meta = _meta(z, path)
        if expect_learner is not None and meta["learner"] != expect_learner:
            raise QTableError(f"{path}: holds a {meta['learner']!r} learner, expected {expect_learner!r}")
        if expect_observation is not None:
            check_observation(meta, expect_observation, path)
        try:
            config = LearnerConfig.from_dict(meta["config"])
        except (TypeError, ValueError) as exc:
            raise QTableError(f"{path}: bad learner configuration ({exc})") from None
        n_actions = meta["n_actions"]
        if not isinstance(n_actions, int) or n_actions < 1:
            raise QTableError(f"{path}: bad n_actions {n_actions!r}")
        abstraction = None
        if config.backoff != "none":  # the back-off levels' keys come from the observation
            try:
                obs = meta["observation"]
                abstraction = key_abstraction(config.backoff, SensorConfig.from_dict(
                    {k: obs[k] for k in ("window", "sonar_range", "regions", "forecast", "station")
                     if k in obs}))
            except (TypeError, ValueError) as exc:
                raise QTableError(f"{path}: bad observation configuration ({exc})") from None
        learner = LEARNERS[meta["learner"]](n_actions, config, seed=0, abstraction=abstraction)
        try:
            if meta["key_kind"] == "int":
                states = [int(v) for v in z["int_keys"]]
            elif "keys" in z.files:
                keys = z["keys"]
                if keys.dtype != np.uint8 or keys.ndim != 2:
                    raise QTableError(f"{path}: 'keys' must be uint8 (N, L), got {keys.dtype} {keys.shape}")
                states = [bytes(row) for row in keys]
            else:
                data, off = z["key_data"], z["key_offsets"]
                if off.ndim != 1 or off[0] != 0 or off[-1] != len(data) or (np.diff(off) < 0).any():
                    raise QTableError(f"{path}: inconsistent key offsets")
                raw = data.tobytes()
                states = [raw[off[i]:off[i + 1]] for i in range(len(off) - 1)]
            for t in range(len(learner.tables)):
                q = z[f"q{t}"]
                if q.shape != (len(states), n_actions):
                    raise QTableError(f"{path}: table q{t} has shape {q.shape}, expected "
                                      f"{(len(states), n_actions)}")
                if not np.isfinite(q).all():
                    raise QTableError(f"{path}: table q{t} holds non-finite values")
                present = z[f"in{t}"]
                if present.shape != (len(states),) or present.dtype != bool:
                    raise QTableError(f"{path}: in{t} must be bool ({len(states)},)")
                keep = np.flatnonzero(present).tolist()
                rows = q.tolist()
                learner.tables[t] = {states[i]: rows[i] for i in keep}
                if f"visits{t}" in z.files:
                    vis = z[f"visits{t}"].tolist()
                    learner.visits[t] = {states[i]: vis[i] for i in keep}
        except KeyError as exc:
            raise QTableError(f"{path}: Q-table file lacks member {exc}") from None
        except (zipfile.BadZipFile, ValueError, OSError, EOFError) as exc:
            if isinstance(exc, QTableError):
                raise
            raise QTableError(f"{path}: corrupt Q-table data ({exc})") from None
    st = meta["state"]
    try:
        learner.set_state(st)
    except (KeyError, TypeError, ValueError) as exc:
        raise QTableError(f"{path}: bad learner state in metadata ({exc})") from None
    return learner, meta
