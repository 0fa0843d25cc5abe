"""Naive, obviously-correct reference implementations the engine's fast paths are checked against."""

import math

import numpy as np

from hazard_sim.grid import FREE, HAZARD, OBSTACLE


def proximity(obstacles, hazard_now, agent, n):
    h, w = obstacles.shape
    x, y = agent
    out = np.zeros((n, n), np.uint8)
    for i in range(n):
        for j in range(n):
            cx, cy = x - n // 2 + j, y - n // 2 + i
            if not (0 <= cx < w and 0 <= cy < h) or obstacles[cy, cx]:
                out[i, j] = OBSTACLE
            elif hazard_now[cy, cx]:
                out[i, j] = HAZARD
            else:
                out[i, j] = FREE
    return out


def sonar(obstacles, agent, max_range):
    h, w = obstacles.shape
    x, y = agent
    out = []
    for dx, dy in ((0, -1), (1, 0), (0, 1), (-1, 0)):
        d = 1
        while True:
            cx, cy = x + dx * d, y + dy * d
            if not (0 <= cx < w and 0 <= cy < h) or obstacles[cy, cx] or d >= max_range:
                break
            d += 1
        out.append(min(d, max_range))
    return np.array(out, np.uint8)


def station(arrival, t, k, forecast):
    h, w = arrival.shape
    out = np.zeros(k * k, np.uint8)
    for y in range(h):
        for x in range(w):
            r = (y * k // h) * k + (x * k // w)
            a = int(arrival[y, x])
            if a <= t:
                out[r] = 2
            elif a <= t + forecast and out[r] < 1:
                out[r] = 1
    return out


def ping_arrival(shape, centre, speed, born, open_, cap=math.inf):
    h, w = shape
    out = np.full(shape, np.iinfo(np.int32).max, np.int64)
    for y in range(h):
        for x in range(w):
            d = math.hypot(x - centre[0], y - centre[1])
            if open_[y, x] and d <= cap + 1e-9:
                out[y, x] = born + math.ceil(d / speed - 1e-9)
    return out
