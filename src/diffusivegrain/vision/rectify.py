"""Depth frame + calibration -> top-down tank height map (mm along the tank normal)."""
from __future__ import annotations

import cv2
import numpy as np

from ..rig.calibration import CameraCalibration
from .grid import TankGrid


def fill_invalid_farthest(depth: np.ndarray, max_iters: int = 12) -> np.ndarray:
    """Fill zero (invalid) depth with the farthest valid neighbour, like RealSense hole filling
    mode 1: stereo shadows beside raised edges belong to the background."""
    d = depth.copy()
    kernel = np.ones((5, 5), np.uint8)
    for _ in range(max_iters):
        holes = d == 0
        if not holes.any():
            break
        dil = cv2.dilate(d, kernel)
        d[holes] = dil[holes]
    return d


def height_map(depth: np.ndarray, calib: CameraCalibration, grid: TankGrid, iterations: int = 3) -> np.ndarray:
    """(H, W) uint16 depth -> grid-shaped float32 surface height in the tank frame (mm).

    Each grid point (x, y) is projected into the image at its current height estimate, the depth
    there gives a new height, and so on: parallax of raised objects is removed.
    """
    if depth.shape != (calib.height, calib.width):
        raise ValueError(f"depth is {depth.shape[1]}x{depth.shape[0]}, calibration {calib.width}x{calib.height}")
    d_mm = fill_invalid_farthest(depth).astype(np.float32) * np.float32(calib.depth_scale_m * 1000.0)
    X, Y = grid.xy_mm()
    Z = np.zeros_like(X)
    Tinv = np.linalg.inv(calib.T).astype(np.float32)
    T = calib.T.astype(np.float32)
    for _ in range(iterations):
        pc = np.stack([X, Y, Z], -1) @ Tinv[:3, :3].T + Tinv[:3, 3]
        u = calib.fx * pc[..., 0] / pc[..., 2] + calib.cx
        v = calib.fy * pc[..., 1] / pc[..., 2] + calib.cy
        zc = cv2.remap(d_mm, u.astype(np.float32), v.astype(np.float32), cv2.INTER_LINEAR,
                       borderMode=cv2.BORDER_REPLICATE)
        xc = (u - calib.cx) * zc / calib.fx
        yc = (v - calib.cy) * zc / calib.fy
        Z = xc * T[2, 0] + yc * T[2, 1] + zc * T[2, 2] + T[2, 3]
    return Z.astype(np.float32)
