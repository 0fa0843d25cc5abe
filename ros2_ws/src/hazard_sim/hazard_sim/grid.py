"""The grid map: cells, conventions and the plain-text map format.

Conventions used everywhere in hazard_sim:

* A map is ``width`` x ``height`` cells. Arrays are indexed ``a[y, x]``: ``x`` is the column,
  0 at the west (left) edge; ``y`` is the row, 0 at the north (top) edge, as the text file reads.
  A cell is always written as the tuple ``(x, y)``.
* Cell codes (also the proximity sensor's values): ``FREE = 0``, ``OBSTACLE = 1``, ``HAZARD = 2``.
* The safe zone is a set of free cells that never flood. The agent starts on the east (right)
  side; the safe zone is on the west (left) side for generated maps.

Text format (``.map`` files), one row of the grid per line, north first::

    ; comment lines start with ';' (blank lines are ignored too)
    ; a line "; key: value" is kept as metadata
    S....@@@.....
    S....@@@...R.
    S............

Symbols: ``.`` free, ``@`` obstacle, ``#`` hazard (flooded from tick 0, never recedes),
``S`` safe-zone cell, ``R`` the robot's start cell (optional, at most one). These are the
report's symbols (``@ . #``) plus ``S`` and ``R``. The file is UTF-8 (a byte-order mark at the
top is allowed); a map is at most ``MAX_SIDE`` x ``MAX_SIDE`` (4096 x 4096) cells and a file at
most ``MAX_FILE_BYTES`` (64 MiB), checked before anything big is allocated.

A map that parses can still be unplayable: :func:`check_playable` (and :func:`hazard_sim.mapformats.load_playable`,
which every tool and node uses for a user's map file) refuses a map without an open start cell
or whose safe zone no start can reach, naming the file and the reason.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from . import fileio
from .fileio import atomic_write_text
from .scenario import default_edge

FREE = 0
OBSTACLE = 1
HAZARD = 2

SYMBOLS = {".": "free", "@": "obstacle", "#": "hazard", "S": "safe zone", "R": "robot start"}
FORMAT_HEADER = "; hazard-relocation map v1"
MAX_SIDE = 4096                 # [cells] the largest width or height a map file may have
MAX_FILE_BYTES = 64 * 2**20     # [bytes] the largest map file read (rows plus comments)
_NOT_SYMBOLS = str.maketrans("", "", "".join(SYMBOLS))


class MapFormatError(ValueError):
    """A map file or string is not a valid map; the message names the line and column."""


@dataclass(eq=False)
class GridMap:
    """A static city grid: obstacles, initial hazard, safe zone and an optional start cell.

    ``obstacles``, ``hazard`` and ``safe`` are boolean arrays of shape ``(height, width)``.
    ``start`` is ``(x, y)`` or ``None``. ``meta`` holds free-form string metadata (generator
    seed, density, ...), saved as ``; key: value`` lines.
    """

    obstacles: np.ndarray
    safe: np.ndarray
    hazard: np.ndarray = None  # type: ignore[assignment]  # None: no hazard cells
    start: tuple[int, int] | None = None
    meta: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.obstacles = np.ascontiguousarray(self.obstacles, dtype=bool)
        if self.obstacles.ndim != 2:
            raise ValueError(f"obstacles must be a 2-D array, got shape {self.obstacles.shape}")
        h, w = self.obstacles.shape
        if w < 2 or h < 2:
            raise ValueError(f"a map must be at least 2x2 cells, got {w}x{h}")
        self.safe = np.ascontiguousarray(self.safe, dtype=bool)
        self.hazard = (np.zeros((h, w), bool) if self.hazard is None
                       else np.ascontiguousarray(self.hazard, dtype=bool))
        for name in ("safe", "hazard"):
            arr = getattr(self, name)
            if arr.shape != (h, w):
                raise ValueError(f"{name} has shape {arr.shape}, expected {(h, w)}")
        if not self.safe.any():
            raise ValueError("the map has no safe-zone cell")
        clash = self.safe & (self.obstacles | self.hazard)
        if clash.any():
            y, x = np.argwhere(clash)[0]
            raise ValueError(f"safe-zone cell ({x}, {y}) is also an obstacle or hazard")
        self.hazard &= ~self.obstacles
        if self.start is not None:
            self.start = self.check_free(self.start, "start")
        self.meta = {str(k): str(v) for k, v in dict(self.meta).items()}

    @property
    def width(self) -> int:
        return self.obstacles.shape[1]

    @property
    def height(self) -> int:
        return self.obstacles.shape[0]

    @property
    def shape(self) -> tuple[int, int]:
        """``(height, width)``, the shape of every per-cell array."""
        return self.obstacles.shape

    def in_bounds(self, cell: tuple[int, int]) -> bool:
        x, y = cell
        return 0 <= x < self.width and 0 <= y < self.height

    def check_free(self, cell, what: str = "cell") -> tuple[int, int]:
        """Return ``cell`` as an ``(x, y)`` int tuple, or raise naming it if it is not free."""
        try:
            x, y = (_index(v) for v in cell)
        except (TypeError, ValueError):
            raise ValueError(f"{what} must be an (x, y) pair of ints, got {cell!r}") from None
        if not self.in_bounds((x, y)):
            raise ValueError(f"{what} ({x}, {y}) is outside the {self.width}x{self.height} map")
        if self.obstacles[y, x]:
            raise ValueError(f"{what} ({x}, {y}) is an obstacle")
        if self.hazard[y, x]:
            raise ValueError(f"{what} ({x}, {y}) is a hazard cell")
        return (x, y)

    def codes(self) -> np.ndarray:
        """The static cell codes, ``uint8 (height, width)``: FREE, OBSTACLE or HAZARD."""
        out = self.obstacles.astype(np.uint8)
        out[self.hazard] = HAZARD
        return out

    def obstacle_fraction(self) -> float:
        return float(self.obstacles.mean())

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, GridMap):
            return NotImplemented
        return (np.array_equal(self.obstacles, other.obstacles)
                and np.array_equal(self.safe, other.safe)
                and np.array_equal(self.hazard, other.hazard)
                and self.start == other.start and self.meta == other.meta)

    # --- text format -------------------------------------------------------------------------
    def to_text(self) -> str:
        """The map in the text format (see module docstring), ending with a newline."""
        chars = np.full(self.shape, ".", dtype="<U1")
        chars[self.obstacles] = "@"
        chars[self.hazard] = "#"
        chars[self.safe] = "S"
        if self.start is not None:
            chars[self.start[1], self.start[0]] = "R"
        lines = [FORMAT_HEADER]
        lines += [f"; {k}: {v}" for k, v in self.meta.items()]
        lines += ["".join(row) for row in chars]
        return "\n".join(lines) + "\n"

    @classmethod
    def from_text(cls, text: str, source: str = "<string>") -> "GridMap":
        """Parse the text format. Errors name ``source``, the line and the column (1-based)."""
        parts = parse_text(text, source)
        if not parts["safe"].any():
            raise MapFormatError(f"{source}: no safe zone: the map needs at least one 'S' cell")
        try:
            return cls(**parts)
        except ValueError as exc:  # pragma: no cover - the checks above cover what text can say
            raise MapFormatError(f"{source}: {exc}") from None

    def save(self, path: str | os.PathLike) -> Path:
        """Write the text format atomically (a temporary file renamed over ``path``)."""
        return atomic_write_text(path, self.to_text())

    @classmethod
    def load(cls, path: str | os.PathLike) -> "GridMap":
        """Read a map file. Every failure is a :class:`MapFormatError` naming the file: missing,
        a folder, unreadable, too big, not UTF-8 text, or not the format (line and column)."""
        path = Path(path)
        data = read_bounded(path)
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise MapFormatError(f"{path}: not a UTF-8 text map file ({exc})") from None
        return cls.from_text(text, source=str(path))

    def with_meta(self, extra: Mapping[str, str]) -> "GridMap":
        return GridMap(self.obstacles, self.safe, self.hazard, self.start, {**self.meta, **extra})


def read_bounded(path: str | os.PathLike) -> bytes:
    """The bytes of a map file, at most ``MAX_FILE_BYTES``; every failure is a
    :class:`MapFormatError` naming the file (missing, a folder, unreadable, too big)."""
    return fileio.read_bounded(path, MAX_FILE_BYTES, "map file", MapFormatError,
                               f"a map file is at most {MAX_SIDE} x {MAX_SIDE} cells")


def parse_text(text: str, source: str = "<string>") -> dict:
    """The text format's parts as :class:`GridMap` keyword arguments (``obstacles``, ``safe``,
    ``hazard``, ``start``, ``meta``); ``safe`` may be empty (:mod:`hazard_sim.mapformats` then
    gives the map edge bands). Errors name ``source``, the line and the column (1-based)."""
    if text.startswith("\ufeff"):  # a UTF-8 byte-order mark (some editors write one)
        text = text[1:]
    rows: list[str] = []
    row_lines: list[int] = []
    meta: dict[str, str] = {}
    width: int | None = None
    # rows end at "\n" (or "\r\n") only: VT, FF, NEL, U+2028 ... are not line breaks here
    # (str.splitlines splits on them, cutting a row in two), and only ASCII spaces are
    # trimmed from a row's end: a tab or NBSP is an unknown symbol at its line and column
    for lineno, raw in enumerate(text.split("\n"), start=1):
        line = raw.removesuffix("\r").rstrip(" ")
        if not line.strip(" \t"):
            continue
        if line.lstrip().startswith(";"):
            body = line.lstrip()[1:].strip()
            key, sep, value = body.partition(":")
            if sep and key.strip() and " " not in key.strip():
                meta[key.strip()] = value.strip()
            continue
        if width is None:
            width = len(line)
            if width > MAX_SIDE:
                raise MapFormatError(f"{source}: line {lineno}: row has {width} columns; "
                                     f"a map is at most {MAX_SIDE} x {MAX_SIDE} cells")
        elif len(line) != width:
            raise MapFormatError(
                f"{source}: line {lineno}: row has {len(line)} columns, expected {width} "
                f"(rows must all be the same length)")
        if line.translate(_NOT_SYMBOLS):
            col, ch = next((c, ch) for c, ch in enumerate(line, start=1) if ch not in SYMBOLS)
            raise MapFormatError(
                f"{source}: line {lineno}, column {col}: unknown symbol {ch!r} "
                f"(expected one of {' '.join(SYMBOLS)})")
        if len(rows) == MAX_SIDE:
            raise MapFormatError(f"{source}: line {lineno}: more than {MAX_SIDE} rows; a map "
                                 f"is at most {MAX_SIDE} x {MAX_SIDE} cells")
        rows.append(line)
        row_lines.append(lineno)
    if not rows or width is None:
        raise MapFormatError(f"{source}: no map rows (only comments or blank lines)")
    chars = np.frombuffer("".join(rows).encode("ascii"), np.uint8).reshape(len(rows), width)
    starts = np.argwhere(chars == ord("R"))
    if len(starts) > 1:
        (y0, x0), (y1, x1) = starts[:2]
        raise MapFormatError(
            f"{source}: more than one start 'R' (line {row_lines[y0]}, column {x0 + 1} and "
            f"line {row_lines[y1]}, column {x1 + 1})")
    safe = chars == ord("S")
    if len(rows) < 2 or width < 2:
        raise MapFormatError(f"{source}: a map must be at least 2x2 cells, got {width}x{len(rows)}")
    meta.pop("hazard-relocation", None)
    start = None if len(starts) == 0 else (int(starts[0][1]), int(starts[0][0]))
    return dict(obstacles=chars == ord("@"), safe=safe, hazard=chars == ord("#"), start=start,
                meta=meta)


def _index(v) -> int:
    """``v`` as an int if it is an integer (an int, a NumPy integer or a whole float), else
    ``ValueError``: a cell is never silently truncated (``3.7`` is not cell 3)."""
    if isinstance(v, (bool, np.bool_)):
        raise ValueError(f"not an integer: {v!r}")
    if isinstance(v, (int, np.integer)):
        return int(v)
    f = float(v)
    if not f.is_integer():
        raise ValueError(f"not an integer: {v!r}")
    return int(f)


def start_band(gmap: GridMap) -> np.ndarray:
    """``bool (h, w)``: the band starts are drawn from: the map's ``start_edge`` (metadata,
    default ``east``), ``default_edge`` cells deep (columns for west/east, rows for
    north/south)."""
    edge = gmap.meta.get("start_edge", "east")
    h, w = gmap.shape
    band = np.zeros(gmap.shape, bool)
    if edge == "west":
        band[:, :default_edge(w)] = True
    elif edge == "north":
        band[:default_edge(h), :] = True
    elif edge == "south":
        band[h - default_edge(h):, :] = True
    else:
        band[:, w - default_edge(w):] = True
    return band


def start_cells(gmap: GridMap) -> np.ndarray:
    """The cells an episode may start from when none is given, ``(n, 2)`` as ``(x, y)``: the
    open cells (not obstacle, hazard or safe zone) of the start band (:func:`start_band`, the
    east strip unless the map says otherwise; every open cell when that band has none) **from
    which the safe zone can be reached**: the others are left out. Empty when none can:
    :func:`check_playable` refuses such a map. ``HazardWorld`` draws its starts from these."""
    open_ = ~(gmap.obstacles | gmap.hazard | gmap.safe)
    strip = open_ & start_band(gmap)
    pool = (strip if strip.any() else open_) & reachable_from_safe(gmap)
    return np.argwhere(pool)[:, ::-1]


def fill_4(passable: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """``bool (h, w)``: the ``passable`` cells 4-connected to a ``sources`` cell through
    ``passable`` cells (sources that are not passable are not part of it)."""
    h, w = passable.shape
    W = w + 2
    pas = np.zeros((h + 2, W), bool)
    pas[1:-1, 1:-1] = passable
    flat = pas.ravel()
    seen = np.zeros_like(flat)
    frontier = np.flatnonzero(np.pad(np.asarray(sources, bool) & passable, 1).ravel())
    seen[frontier] = True
    steps = np.array([-1, 1, -W, W])
    slot = np.zeros(flat.size, np.int64)  # scratch: drops duplicates in O(n), without a sort
    while frontier.size:
        nxt = (frontier[:, None] + steps).ravel()
        nxt = nxt[flat[nxt] & ~seen[nxt]]
        order = np.arange(nxt.size)
        slot[nxt] = order
        nxt = nxt[slot[nxt] == order]
        seen[nxt] = True
        frontier = nxt
    return seen.reshape(h + 2, W)[1:-1, 1:-1]


def reachable_from_safe(gmap: GridMap) -> np.ndarray:
    """``bool (h, w)``: the cells from which a free path (no obstacle, no initial hazard) leads
    to the safe zone. A robot's diagonal move may not squeeze between two obstacles, so such a
    path exists exactly when one exists in 4-connected steps."""
    return fill_4(~(gmap.obstacles | gmap.hazard), gmap.safe)


def check_playable(gmap: GridMap, source: str = "<map>") -> GridMap:
    """``gmap`` if an episode can be played on it, else :class:`MapFormatError` naming
    ``source`` and the reason: no open start cell, the start ``R`` cut off from the safe zone,
    or no start cell that can reach the safe zone (walls, water or the map edge in between).
    Every start the pool holds (:func:`start_cells`) can reach the safe zone; cells that cannot
    are left out. Returns the map, so ``check_playable(GridMap.load(p), p)`` reads as one step."""
    reach = reachable_from_safe(gmap)
    if gmap.start is not None:
        x, y = gmap.start
        if not reach[y, x]:
            raise MapFormatError(f"{source}: the safe zone cannot be reached from the start 'R' "
                                 f"at ({x}, {y}): obstacles, hazard or the map edge are in between")
        return gmap
    open_ = ~(gmap.obstacles | gmap.hazard | gmap.safe)
    if not open_.any():
        raise MapFormatError(f"{source}: no open start cell (every cell is an obstacle, "
                             f"hazard or safe zone); add a '.' or an 'R' cell")
    if len(start_cells(gmap)) == 0:
        band = np.argwhere(start_band(gmap) & open_)
        where = "any start cell" if len(band) == 0 else (
            f"any start cell (the open cells of the {gmap.meta.get('start_edge', 'east')} band)")
        raise MapFormatError(f"{source}: the safe zone cannot be reached from {where}: "
                             f"obstacles, hazard or the map edge are in between")
    return gmap
