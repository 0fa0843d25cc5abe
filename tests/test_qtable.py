import io
import json
import zipfile

import numpy as np
import pytest

from segway_agent.learners import DoubleQLearner, LearnerConfig, QLearner
from segway_agent.qtable import QTableError, load_learner, read_meta, save_learner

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
    with pytest.raises(QTableError, match="bad learner configuration"):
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
