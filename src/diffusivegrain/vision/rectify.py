"""Depth frame + calibration -> top-down tank height map (mm along the tank normal)."""
from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np

from ..rig.calibration import CameraCalibration
from .grid import TankGrid

Z_RANGE_MM = (-60.0, 150.0)  # heights the ROI must cover (pits .. robot top; the arm above is narrow)


def fill_invalid_farthest(depth: np.ndarray, max_iters: int = 12) -> np.ndarray:
    """Fill zero (invalid) depth with the farthest valid neighbour, like RealSense hole filling
    mode 1: stereo shadows beside raised edges belong to the background. Each pass works on the
    bounding box of the remaining holes only."""
    d = depth.copy()
    kernel = np.ones((5, 5), np.uint8)
    h, w = d.shape
    for _ in range(max_iters):
        holes = d == 0
        rows, cols = np.flatnonzero(holes.any(1)), np.flatnonzero(holes.any(0))
        if rows.size == 0:
            break
        r0, r1 = max(rows[0] - 2, 0), min(rows[-1] + 3, h)
        c0, c1 = max(cols[0] - 2, 0), min(cols[-1] + 3, w)
        sub = d[r0:r1, c0:c1]
        dil = cv2.dilate(sub, kernel)
        m = holes[r0:r1, c0:c1]
        sub[m] = dil[m]
    return d


class _Projector:
    """Per (calibration, grid) constants: the tank ROI in the image and the grid's camera-frame terms."""

    def __init__(self, calib: CameraCalibration, grid: TankGrid):
        X, Y = grid.xy_mm()
        Tinv = np.linalg.inv(calib.T)
        self.fx, self.fy, self.cx, self.cy = (np.float32(v) for v in (calib.fx, calib.fy, calib.cx, calib.cy))
        # camera coordinates of (X, Y, Z): p_k = base_k + c_k * Z
        self.base = [(Tinv[k, 0] * X + Tinv[k, 1] * Y + Tinv[k, 3]).astype(np.float32) for k in range(3)]
        self.c = [np.float32(Tinv[k, 2]) for k in range(3)]
        self.t2 = [np.float32(v) for v in calib.T[2]]
        # ROI: image box covering the grid at every height in Z_RANGE_MM, plus a margin for hole filling
        us, vs = [], []
        for z in Z_RANGE_MM:
            u, v = self._uv(np.float32(z))
            us += [u.min(), u.max()]
            vs += [v.min(), v.max()]
        m = 12
        self.u0 = int(max(np.floor(min(us)) - m, 0))
        self.v0 = int(max(np.floor(min(vs)) - m, 0))
        self.u1 = int(min(np.ceil(max(us)) + m + 1, calib.width))
        self.v1 = int(min(np.ceil(max(vs)) + m + 1, calib.height))
        self.scale = np.float32(calib.depth_scale_m * 1000.0)
        u, v = self._uv(np.float32(0.0))
        self.map0 = (u - self.u0, v - self.v0)

    def _uv(self, Z):
        pz = self.base[2] + self.c[2] * Z
        u = (self.fx * (self.base[0] + self.c[0] * Z) / pz + self.cx).astype(np.float32)
        v = (self.fy * (self.base[1] + self.c[1] * Z) / pz + self.cy).astype(np.float32)
        return u, v

    def height(self, depth: np.ndarray, iterations: int) -> np.ndarray:
        roi = fill_invalid_farthest(depth[self.v0:self.v1, self.u0:self.u1])
        d_mm = roi.astype(np.float32) * self.scale
        Z = None
        for it in range(iterations):
            if it == 0:
                u, v = self.map0
            else:
                u, v = self._uv(Z)
                u -= self.u0
                v -= self.v0
            zc = cv2.remap(d_mm, u, v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            # tank z of the camera point (u, v, zc)
            k = ((u + self.u0 - self.cx) / self.fx) * self.t2[0] + ((v + self.v0 - self.cy) / self.fy) * self.t2[1] + self.t2[2]
            Z = zc * k + self.t2[3]
        return Z.astype(np.float32)


@lru_cache(maxsize=16)
def _projector(key: tuple, grid: TankGrid) -> _Projector:
    return _Projector(_CALIBS[key], grid)


_CALIBS: dict[tuple, CameraCalibration] = {}


def _key(calib: CameraCalibration) -> tuple:
    k = (calib.width, calib.height, calib.fx, calib.fy, calib.cx, calib.cy, calib.depth_scale_m,
         tuple(np.asarray(calib.tank_from_camera, float).ravel().tolist()))
    _CALIBS.setdefault(k, calib)
    return k


def height_map(depth: np.ndarray, calib: CameraCalibration, grid: TankGrid, iterations: int = 3) -> np.ndarray:
    """(H, W) uint16 depth -> grid-shaped float32 surface height in the tank frame (mm).

    Each grid point (x, y) is projected into the image at its current height estimate, the depth
    there gives a new height, and so on: parallax of raised objects is removed. Only the tank's
    ROI of the image (from the calibration) is read.
    """
    if depth.shape != (calib.height, calib.width):
        raise ValueError(f"depth is {depth.shape[1]}x{depth.shape[0]}, calibration {calib.width}x{calib.height}")
    return _projector(_key(calib), grid).height(depth, iterations)


def tank_roi(calib: CameraCalibration, grid: TankGrid) -> tuple[int, int, int, int]:
    """(u0, v0, u1, v1): the image box the height map reads."""
    p = _projector(_key(calib), grid)
    return p.u0, p.v0, p.u1, p.v1
