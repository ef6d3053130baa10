"""Image <-> state helpers of the image methods: read a state from a height map, draw action images.

Poses and the robot pixel set are read by :mod:`diffusivegrain.vision` on its own grid
(``vision.VISION_PX``, as the converter does), and the pixel set is resampled back to the image.

Reading a predicted image, the obstacles of the state it was predicted from are carried into it:
each takes the detection it tracks to. A diffusion model's image of a moved obstacle is often lower
and softer than a camera's, below the detector's thresholds; so an obstacle no detection tracks to
is sought within ``RECOVER_RADIUS_MM`` of where it was, as the highest raised blob there (at least
``RECOVER_MIN_MM`` above the local sand, away from other obstacles and the bodies), and takes that
blob's centroid; with none, it stays where it was. The radius and heights were chosen on f_e's
validation split (manipulator data), never on the test trials.
"""
from __future__ import annotations

from typing import Sequence

import cv2
import numpy as np
import torch

from ..datasets.action_image import action_image
from ..predictors.metrics import GATE_MM, track_obstacles
from ..vision import TankGrid, detect
from ..vision.poses import VISION_PX, SceneState
from .base import SystemState
from .spec import InputSpec


RECOVER_RADIUS_MM = 60.0
RECOVER_MIN_MM = 6.0  # half the detector's obstacle_peak_mm
RECOVER_CORE = 0.5  # the blob: connected pixels above this share of its peak
RECOVER_CLEAR_MM = 30.0  # no nearer another obstacle's centre than about its radius


def observe(height_mm: np.ndarray, mm_per_px: float, previous: np.ndarray | None = None) -> SystemState:
    """The state an image shows: robot pose, obstacle centres and the robot pixel set p (``extras``).

    With ``previous`` (the obstacles of the state the image was predicted from), the obstacles are
    those carried into the image, in the order of ``previous`` (see the module docstring)."""
    h = np.asarray(height_mm, np.float32)
    tank = (h.shape[1] * mm_per_px, h.shape[0] * mm_per_px)
    grid = TankGrid(VISION_PX, tank)
    hv = h
    if h.shape != grid.shape:
        interp = cv2.INTER_AREA if h.shape[0] > grid.shape[0] else cv2.INTER_LINEAR
        hv = cv2.resize(h, (grid.shape[1], grid.shape[0]), interpolation=interp)
    st = detect(hv, grid)
    mask = st.robot_mask.astype(np.uint8)
    if mask.shape != h.shape:
        mask = cv2.resize(mask, (h.shape[1], h.shape[0]), interpolation=cv2.INTER_NEAREST)
    obstacles = np.asarray(st.obstacles, float).reshape(-1, 2)
    if previous is not None:
        obstacles = _carry_into(np.asarray(previous, float).reshape(-1, 2), obstacles, st, grid)
    return SystemState(robot=st.robot, obstacles=obstacles, height_mm=h,
                       mm_per_px=float(mm_per_px), extras={"robot_mask": mask.astype(bool)})


def robot_mask(state: SystemState) -> np.ndarray:
    """p_t of an image state: the one stored with it, else read from its image."""
    m = state.extras.get("robot_mask")
    if m is None:
        m = observe(state.height_mm, state.mm_per_px).extras["robot_mask"]
    return np.asarray(m, bool)


def action_batch(spec: InputSpec, poses: Sequence[np.ndarray | None], actions: Sequence[str]) -> torch.Tensor:
    """A_t for each (robot pose, robot action), in [-1, 1]: (B, 3, H, W). No pose: all black."""
    grid, aspec = spec.grid, spec.action_spec
    imgs = [action_image(grid, "robot", None if p is None else tuple(map(float, p)), a, aspec)
            for p, a in zip(poses, actions)]
    return torch.from_numpy(np.stack(imgs).astype(np.float32) / 127.5 - 1.0)


def _carry_into(previous: np.ndarray, detected: np.ndarray, st: SceneState, grid: TankGrid) -> np.ndarray:
    prev = list(map(tuple, previous))
    points = list(map(tuple, detected))
    found, _ = track_obstacles(prev, points, GATE_MM)
    if any(f is None for f in found):
        X, Y = grid.xy_mm()
        rel = cv2.GaussianBlur(st.rel.astype(np.float32), (0, 0), 1.0)
        taken = np.zeros(rel.shape, bool) if st.body_mask is None else st.body_mask.copy()
        for q in points:
            taken |= np.hypot(X - q[0], Y - q[1]) < RECOVER_CLEAR_MM
        for k in (k for k, f in enumerate(found) if f is None):
            window = (np.hypot(X - previous[k, 0], Y - previous[k, 1]) < RECOVER_RADIUS_MM) & ~taken
            if not window.any():
                continue
            v = np.where(window, rel, -np.inf)
            top = np.unravel_index(int(np.argmax(v)), v.shape)
            if v[top] < RECOVER_MIN_MM:
                continue
            _, lab = cv2.connectedComponents(((rel >= RECOVER_CORE * v[top]) & window).astype(np.uint8))
            ys, xs = np.nonzero(lab == lab[top])
            x, y = grid.to_mm(np.average(xs, weights=rel[ys, xs]), np.average(ys, weights=rel[ys, xs]))
            points.append((float(x), float(y)))
            taken |= np.hypot(X - x, Y - y) < RECOVER_CLEAR_MM
        found, _ = track_obstacles(prev, points, GATE_MM)  # the detections and the blobs found, together
    return np.array([p if f is None else f for p, f in zip(previous, found)], float).reshape(-1, 2)
