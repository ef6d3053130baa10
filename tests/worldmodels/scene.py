"""Synthetic tank height maps with the simulator's body geometry (sim.rig._stamp_robot): a 114 x 140 mm
chassis 80 mm high, a 110 mm electronics block at its front, four 15 x 60 mm legs 70 mm high at the
body offsets (+-67.5, +-60) mm, and hemispherical obstacles (radius 25 mm, 20 mm high) on flat sand."""
from __future__ import annotations

import math

import numpy as np

from diffusivegrain.geometry import ROBOT_LEG_OFFSETS_MM
from diffusivegrain.vision import TankGrid


def _box(X, Y, pose, cx, cy, w, l):
    x, y, phi = pose
    fx, fy = math.cos(phi), math.sin(phi)
    bx = (X - x) * fy - (Y - y) * fx  # right
    by = (X - x) * fx + (Y - y) * fy  # forward
    return (np.abs(bx - cx) <= w / 2) & (np.abs(by - cy) <= l / 2)


def render(grid: TankGrid, robot=None, obstacles=(), radius_mm: float = 25.0) -> np.ndarray:
    X, Y = grid.xy_mm()
    h = np.zeros(grid.shape, np.float32)
    for ox, oy in obstacles:
        u = np.hypot(X - ox, Y - oy) / radius_mm
        h = np.maximum(h, np.where(u < 1, 20.0 * np.sqrt(np.clip(1 - u * u, 0, None)), 0.0))
    if robot is not None:
        for bx, by in ROBOT_LEG_OFFSETS_MM.values():
            h[_box(X, Y, robot, bx, by, 15.0, 60.0)] = 70.0
        h[_box(X, Y, robot, 0.0, 0.0, 114.0, 140.0)] = 80.0
        h[_box(X, Y, robot, 0.0, 33.0, 68.4, 45.0)] = 110.0
    return h
