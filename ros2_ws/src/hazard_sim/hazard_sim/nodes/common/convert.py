"""Conversions between engine values and ROS messages (no node state).

Grids: the engine indexes ``a[y, x]`` with row 0 at the north edge. ``nav_msgs/OccupancyGrid``
puts row 0 at its origin and y up, so rows are flipped: engine row ``y`` is grid row
``height - 1 - y``, and RViz shows north up. Cell ``(x, y)`` has its centre at
``((x + 0.5) * res, (height - 1 - y + 0.5) * res)`` in the map frame.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import PoseStamped
from geometry_msgs.msg import Point
from nav_msgs.msg import OccupancyGrid
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from hazard_sim.floods import NEVER


def occupancy(mask_or_values: np.ndarray, header, resolution: float, value_true: int = 100) -> OccupancyGrid:
    """An OccupancyGrid from a bool mask (True -> ``value_true``, False -> 0) or int8 values."""
    a = np.asarray(mask_or_values)
    h, w = a.shape
    data = (a.astype(np.int8) * value_true if a.dtype == bool else a.astype(np.int8))[::-1]
    msg = OccupancyGrid()
    msg.header = header
    msg.info.map_load_time = header.stamp
    msg.info.resolution = float(resolution)
    msg.info.width, msg.info.height = w, h
    msg.info.origin.orientation.w = 1.0
    msg.data = data.ravel().tobytes()
    return msg


def grid_array(msg: OccupancyGrid) -> np.ndarray:
    """Back to engine orientation: ``int8 (height, width)``, row 0 north."""
    return np.frombuffer(msg.data, np.int8).reshape(msg.info.height, msg.info.width)[::-1]


OCCUPIED = 50  # an OccupancyGrid value above this counts as set (the world sends 0 or 100)


def grid_mask(msg: OccupancyGrid) -> np.ndarray:
    """``bool (height, width)``, row 0 north: the cells the grid marks (obstacle, safe, water)."""
    return grid_array(msg) > OCCUPIED


def cell_pose(cell: tuple[int, int], height: int, header, resolution: float) -> PoseStamped:
    x, y = cell
    p = PoseStamped()
    p.header = header
    p.pose.position.x = (x + 0.5) * resolution
    p.pose.position.y = (height - 1 - y + 0.5) * resolution
    p.pose.orientation.w = 1.0
    return p


def pose_cell(msg: PoseStamped, height: int, resolution: float) -> tuple[int, int]:
    x = int(msg.pose.position.x / resolution)
    row = int(msg.pose.position.y / resolution)
    return (x, height - 1 - row)


def arrival_to_msg(arrival: np.ndarray) -> np.ndarray:
    """int32 field (NEVER = int32 max) to the message's uint32 (NEVER = uint32 max), north first."""
    a = arrival.astype(np.int64)
    out = np.where(a >= NEVER, np.iinfo(np.uint32).max, a).astype(np.uint32)
    return out.ravel()


def arrival_from_msg(values, width: int, height: int) -> np.ndarray:
    a = np.asarray(values, np.uint32).astype(np.int64).reshape(height, width)
    return np.where(a >= np.iinfo(np.uint32).max, NEVER, a).astype(np.int32)


#: RViz colours (r, g, b, a) of the markers
COLOURS = {"robot": (1.0, 0.55, 0.0, 1.0), "start": (0.2, 0.4, 1.0, 0.9),
           "safe_zone": (0.1, 0.8, 0.2, 0.5), "forecast_front": (0.3, 0.6, 1.0, 0.6)}


def _centre(cell: tuple[int, int], height: int, resolution: float, z: float = 0.0) -> Point:
    x, y = cell
    return Point(x=(x + 0.5) * resolution, y=(height - 1 - y + 0.5) * resolution, z=z)


def marker(ns: str, kind: int, header, resolution: float, cells, height: int,
           scale: float = 1.0, z: float = 0.0) -> Marker:
    """One marker of namespace ``ns`` (id 0, so each message replaces the last) over map
    cells: SPHERE / CYLINDER at the first cell, CUBE_LIST over all of them. An empty cell list
    deletes the marker."""
    m = Marker(header=header, ns=ns, id=0, type=kind)
    cells = list(cells)
    if not cells:
        m.action = Marker.DELETE
        return m
    m.action = Marker.ADD
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = resolution * scale
    m.scale.z = resolution * (0.2 if kind == Marker.CUBE_LIST else scale)
    m.color = ColorRGBA(**dict(zip("rgba", COLOURS[ns])))
    if kind == Marker.CUBE_LIST:
        m.points = [_centre(c, height, resolution, z) for c in cells]
    else:
        m.pose.position = _centre(cells[0], height, resolution, z + resolution * scale / 2)
    return m


def world_markers(header, resolution: float, height: int, robot, start, safe: np.ndarray,
                  fixed: tuple | None = None) -> MarkerArray:
    """The robot (sphere), its start cell (flat cylinder) and the safe zone (cubes).
    ``fixed``: :func:`fixed_markers` of the same start, safe zone, resolution and height, built
    once (a 256x256 map's safe zone is thousands of cubes: building them every tick was most of
    the world node's tick); their headers are set to ``header`` here."""
    start_m, safe_m = fixed if fixed is not None else fixed_markers(header, resolution, height,
                                                                    start, safe)
    start_m.header = safe_m.header = header
    return MarkerArray(markers=[
        marker("robot", Marker.SPHERE, header, resolution, [robot], height, 0.7),
        start_m, safe_m])


def fixed_markers(header, resolution: float, height: int, start, safe: np.ndarray) -> tuple:
    """The markers of :func:`world_markers` that do not move within an episode: the start cell
    and the safe zone."""
    ys, xs = np.nonzero(safe)
    start_m = marker("start", Marker.CYLINDER, header, resolution, [start], height, 0.8)
    start_m.scale.z = 0.05 * resolution
    start_m.pose.position.z = 0.025 * resolution
    safe_m = marker("safe_zone", Marker.CUBE_LIST, header, resolution,
                    zip(xs.tolist(), ys.tolist()), height)
    return start_m, safe_m


def front_marker(header, resolution: float, arrival: np.ndarray, tick: int, horizon: int) -> MarkerArray:
    """The forecast front: cells the water reaches after ``tick`` and by ``tick + horizon``."""
    ys, xs = np.nonzero((arrival > tick) & (arrival <= tick + horizon))
    return MarkerArray(markers=[marker("forecast_front", Marker.CUBE_LIST, header, resolution,
                                       zip(xs.tolist(), ys.tolist()), arrival.shape[0], z=0.1)])
