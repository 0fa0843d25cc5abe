import os

import numpy as np
import pytest
from hypothesis import given, strategies as st

from hazard_sim.grid import GridMap, MapFormatError

SMALL = """\
; a hand-made map
; author: test
S...@@..
S...@@.R
S.#.....
"""


def test_parse_small_map():
    m = GridMap.from_text(SMALL)
    assert (m.width, m.height) == (8, 3)
    assert m.start == (7, 1)
    assert m.obstacles[0, 4] and m.obstacles[1, 5] and not m.obstacles[0, 0]
    assert m.hazard[2, 2] and m.safe[:, 0].all() and m.safe.sum() == 3
    assert m.meta == {"author": "test"}


def test_text_round_trip_and_file(tmp_path):
    m = GridMap.from_text(SMALL)
    assert GridMap.from_text(m.to_text()) == m
    path = m.save(tmp_path / "sub" / "city.map")
    assert GridMap.load(path) == m
    assert [p.name for p in path.parent.iterdir()] == ["city.map"]  # no temp file left
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask


@st.composite
def grid_maps(draw):
    w = draw(st.integers(2, 12))
    h = draw(st.integers(2, 12))
    cells = draw(st.lists(st.sampled_from(".@#"), min_size=w * h, max_size=w * h))
    chars = np.array(cells).reshape(h, w)
    sx, sy = draw(st.integers(0, w - 1)), draw(st.integers(0, h - 1))
    chars[sy, sx] = "S"
    text = "\n".join("".join(r) for r in chars)
    return GridMap.from_text(text)


@given(grid_maps())
def test_round_trip_property(m):
    again = GridMap.from_text(m.to_text())
    assert again == m
    assert again.to_text() == m.to_text()


@pytest.mark.parametrize("text, words", [
    ("S..\nS.\n", ["line 2", "2 columns", "expected 3"]),
    ("S..\nSx.\n", ["line 2, column 2", "'x'"]),
    ("...\n...\n", ["no safe zone"]),
    ("SR.\nS.R\n", ["more than one start", "line 1, column 2", "line 2, column 3"]),
    ("; only a comment\n\n", ["no map rows"]),
    ("S\nS\n", ["at least 2x2"]),
])
def test_bad_maps_name_the_problem(text, words):
    with pytest.raises(MapFormatError) as exc:
        GridMap.from_text(text, source="bad.map")
    msg = str(exc.value)
    assert msg.startswith("bad.map")
    for w in words:
        assert w in msg


def test_line_numbers_count_comments():
    with pytest.raises(MapFormatError, match="line 3, column 1"):
        GridMap.from_text("; c\nS..\n?..\n")


def test_binary_file_is_refused(tmp_path):
    p = tmp_path / "x.map"
    p.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(MapFormatError, match="not a UTF-8"):
        GridMap.load(p)


def test_check_free_names_the_cell():
    m = GridMap.from_text(SMALL)
    with pytest.raises(ValueError, match=r"start \(4, 0\) is an obstacle"):
        m.check_free((4, 0), "start")
    with pytest.raises(ValueError, match="outside the 8x3 map"):
        m.check_free((9, 0), "start")
    with pytest.raises(ValueError, match="hazard"):
        m.check_free((2, 2))


def test_constructor_validation():
    with pytest.raises(ValueError, match="no safe-zone"):
        GridMap(np.zeros((3, 3), bool), np.zeros((3, 3), bool))
    safe = np.zeros((3, 3), bool)
    safe[0, 0] = True
    obst = safe.copy()
    with pytest.raises(ValueError, match=r"safe-zone cell \(0, 0\)"):
        GridMap(obst, safe)
    with pytest.raises(ValueError, match="shape"):
        GridMap(np.zeros((3, 3), bool), np.ones((2, 3), bool))


# --- issue 9: maps that cannot be played, size limit, BOM, OS errors -----------------------------
from hazard_sim.grid import MAX_SIDE, check_playable  # noqa: E402
from hazard_sim.mapformats import load_playable  # noqa: E402


@pytest.mark.parametrize("text, words", [
    ("SS\nSS\n", "no open start cell"),
    ("S@@\nS@#\n", "no open start cell"),
    ("S@..\nS@..\n", "cannot be reached from any start cell"),
    ("S#..\n##..\n", "cannot be reached from any start cell"),     # initial water in between
    ("S@R.\nS@..\n", "cannot be reached from the start 'R' at (2, 0)"),
    ("S.@.\n.@..\n", "cannot be reached from any start cell"),    # a diagonal squeeze is no path
])
def test_unplayable_maps_name_file_and_reason(tmp_path, text, words):
    p = tmp_path / "bad.map"
    p.write_text(text)
    GridMap.load(p)  # the format itself is fine
    with pytest.raises(MapFormatError, match=f"^{p}: .*{words}".replace("(", r"\(").replace(")", r"\)")):
        load_playable(p)


def test_playable_maps_pass():
    for text in ("S.\nS.\n", "S@.\nS..\n", "S.@R\nS...\n", SMALL):
        check_playable(GridMap.from_text(text))
    from hazard_sim.generator import benchmark_map
    for i in range(10):
        check_playable(benchmark_map(32, "dense", i).map)


def test_size_limit_is_checked_before_allocating(tmp_path):
    wide = tmp_path / "wide.map"
    wide.write_text("S" + "." * MAX_SIDE + "\n" + "S" * (MAX_SIDE + 1) + "\n")
    with pytest.raises(MapFormatError, match=f"{wide}: line 1: row has 4097 columns; a map is "
                                             f"at most 4096 x 4096 cells"):
        GridMap.load(wide)
    tall = tmp_path / "tall.map"
    tall.write_text("S.\n" * (MAX_SIDE + 1))
    with pytest.raises(MapFormatError, match="line 4097: more than 4096 rows"):
        GridMap.load(tall)
    huge = tmp_path / "huge.map"
    with open(huge, "wb") as fh:  # 65 MiB of comment: refused by size, unread
        fh.truncate(65 * 2**20)
    with pytest.raises(MapFormatError, match="larger than 64 MiB"):
        GridMap.load(huge)


def test_utf8_bom_is_accepted(tmp_path):
    p = tmp_path / "bom.map"
    p.write_bytes(b"\xef\xbb\xbf" + SMALL.encode())
    assert GridMap.load(p) == GridMap.from_text(SMALL)
    p.write_bytes(b"\xef\xbb\xbfS.\nS.\n")  # BOM right before a row
    assert GridMap.load(p).shape == (2, 2)


def test_os_errors_on_load_are_map_errors_naming_the_path(tmp_path, monkeypatch):
    with pytest.raises(MapFormatError, match=f"{tmp_path}: is a folder, not a map file"):
        GridMap.load(tmp_path)
    with pytest.raises(MapFormatError, match="no such map file"):
        GridMap.load(tmp_path / "missing.map")
    p = tmp_path / "secret.map"
    p.write_text("S.\nS.\n")
    import hazard_sim.fileio as fileio  # the one bounded reader (fileio.read_bounded)

    def denied(path, *a, **k):  # chmod 0 does not stop root, so the OS error is simulated
        raise PermissionError(13, "Permission denied", str(path))
    monkeypatch.setattr(fileio, "open", denied, raising=False)
    with pytest.raises(MapFormatError, match=f"{p}: permission denied"):
        GridMap.load(p)


def test_fractional_cells_are_refused():
    m = GridMap.from_text(SMALL)
    with pytest.raises(ValueError, match=r"start must be an \(x, y\) pair of ints, got \(3.7, 0\)"):
        m.check_free((3.7, 0), "start")
    with pytest.raises(ValueError, match="pair of ints"):
        m.check_free((True, 0), "start")
    assert m.check_free((np.int64(1), 2.0)) == (1, 2)
