import io
import json
import zipfile

import numpy as np
import pytest

from segway_agent.learners import DoubleQLearner, LearnerConfig, QLearner
from segway_agent.qtable import QTableError, load_learner, npz_bytes, read_meta, save_learner

OBS = {"encoding": "hazard_sim.key/v1", "window": 8, "regions": 2}


def trained(cls=DoubleQLearner, keys=None, **cfg):
    lr = cls(8, LearnerConfig(**cfg), seed=3)
    rng = np.random.default_rng(0)
    keys = keys or [bytes(rng.integers(0, 3, 72, dtype=np.uint8)) for _ in range(30)]
    for i in range(500):
        s, s2 = keys[i % len(keys)], keys[(i * 7 + 1) % len(keys)]
        lr.update(s, lr.act(s), float(rng.random()), s2, i % 11 == 0)
    lr.end_episode()
    return lr


@pytest.mark.parametrize("cls", [DoubleQLearner, QLearner])
def test_round_trip_is_exact_and_resumes_identically(tmp_path, cls):
    a = trained(cls, alpha_visits=0.8)
    path = save_learner(a, tmp_path / "q.npz", OBS, {"note": "x"})
    b, meta = load_learner(path, expect_observation=OBS)
    assert type(b) is cls and meta["training"] == {"note": "x"}
    assert b.tables == a.tables and b.visits == a.visits
    assert (b.epsilon, b.episodes, b.updates, b.decays) == (a.epsilon, a.episodes, a.updates, a.decays)
    # the RNG state came along: both continue identically
    assert [a.act(k) for k in list(a.tables[0])[:20]] == [b.act(k) for k in list(b.tables[0])[:20]]
    assert read_meta(path)["learner"] == cls.kind


def test_int_and_variable_length_keys(tmp_path):
    lr = trained(QLearner, keys=[0, 5, 17, 99])
    b, _ = load_learner(save_learner(lr, tmp_path / "i.npz"))
    assert b.tables == lr.tables
    lr = trained(QLearner, keys=[b"a", b"bcd", b"", b"xyzw"])
    b, _ = load_learner(save_learner(lr, tmp_path / "v.npz"))
    assert b.tables == lr.tables
    bad = QLearner(2)
    bad.update(("tuple",), 0, 1.0, "t", True)
    with pytest.raises(QTableError, match="only bytes or int states"):
        save_learner(bad, tmp_path / "t.npz")


def test_observation_mismatch_names_the_field(tmp_path):
    path = save_learner(trained(), tmp_path / "q.npz", OBS)
    with pytest.raises(QTableError, match=r"window: file has 8, expected 5"):
        load_learner(path, expect_observation={**OBS, "window": 5})
    with pytest.raises(QTableError, match="holds a 'double_q' learner, expected 'q'"):
        load_learner(path, expect_learner="q")


def test_corrupt_and_foreign_files(tmp_path):
    p = tmp_path / "garbage.npz"
    p.write_bytes(b"\x00not a zip at all" * 10)
    with pytest.raises(QTableError, match="not a Q-table file"):
        load_learner(p)
    with pytest.raises(QTableError, match="no such Q-table file"):
        load_learner(tmp_path / "missing.npz")
    good = save_learner(trained(), tmp_path / "q.npz", OBS).read_bytes()
    (tmp_path / "cut.npz").write_bytes(good[: len(good) // 2])
    with pytest.raises(QTableError):
        load_learner(tmp_path / "cut.npz")
    np.savez(tmp_path / "other.npz", x=np.arange(3))
    with pytest.raises(QTableError, match="no 'meta' member"):
        load_learner(tmp_path / "other.npz")


def _rewrite(path, out, **changes):
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(bytes(arrays["meta"]).decode())
    for k, v in changes.pop("meta", {}).items():
        meta[k] = v
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
    arrays.update(changes)
    np.savez(out, **arrays)
    return out


def test_bad_contents_are_refused(tmp_path):
    path = save_learner(trained(), tmp_path / "q.npz", OBS)
    with pytest.raises(QTableError, match="version 99 is not supported"):
        load_learner(_rewrite(path, tmp_path / "v.npz", meta={"version": 99}))
    with pytest.raises(QTableError, match="not a Q-table file"):
        load_learner(_rewrite(path, tmp_path / "f.npz", meta={"format": "pickle"}))
    with np.load(path) as z:
        q0 = z["q0"].copy()
    q0[0, 0] = np.nan
    with pytest.raises(QTableError, match="non-finite"):
        load_learner(_rewrite(path, tmp_path / "n.npz", q0=q0))
    with pytest.raises(QTableError, match="has shape"):
        load_learner(_rewrite(path, tmp_path / "s.npz", q0=q0[:-1]))
    with pytest.raises(QTableError, match="config.alpha_visits: Field required"):
        load_learner(_rewrite(path, tmp_path / "c.npz", meta={"config": {"alpha": 5}}))


def test_pickled_members_are_never_loaded(tmp_path):
    """An object array needs pickle to load; the loader refuses it instead of running it."""
    path = save_learner(trained(), tmp_path / "q.npz", OBS)
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["q0"] = np.array([object()], dtype=object)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    evil = tmp_path / "evil.npz"
    evil.write_bytes(buf.getvalue())
    with pytest.raises(QTableError):
        load_learner(evil)


def test_save_is_atomic(tmp_path):
    path = save_learner(trained(), tmp_path / "q.npz", OBS)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["q.npz"]
    assert zipfile.is_zipfile(path)


# --- issue 9: every malformed file is a QTableError naming the problem --------------------------
def _arrays(path):
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _variable_length_file(tmp_path):
    """A file whose states are stored as key_data + key_offsets."""
    lr = trained(QLearner, keys=[b"a", b"bcd", b"", b"xyzw"])
    return save_learner(lr, tmp_path / "var.npz")


def _int_file(tmp_path):
    return save_learner(trained(QLearner, keys=[0, 5, 17, 99], alpha_visits=0.5),
                        tmp_path / "int.npz")


@pytest.mark.parametrize("case, match", [
    # six files that crashed the loader with a raw traceback
    ("observation_list", "observation: Input should be a valid dictionary"),
    ("q0_strings", r"'q0' must hold float64 values, got <U"),
    ("visits_short", r"'visits0' has shape \(3, 8\), expected \(4, 8\)"),
    ("offsets_empty", r"'key_offsets' must hold n \+ 1 offsets"),
    ("int_keys_2d", r"'int_keys' has shape \(2, 2\), expected \(n,\)"),
    ("n_actions_huge", r"n_actions: Input should be less than or equal to 1024 \(got 1000000000\)"),
    # four files that loaded although they are wrong
    ("q0_complex", "'q0' must hold float64 values, got complex128"),
    ("q0_int", "'q0' must hold float64 values, got int64"),
    ("keys_wrong_length", r"'keys' has shape \(30, 71\), expected \(n, 72\)"),
    ("keys_duplicate", r"29 duplicate state\(s\)"),
])
def test_malformed_files_are_refused_with_a_clear_error(tmp_path, case, match):
    path = save_learner(trained(alpha_visits=0.5), tmp_path / "q.npz", OBS)
    a = _arrays(path)
    out = tmp_path / f"{case}.npz"
    if case == "observation_list":
        _rewrite(path, out, meta={"observation": [8, 2]})
    elif case == "q0_strings":
        _rewrite(path, out, q0=a["q0"].astype(str))
    elif case == "visits_short":
        p = _int_file(tmp_path)
        _rewrite(p, out, visits0=_arrays(p)["visits0"][:3])
    elif case == "offsets_empty":
        _rewrite(_variable_length_file(tmp_path), out, key_offsets=np.zeros(0, np.int64))
    elif case == "int_keys_2d":
        _rewrite(_int_file(tmp_path), out, int_keys=np.array([[0, 5], [17, 99]], np.int64))
    elif case == "n_actions_huge":
        _rewrite(path, out, meta={"n_actions": 10**9})
    elif case == "q0_complex":
        _rewrite(path, out, q0=a["q0"] + 0j)
    elif case == "q0_int":
        _rewrite(path, out, q0=a["q0"].astype(np.int64))
    elif case == "keys_wrong_length":
        _rewrite(path, out, keys=a["keys"][:, :71])
    elif case == "keys_duplicate":
        _rewrite(path, out, keys=np.repeat(a["keys"][:1], len(a["keys"]), axis=0))
    with pytest.raises(QTableError, match=match) as err:
        load_learner(out)
    assert str(out) in str(err.value)


def test_more_malformed_files(tmp_path):
    path = save_learner(trained(), tmp_path / "q.npz", OBS)
    a = _arrays(path)
    cases = {
        "meta_not_object": ({"meta": np.frombuffer(b"[1, 2]", np.uint8)}, "not a JSON object"),
        "meta_deep": ({"meta": np.frombuffer(b"[" * 100000 + b"]" * 100000, np.uint8)},
                      "corrupt Q-table metadata"),
        "in_int": ({"in0": a["in0"].astype(np.int64)}, "'in0' must hold bool values"),
        "config_list": ({"meta": {"config": [1]}}, "config: Input should be a valid dictionary"),
        "state_bad_rng": ({"meta": {"state": {**json.loads(bytes(a["meta"]))["state"],
                                              "rng": [3, [2**40] * 625, None]}}},
                          "state.rng: not a Python random state"),
        "eps_string": ({"meta": {"state": {**json.loads(bytes(a["meta"]))["state"],
                                           "epsilon": "0.5"}}}, "state.epsilon: Input should be a valid number"),
        "n_actions_bool": ({"meta": {"n_actions": True}}, r"n_actions: Input should be a valid integer \(got True\)"),
        "window_bad": ({"meta": {"observation": {**OBS, "window": 0}}},
                       r"observation.window: Input should be greater than or equal to 1"),
        "training_list": ({"meta": {"training": [1]}}, "training: Input should be a valid dictionary"),
        "n_states_wrong": ({"meta": {"n_states": 3}}, "metadata says 3 states"),
    }
    for name, (changes, match) in cases.items():
        out = tmp_path / f"{name}.npz"
        if "meta" in changes and isinstance(changes["meta"], np.ndarray):
            arrays = {**a, **changes}
            np.savez(out, **arrays)
        else:
            _rewrite(path, out, **changes)
        with pytest.raises(QTableError, match=match):
            load_learner(out)
    # a bare .npy, a folder, and a file that is a zip of something else
    np.save(tmp_path / "bare.npy", np.arange(3))
    with pytest.raises(QTableError, match="not an .npz archive"):
        load_learner(tmp_path / "bare.npy")
    with pytest.raises(QTableError, match="is a folder"):
        load_learner(tmp_path)
    with zipfile.ZipFile(tmp_path / "zip.npz", "w") as zf:
        zf.writestr("meta", b"{}")
    with pytest.raises(QTableError, match="'meta' is not a NumPy array"):
        load_learner(tmp_path / "zip.npz")


@pytest.mark.parametrize("backoff", ["none", "near"])  # one key length; two (key_data)
def test_kernel_tables_members_compiled_and_numpy_agree(monkeypatch, backoff):
    """qtable._kernel_arrays gathers the file's members in numba (kernel.file_rows /
    file_keys); without numba, NumPy: the same arrays, and the same as the dicts'."""
    from dataclasses import replace
    from hazard_sim.scenario import Scenario
    from segway_agent import kernel, qtable
    from segway_agent.training import DEFAULT_LEARNER, TrainConfig, train
    cfg = TrainConfig(scenario=Scenario(size=16, flood_type="E"), maps=(0, 1), iterations=20,
                      epoch=10, learner_config=replace(DEFAULT_LEARNER, backoff=backoff))
    lr = train(cfg, progress=False, kernel=True).learner
    kt = lr._kernel_tables[1]
    fast: dict = {}
    qtable._kernel_arrays(kt, lr, fast)
    monkeypatch.setattr(kernel, "numba", None)
    slow: dict = {}
    qtable._kernel_arrays(kt, lr, slow)
    monkeypatch.undo()
    ref: dict = {}
    qtable._dict_arrays(lr, ref)  # the learner's dicts (built from the kernel tables)
    for other in (slow, ref):
        assert fast.keys() == other.keys()
        for k in fast:
            assert fast[k].dtype == other[k].dtype and fast[k].shape == other[k].shape, k
            assert np.array_equal(fast[k], other[k]), k
    assert ("keys" in fast) == (backoff == "none")


def test_the_archive_writer_deflates_fast_stores_on_request_and_never_pickles():
    arrays = {"a": np.arange(5000, dtype=np.float64) % 7, "b": np.zeros((3, 4), np.uint8)}
    for compress, kind in ((True, zipfile.ZIP_DEFLATED), (False, zipfile.ZIP_STORED)):
        raw = npz_bytes(arrays, compress)
        with zipfile.ZipFile(io.BytesIO(raw)) as zf:
            assert {i.filename: i.compress_type for i in zf.infolist()} == \
                {"a.npy": kind, "b.npy": kind}
        with np.load(io.BytesIO(raw), allow_pickle=False) as got:
            assert set(got.files) == {"a", "b"}
            assert all(np.array_equal(got[k], v) and got[k].dtype == v.dtype
                       for k, v in arrays.items())
    stored = io.BytesIO()
    np.savez(stored, **arrays)
    assert npz_bytes(arrays, False) == stored.getvalue()  # what numpy writes, member for member
    # zlib's fastest level, not savez_compressed's default (6): a smaller file would mean 6
    deflated = zipfile.ZipFile(io.BytesIO(npz_bytes(arrays))).getinfo("a.npy").compress_size
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    assert deflated > zipfile.ZipFile(buf).getinfo("a.npy").compress_size
    with pytest.raises(ValueError, match="pickle"):
        npz_bytes({"o": np.array([{"x": 1}], dtype=object)})
