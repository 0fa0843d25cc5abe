"""The agent's sensors and the observation station.

Proximity sensor
    An ``n x n`` window ``F`` (default ``n = 8``) of cell codes around the agent: 0 free,
    1 obstacle (cells off the map read 1), 2 hazard. ``F[i, j]`` is cell
    ``(x - n//2 + j, y - n//2 + i)`` for the agent at ``(x, y)``, so the agent sits at
    ``F[n//2, n//2]``: exactly centred for odd ``n``; for even ``n`` the window reaches ``n//2``
    cells north/west and ``n//2 - 1`` cells south/east of the agent. The safe zone reads 0.

Sonar
    Four ranges, north, east, south, west (``SONAR_DIRECTIONS``): the distance [cells] from the
    agent to the first obstacle cell or map edge in that direction, so 1 means blocked next door,
    capped at ``max_range`` (``max_range`` means "nothing closer"). Sonar sees obstacles, not
    water. Values are in ``1 .. max_range``.

Observation station
    Splits the map into a ``k x k`` partition (default 2 x 2 = 4 quadrants; region ``r = i * k + j``
    for block row ``i`` from the north and block column ``j`` from the west; cell ``(x, y)`` is in
    block ``(y * k // h, x * k // w)``; on a map narrower than ``k`` some regions are empty and
    always read 0) and reports, per region, 2 if hazard is in it now, 1 if
    hazard will reach it within ``forecast`` ticks, 0 otherwise. It reads the flood's arrival-time
    field, has no noise, and says nothing about the agent's position.
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass, fields

import numpy as np

from . import core
from .config import check_known
from .floods import NEVER
from .scenario import SETTINGS, check

SONAR_DIRECTIONS = ("north", "east", "south", "west")
PLAN_ORDER = core.WEST_ORDER  # west_plan's move order: W, NW, SW, N, S, NE, SE, E


OMITTED_UNSET = ("home", "recall", "recall_margin", "recall_margin_cost", "home_straight")


@dataclass(frozen=True)
class SensorConfig:
    """window: proximity window side [cells]. sonar_range: sonar cap [cells]. regions: station
    partition k (k x k regions). forecast: station horizon [ticks]. Defaults and ranges are the
    declarations in :mod:`hazard_sim.scenario`."""

    window: int = SETTINGS["window"].default
    sonar_range: int = SETTINGS["sonar_range"].default
    regions: int = SETTINGS["regions"].default
    forecast: int = SETTINGS["forecast"].default
    station: bool = SETTINGS["station"].default
    home: bool = SETTINGS["home"].default
    recall: bool = SETTINGS["recall"].default
    recall_margin: int = SETTINGS["recall_margin"].default
    recall_margin_cost: int = SETTINGS["recall_margin_cost"].default
    home_straight: bool = SETTINGS["home_straight"].default

    def __post_init__(self) -> None:
        for f in fields(self):  # ranges: hazard_sim.scenario
            object.__setattr__(self, f.name, check(f.name, getattr(self, f.name), f"sensor {f.name}"))
        if self.recall and not self.home:
            raise ValueError("sensor recall is the map prior's memory of water: it needs home "
                             "true (got recall true, home false; set recall false too, or home "
                             "true)")
        if (self.recall_margin or self.recall_margin_cost) and not self.recall:
            raise ValueError(f"sensor recall_margin {self.recall_margin} / recall_margin_cost "
                             f"{self.recall_margin_cost} keep the way home off the water seen: "
                             f"they need recall true (set both to 0, or recall true)")
        if self.home_straight and not self.home:
            raise ValueError("sensor home_straight is the map prior's tie-break: it needs home "
                             "true (got home_straight true, home false; set home_straight "
                             "false too, or home true)")

    @property
    def recall_margins(self) -> tuple[int, int]:
        """``(recall_margin [cells], recall_margin_cost [moves])`` as the map prior applies
        them: ``(0, 0)`` unless both are set."""
        m, c = self.recall_margin, self.recall_margin_cost
        return (m, c) if m and c else (0, 0)

    @property
    def key_size(self) -> int:
        """Length [bytes] of the observation key: window cells + 4 sonar (+ k*k regions when
        ``station``, + 2 map-prior bytes when ``home``)."""
        return self.window ** 2 + 4 + (self.regions ** 2 if self.station else 0) + \
            (2 if self.home else 0)

    def to_dict(self) -> dict:
        """The fields as plain data; ``home``, ``recall``, the margin and ``home_straight`` only
        when set (files before them stay as they were, and read as false / 0)."""
        return {f.name: (bool(v) if isinstance(v, bool) else int(v))
                for f in fields(self) for v in [getattr(self, f.name)]
                if f.name not in OMITTED_UNSET or v}

    @classmethod
    def from_dict(cls, data: dict) -> "SensorConfig":
        check_known(cls, data, "sensor parameter")
        return cls(**data)


#: every sensor setting's name, as the observation record of a Q-table spells it
SENSOR_SETTINGS = tuple(f.name for f in fields(SensorConfig))


def sonar_table(obstacles: np.ndarray, max_range: int) -> np.ndarray:
    """Sonar readings for every cell: ``uint8 (h, w, 4)``, directions N, E, S, W."""
    h, w = obstacles.shape
    out = np.empty((h, w, 4), np.int32)
    # north: run length of free cells above, +1
    run = np.zeros(w, np.int32)
    for y in range(h):
        out[y, :, 0] = run + 1
        run = np.where(obstacles[y], 0, run + 1)
    run = np.zeros(w, np.int32)
    for y in range(h - 1, -1, -1):
        out[y, :, 2] = run + 1
        run = np.where(obstacles[y], 0, run + 1)
    run = np.zeros(h, np.int32)
    for x in range(w):
        out[:, x, 3] = run + 1
        run = np.where(obstacles[:, x], 0, run + 1)
    run = np.zeros(h, np.int32)
    for x in range(w - 1, -1, -1):
        out[:, x, 1] = run + 1
        run = np.where(obstacles[:, x], 0, run + 1)
    return np.minimum(out, max_range).astype(np.uint8)


def region_bounds(n: int, k: int) -> list[tuple[int, int]]:
    """Half-open index ranges of the ``k`` blocks along a side of ``n`` cells
    (cell ``c`` is in block ``c * k // n``). With ``k > n`` some blocks are empty."""
    starts = [-(-i * n // k) for i in range(k + 1)]  # ceil(i * n / k)
    return [(starts[i], starts[i + 1]) for i in range(k)]


class ObservationStation:
    """The hazard-region vector from an arrival-time field (see module docstring).

    ``prepare(arrival)`` once per field, then ``vector(t)`` per tick: ``uint8 (k*k,)``, one cached
    array per interval between the ticks at which it changes.
    """

    def __init__(self, shape: tuple[int, int], regions: int = 2, forecast: int = 8) -> None:
        h, w = shape
        self.k = int(regions)
        self.forecast = int(forecast)
        self._rows = region_bounds(h, self.k)
        self._cols = region_bounds(w, self.k)
        self.first_arrival = np.full(self.k * self.k, NEVER, np.int64)
        self._changes: list[int] = []
        self._by_interval: dict[int, tuple[np.ndarray, bytes]] = {}

    def prepare(self, arrival: np.ndarray) -> None:
        fa = np.array([arrival[r0:r1, c0:c1].min() if r1 > r0 and c1 > c0 else NEVER
                       for r0, r1 in self._rows for c0, c1 in self._cols], dtype=np.int64)
        self.first_arrival = fa
        finite = fa[fa < NEVER]
        # the vector is constant between consecutive change ticks: cache one per interval
        self._changes = sorted(set((finite - self.forecast).tolist()) | set(finite.tolist()))
        self._by_interval = {}

    def compute(self, t: int) -> np.ndarray:
        """The vector at tick ``t``, computed afresh (no cache): :func:`hazard_sim.core.station_codes`."""
        out = np.empty(self.k * self.k, np.uint8)
        core.station_codes(out, self.first_arrival.tolist(), len(out), int(t), self.forecast)
        return out

    def vector(self, t: int) -> np.ndarray:
        """The vector at tick ``t`` (read-only, shared: copy to keep)."""
        return self._entry(t)[0]

    def vector_bytes(self, t: int) -> bytes:
        """``vector(t).tobytes()``, cached."""
        return self._entry(t)[1]

    def _entry(self, t: int) -> tuple[np.ndarray, bytes]:
        i = bisect_right(self._changes, t)
        e = self._by_interval.get(i)
        if e is None:
            vec = self.compute(t)
            vec.setflags(write=False)
            e = self._by_interval[i] = (vec, vec.tobytes())
        return e


def observation_key(proximity, sonar, station=b"") -> bytes:
    """The partial observation E = (F, S, station) as the bytes tabular learners index by
    (:func:`hazard_sim.core.observation_key`, which ``HazardWorld.key`` and the kernel write
    too): the ``n*n`` window codes (row-major, north first), the 4 sonar ranges (N, E, S, W),
    the ``k*k`` region codes (pass ``b""`` for the report's E = (F, S), ``station=False``).
    The ROS agent builds its keys from messages with this function. Each part is bytes or a
    sequence / array of ints in 0-255 (anything else is a ``ValueError`` naming the part)."""
    window, sonar, station = (_key_bytes(proximity, "proximity"), _key_bytes(sonar, "sonar"),
                              _key_bytes(station, "station"))
    if len(sonar) != 4:
        raise ValueError(f"sonar must be 4 ranges (N, E, S, W), got {len(sonar)}: {tuple(sonar)}")
    buf = bytearray(window + bytes(4 + len(station)))
    core.observation_key(buf, len(window), sonar, 0, station, len(station))
    return bytes(buf)


def _key_bytes(part, name: str) -> bytes:
    """``part`` of an observation key as bytes: bytes as they are, else its ints, each 0-255
    (an int64 array's raw buffer would be 8 bytes per value)."""
    if isinstance(part, (bytes, bytearray, memoryview)):
        return bytes(part)
    a = np.asarray(part)
    if a.size == 0:
        return b""
    if a.dtype.kind not in "iub" or a.min() < 0 or a.max() > 255:
        raise ValueError(f"{name} must be ints in 0-255 (cell codes, ranges [cells], region "
                         f"codes), got {part!r}")
    return a.astype(np.uint8).tobytes()


KEY_LEVELS = ("near", "layout", "route")
KEY_LEVEL_CHOICES = ("near", "layout", "layout+near", "route", "route+near", "plan", "plan+near",
                     "plan+heading", "home", "home+near", "home+compass")
HOME_LEVELS = ("home", "home+near", "home+compass")  # need the map prior (``SensorConfig.home``)


def west_plan(win: bytes, n: int) -> tuple[int, int]:
    """:func:`hazard_sim.core.west_plan`: a local plan toward the west in an ``n x n`` window
    (codes row-major, agent at ``(c, c)``, ``c = n // 2``): ``(first move, progress)``, the
    action (0-7) of the first step of the shortest path to the westmost reachable column and
    how many columns west that is; ``(8, 0)`` when nothing west is reachable."""
    return core.west_plan(win, n)


def sonar_bin(v: int) -> int:
    """A sonar range's bin in the back-off keys [cells]: 1 -> 0, 2-3 -> 1, 4-7 -> 2, 8+ -> 3
    (:func:`hazard_sim.core.sonar_bins`' rule, for one range)."""
    return core.sonar_bins((v, 0, 0, 0), 0) & 3


def key_abstraction(levels: str, cfg: SensorConfig):
    """The coarser keys of an observation key, for the learners' back-off levels.

    ``levels`` is one of ``KEY_LEVEL_CHOICES``, its levels finest first; each level's bytes are
    :func:`hazard_sim.core.level_key`'s. None keeps the station vector (whose changes at fixed
    ticks act as a clock), and only ``route``, ``plan`` and ``home`` keep the sonar, binned:

    * ``near``: the 3 x 3 cell codes around the agent (free / obstacle / hazard), plus one byte
      of water directions: bit 0 hazard somewhere in the window north of the agent's row, bit 1
      east of its column, bit 2 south, bit 3 west. 10 bytes for ``n >= 3``.
    * ``layout``: the window with hazard read as free (where the buildings are), plus ``near``.
      It carries "this place" across water patterns; ``near`` carries "water next door, go the
      other way" across places.
    * ``route`` (made to carry across *maps*): ``near``, plus one byte of west-open rows (bit
      ``i`` set when window row ``c - 3 + i``, ``i = 0..6``, a row inside the window, is free
      (no obstacle, no hazard) in every column west of the agent's, ``c = n // 2``), plus one
      byte of sonar bins (2 bits per direction N, E, S, W from bit 0: range 1 -> 0, 2-3 -> 1,
      4-7 -> 2, 8 or more -> 3). 12 bytes for ``n >= 3``: which way the street goes on toward
      the west, how far each way is open, where the water is; nothing of the place itself.

    * ``plan``: ``near``, plus :func:`west_plan` of the window (the first move of the shortest
      path, within the window, to its westmost reachable column, and how many columns west
      that is), plus the sonar-bin byte of ``route``. 13 bytes for ``n >= 3``.

    * ``heading``: no cells and no sonar, only where to go and where the water is: the two
      :func:`west_plan` bytes, the water-directions byte of ``near`` and a byte of wet
      neighbours (bit ``a`` set when the neighbour in action ``a``'s direction holds water).
      4 bytes.

    * ``home`` (needs ``cfg.home``: the key's last two bytes are the map prior,
      :func:`hazard_sim.core.home_plan`): ``near``, plus the map prior (the first move of the
      way home through the window on the static map, and its gain [moves]), plus the
      sonar-bin byte of ``route``. 13 bytes for ``n >= 3``.

    * ``compass`` (after ``home`` only): the map prior, the water-directions byte and the
      wet-neighbours byte of ``heading``. 4 bytes.

    ``levels`` may also be ``route``, ``route+near``, ``plan``, ``plan+near``,
    ``plan+heading``, ``home``, ``home+near`` or ``home+compass``. Returns
    ``f(key) -> tuple of bytes``, one per level, finest first.
    """
    if levels not in KEY_LEVEL_CHOICES:
        raise ValueError(f"key levels must be one of {', '.join(KEY_LEVEL_CHOICES)}, "
                         f"got {levels!r}")
    if levels in HOME_LEVELS and not cfg.home:
        raise ValueError(f"key levels {levels!r} read the map prior: they need the sensor "
                         f"setting home true")
    kinds = core.LEVEL_KINDS[levels]
    n = cfg.window
    c = n // 2
    nn = n * n
    north, south = c * n, (c + 1) * n
    west_cols, east_cols = tuple(range(c)), tuple(range(c + 1, n))
    H = b"\x02"
    plan = any(k in (core.LEVEL_PLAN, core.LEVEL_HEADING) for k in kinds)
    binned = any(k in (core.LEVEL_ROUTE, core.LEVEL_PLAN, core.LEVEL_HOME) for k in kinds)
    bin_of = [sonar_bin(v) for v in range(256)]  # core.sonar_bins' rule, looked up
    ring = any(k in (core.LEVEL_HEADING, core.LEVEL_COMPASS) for k in kinds)
    size = cfg.key_size
    hoff = size - 2
    out = bytearray(nn + 16)

    def water_dirs(win: bytes) -> int:
        """``near``'s water-directions byte, on bytes (the kernel reads it off the wet rows and
        columns it noted while it wrote the window)."""
        w = 0
        if H in win:
            if H in win[:north]:
                w = 1
            if H in win[south:]:
                w |= 4
            for j in east_cols:
                if H in win[j::n]:
                    w |= 2
                    break
            for j in west_cols:
                if H in win[j::n]:
                    w |= 8
                    break
        return w

    def abstraction(k: bytes) -> tuple:
        if levels in HOME_LEVELS and len(k) != size:  # without the prior, its bytes are sonar
            raise ValueError(f"key levels {levels!r} read the map prior: a key of {size} bytes "
                             f"(window {n}, home true), got {len(k)}")
        win = k[:nn]
        wd = water_dirs(win)
        wr = core.wet_ring(win, n) if ring else 0
        fa, prog = west_plan(win, n) if plan else (0, 0)
        bins = 0
        if binned:
            s0, s1, s2, s3 = k[nn:nn + 4]
            bins = bin_of[s0] | (bin_of[s1] << 2) | (bin_of[s2] << 4) | (bin_of[s3] << 6)
        return tuple(bytes(out[:core.level_key(kind, k, n, out, wd, wr, fa, prog, bins, hoff)])
                     for kind in kinds)
    return abstraction
