"""Image <-> state helpers of the image methods: read a state from a height map, draw action images.

Poses and the robot pixel set are read by :mod:`diffusivegrain.vision` on its own grid
(``vision.VISION_PX``, as the converter does), and the pixel set is resampled back to the image.
"""
from __future__ import annotations

from typing import Sequence

import cv2
import numpy as np
import torch

from ..datasets.action_image import action_image
from ..predictors.poses import GATE_MM, track_obstacles
from ..vision import TankGrid, detect
from ..vision.poses import VISION_PX
from .base import SystemState
from .spec import InputSpec


def observe(height_mm: np.ndarray, mm_per_px: float) -> SystemState:
    """The state an image shows: robot pose, obstacle centres and the robot pixel set p (``extras``)."""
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
    return SystemState(robot=st.robot, obstacles=np.asarray(st.obstacles, float).reshape(-1, 2), height_mm=h,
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


def carry_obstacles(previous: np.ndarray, detected: np.ndarray) -> np.ndarray:
    """Obstacles of the next state in the order of ``previous``: each is the detection it tracks to
    (gated Hungarian, the metrics' gate), or stays where it was when no detection tracks to it.
    Detections that track to no previous obstacle are dropped."""
    prev = np.asarray(previous, float).reshape(-1, 2)
    found, _ = track_obstacles(list(map(tuple, prev)), list(map(tuple, np.asarray(detected).reshape(-1, 2))), GATE_MM)
    return np.array([p if f is None else f for p, f in zip(prev, found)], float).reshape(-1, 2)
