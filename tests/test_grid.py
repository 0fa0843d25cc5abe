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
