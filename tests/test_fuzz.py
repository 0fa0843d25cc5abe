"""Property-based fuzzing of the two file formats a user hands the program (issue 9).

Random and mutated map files and Q-table archives either load into a valid object or raise
the project's own error (``MapFormatError`` / ``QTableError``), never anything else. The
example counts are fixed here (not by the profile) so the whole file stays within about 20 s.
"""

import io
import json
import os
import zipfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st
from hypothesis.extra import numpy as hnp

from hazard_sim.generator import generate_map
from hazard_sim.grid import GridMap, MapFormatError, check_playable
from segway_agent.learners import DoubleQLearner, LearnerConfig, QLearner
from segway_agent.qtable import QTableError, load_learner, save_learner

FUZZ = settings(max_examples=int(os.environ.get("FUZZ_EXAMPLES", 150)), deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


# --- maps ----------------------------------------------------------------------------------------
def _check_map(load):
    try:
        m = load()
    except MapFormatError:
        return
    assert isinstance(m, GridMap)
    h, w = m.shape
    assert h >= 2 and w >= 2 and m.safe.any()
    assert m.safe.shape == m.hazard.shape == (h, w)
    assert not (m.safe & (m.obstacles | m.hazard)).any()
    if m.start is not None:
        x, y = m.start
        assert not m.obstacles[y, x] and not m.hazard[y, x]
    assert GridMap.from_text(m.to_text()) == m
    try:
        check_playable(m)
    except MapFormatError:
        pass


MAP_CHARS = list(".@#SR") * 4 + list(";: \t\r\nx\ufeff\u00e9\x00")
BASE_MAP = generate_map(16, 12, "dense", seed=1).with_meta({"note": "fuzz"}).to_text()


@FUZZ
@given(st.text(alphabet=st.sampled_from(MAP_CHARS), max_size=400))
def test_random_map_text(text):
    _check_map(lambda: GridMap.from_text(text))


@FUZZ
@given(st.lists(st.tuples(st.integers(0, len(BASE_MAP)), st.sampled_from(["set", "insert", "delete"]),
                          st.sampled_from(MAP_CHARS)), min_size=1, max_size=8))
def test_mutated_map_text(edits):
    chars = list(BASE_MAP)
    for pos, op, ch in edits:
        pos = min(pos, len(chars))
        if op == "insert":
            chars.insert(pos, ch)
        elif chars and pos < len(chars):
            if op == "set":
                chars[pos] = ch
            else:
                del chars[pos]
    _check_map(lambda: GridMap.from_text("".join(chars)))


@FUZZ
@given(st.binary(max_size=300) | st.builds(lambda b, i: BASE_MAP.encode()[:i] + b,
                                          st.binary(max_size=20), st.integers(0, len(BASE_MAP))))
def test_random_map_file_bytes(tmp_path_factory, data):
    p = tmp_path_factory.mktemp("m") / "fuzz.map"
    p.write_bytes(data)
    _check_map(lambda: GridMap.load(p))


# --- Q-tables ------------------------------------------------------------------------------------
OBS = {"encoding": "hazard_sim.key/v1", "window": 2, "regions": 1, "n_actions": 4}


def _learner(cls, alpha_visits):
    lr = cls(4, LearnerConfig(alpha_visits=alpha_visits), seed=1)
    rng = np.random.default_rng(0)
    keys = [bytes(rng.integers(0, 3, 9, dtype=np.uint8)) for _ in range(6)]  # 4 + 4 + 1 bytes
    for i in range(60):
        lr.update(keys[i % 6], lr.act(keys[i % 6]), float(rng.random()), keys[(i + 1) % 6], i % 7 == 0)
    lr.end_episode()
    return lr


def _archive(cls=DoubleQLearner, alpha_visits=0.5):
    buf = io.BytesIO()
    path = save_learner(_learner(cls, alpha_visits), _TMP / f"{cls.kind}.npz", OBS)
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    np.savez(buf, **arrays)  # also an uncompressed copy: mutations then reach the .npy headers
    return path.read_bytes(), buf.getvalue(), arrays


_TMP = None


@pytest.fixture(scope="module", autouse=True)
def _tmp(tmp_path_factory):
    global _TMP, ARCHIVES
    _TMP = tmp_path_factory.mktemp("q")
    ARCHIVES[:] = [_archive(DoubleQLearner, 0.5), _archive(QLearner, 0.0)]


ARCHIVES: list = []


def _check_table(path):
    try:
        learner, meta = load_learner(path)
    except QTableError:
        return
    assert isinstance(meta, dict)
    for tab in learner.tables:
        for s, row in tab.items():
            assert isinstance(s, (bytes, int)) and len(row) == learner.n_actions
            assert all(isinstance(v, float) and np.isfinite(v) for v in row)
    state = next(iter(learner.tables[0]), b"\0" * 9)
    assert 0 <= learner.act(state) < learner.n_actions
    assert 0.0 <= learner.epsilon <= 1.0


@FUZZ
@given(st.integers(0, 1), st.booleans(),
       st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 255)), min_size=1, max_size=6),
       st.one_of(st.none(), st.integers(0, 10**6)))
def test_mutated_qtable_bytes(tmp_path_factory, which, compressed, flips, cut):
    data = bytearray(ARCHIVES[which][0 if compressed else 1])
    for pos, val in flips:
        data[pos % len(data)] = val
    if cut is not None:
        data = data[: cut % (len(data) + 1)]
    p = tmp_path_factory.mktemp("b") / "q.npz"
    p.write_bytes(bytes(data))
    _check_table(p)


ARRAYS = hnp.arrays(
    dtype=st.sampled_from([np.float64, np.float32, np.int64, np.int8, np.uint8, np.bool_,
                           np.complex128, np.dtype("U3"), np.dtype("S2"), np.dtype(">f8")]),
    shape=hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=7))

JSON = st.recursive(st.none() | st.booleans() | st.integers(-10**12, 10**12) |
                    st.floats(allow_nan=True) | st.text(max_size=5),
                    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=5), kids, max_size=4),
                    max_leaves=10)
META_PATHS = [("format",), ("version",), ("learner",), ("n_actions",), ("key_kind",), ("n_states",),
              ("config",), ("config", "alpha"), ("config", "epsilon"), ("state",),
              ("state", "epsilon"), ("state", "rng"), ("state", "decays"), ("state", "next_table"),
              ("observation",), ("observation", "window"), ("observation", "regions"),
              ("observation", "n_actions"), ("observation", "encoding"), ("training",)]


@FUZZ
@given(st.integers(0, 1),
       st.lists(st.tuples(st.sampled_from(["q0", "q1", "in0", "in1", "visits0", "visits1", "keys",
                                           "key_data", "key_offsets", "int_keys", "meta"]),
                          st.one_of(st.none(), ARRAYS)), max_size=3),
       st.lists(st.tuples(st.sampled_from(META_PATHS), st.one_of(st.just("<drop>"), JSON)), max_size=3))
def test_mutated_qtable_members_and_metadata(tmp_path_factory, which, members, meta_edits):
    arrays = dict(ARCHIVES[which][2])
    meta = json.loads(bytes(arrays["meta"]).decode())
    for path, value in meta_edits:
        node = meta
        for k in path[:-1]:
            node = node.get(k) if isinstance(node, dict) else None
        if isinstance(node, dict):
            if value == "<drop>":
                node.pop(path[-1], None)
            else:
                node[path[-1]] = value
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
    for name, arr in members:
        if arr is None:
            arrays.pop(name, None)
        else:
            arrays[name] = arr
    p = tmp_path_factory.mktemp("m") / "q.npz"
    np.savez(p, **arrays)
    _check_table(p)


def test_a_zip_of_foreign_members(tmp_path):
    p = tmp_path / "q.npz"
    with zipfile.ZipFile(p, "w") as zf:
        zf.writestr("meta.npy", b"\x93NUMPY\x09\x00garbage")
        zf.writestr("q0.npy", b"")
    with pytest.raises(QTableError):
        load_learner(p)
