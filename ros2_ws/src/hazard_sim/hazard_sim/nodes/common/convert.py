"""Conversions between engine values and ROS messages (no node state).

Grids: the engine indexes ``a[y, x]`` with row 0 at the north edge. ``nav_msgs/OccupancyGrid``
puts row 0 at its origin and y up, so rows are flipped: engine row ``y`` is grid row
``height - 1 - y``, and RViz shows north up. Cell ``(x, y)`` has its centre at
``((x + 0.5) * res, (height - 1 - y + 0.5) * res)`` in the map frame.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import OccupancyGrid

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
