"""Pictures of the world: text (the report's symbols), RGB arrays, PNG frames and GIFs.

Text symbols: ``.`` free, ``@`` obstacle, ``#`` hazard, ``S`` safe zone, ``G`` the goal
(safe point), ``R`` the robot. Colours: free light grey, obstacle dark grey, hazard blue, safe
zone green, goal dark green, robot orange with a light orange trail (the report's Figure 1
colours).

Pillow is needed only for PNG/GIF files.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from .fileio import atomic_write_bytes
from .grid import HAZARD, OBSTACLE

PALETTE = np.array([
    [236, 236, 236],  # 0 free
    [70, 70, 78],     # 1 obstacle
    [40, 110, 220],   # 2 hazard
    [120, 200, 120],  # 3 safe zone
    [30, 120, 50],    # 4 goal
    [250, 140, 20],   # 5 robot
    [250, 205, 150],  # 6 the robot's trail
], dtype=np.uint8)


def _layers(codes: np.ndarray, safe: np.ndarray, agent, goal) -> np.ndarray:
    lay = np.where(codes == OBSTACLE, 1, np.where(codes == HAZARD, 2, 0)).astype(np.uint8)
    lay[safe] = 3
    if goal is not None and goal[0] >= 0:
        lay[goal[1], goal[0]] = 4
    if agent is not None and agent[0] >= 0:
        lay[agent[1], agent[0]] = 5
    return lay


def ansi(codes: np.ndarray, safe: np.ndarray, agent=None, goal=None) -> str:
    """The grid as text, one row per line, north first (ends with a newline)."""
    chars = np.array(list(".@#SGR"))[_layers(codes, safe, agent, goal)]
    return "\n".join("".join(row) for row in chars) + "\n"


def rgb(codes: np.ndarray, safe: np.ndarray, agent=None, goal=None, cell: int = 8,
        trail=None) -> np.ndarray:
    """The grid as ``uint8 (h*cell, w*cell, 3)``. The robot is an orange disc 1.5 cells wide;
    ``trail`` (cells visited) is drawn light orange on dry cells."""
    lay = _layers(codes, safe, None, goal)
    if trail:
        t = np.asarray(list(trail), int).reshape(-1, 2)
        keep = lay[t[:, 1], t[:, 0]] == 0
        lay[t[keep, 1], t[keep, 0]] = 6
    img = np.repeat(np.repeat(PALETTE[lay], cell, axis=0), cell, axis=1)
    if agent is not None and agent[0] >= 0:
        h, w = codes.shape
        r = max(1.0, 0.75 * cell)
        cy, cx = (agent[1] + 0.5) * cell, (agent[0] + 0.5) * cell
        y0, y1 = int(max(0, cy - r)), int(min(h * cell, cy + r + 1))
        x0, x1 = int(max(0, cx - r)), int(min(w * cell, cx + r + 1))
        yy, xx = np.mgrid[y0:y1, x0:x1]
        disc = (xx + 0.5 - cx) ** 2 + (yy + 0.5 - cy) ** 2 <= r * r
        img[y0:y1, x0:x1][disc] = PALETTE[5]
    return img


def default_cell(width: int, height: int) -> int:
    """Pixels per cell so a map renders about 384 px wide (at least 2)."""
    return max(2, 384 // max(width, height))


def _pil():
    try:
        from PIL import Image
    except ImportError as exc:  # pragma: no cover
        raise ImportError("writing PNG/GIF files needs Pillow: pip install pillow") from exc
    return Image


def save_png(image: np.ndarray, path: str | os.PathLike) -> Path:
    """Write an RGB array as a PNG file (atomically)."""
    buf = io.BytesIO()
    _pil().fromarray(np.asarray(image, np.uint8)).save(buf, format="PNG")
    return atomic_write_bytes(path, buf.getvalue())


def save_gif(frames: Sequence[np.ndarray] | Iterable[np.ndarray], path: str | os.PathLike,
             fps: float = 8.0, hold_last: float = 1.5) -> Path:
    """Write RGB frames as a looping animated GIF (atomically); the last frame is held
    ``hold_last`` seconds."""
    Image = _pil()
    frames = [np.asarray(f, np.uint8) for f in frames]
    if not frames:
        raise ValueError("save_gif needs at least one frame")
    ims = [Image.fromarray(f).convert("P", palette=Image.Palette.ADAPTIVE, colors=32)
           for f in frames]
    ms = max(20, int(round(1000 / fps)))
    durations = [ms] * len(ims)
    durations[-1] = max(ms, int(hold_last * 1000))
    buf = io.BytesIO()
    ims[0].save(buf, format="GIF", save_all=True, append_images=ims[1:], duration=durations,
                loop=0, optimize=False, disposal=1)
    return atomic_write_bytes(path, buf.getvalue())


def world_ansi(world) -> str:
    return ansi(world.codes(), world.map.safe, world.agent, world.goal)


def world_rgb(world, cell: int | None = None, trail=None) -> np.ndarray:
    cell = default_cell(world.map.width, world.map.height) if cell is None else cell
    return rgb(world.codes(), world.map.safe, world.agent, world.goal, cell, trail)
