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
    holes = d == 0
    o_r, o_c = 0, 0  # offset of ``holes`` in the image: holes only shrink, so each pass looks inside the last box
    for _ in range(max_iters):
        rows, cols = np.flatnonzero(holes.any(1)), np.flatnonzero(holes.any(0))
        if rows.size == 0:
            break
        r0, r1 = max(o_r + rows[0] - 2, 0), min(o_r + rows[-1] + 3, h)
        c0, c1 = max(o_c + cols[0] - 2, 0), min(o_c + cols[-1] + 3, w)
        sub = d[r0:r1, c0:c1]
        dil = cv2.dilate(sub, kernel)
        m = sub == 0
        sub[m] = dil[m]
        holes, o_r, o_c = sub == 0, r0, c0
    return d


class _Projector:
    """Per (calibration, grid) constants: the tank ROI in the image and the grid's camera-frame terms.

    A grid point (X, Y) at height Z sits at camera coordinates p = base + c Z, so its pixel is
    u = (fx p_x) / p_z + cx, v = (fy p_y) / p_z + cy, and the depth read there gives the tank height
    Z' = zc k + T[2, 3] with k = (T[2, 0] p_x + T[2, 1] p_y) / p_z + T[2, 2]. The terms that do not
    depend on Z are computed once here."""

    def __init__(self, calib: CameraCalibration, grid: TankGrid):
        X, Y = grid.xy_mm()
        Tinv = np.linalg.inv(calib.T)
        t2 = calib.T[2]
        base = [(Tinv[k, 0] * X + Tinv[k, 1] * Y + Tinv[k, 3]).astype(np.float32) for k in range(3)]
        c = [float(Tinv[k, 2]) for k in range(3)]
        self.fx, self.fy, self.cx, self.cy = calib.fx, calib.fy, calib.cx, calib.cy
        self.base2, self.c2 = base[2], np.float32(c[2])
        self.au = (np.float32(calib.fx) * base[0], np.float32(calib.fx * c[0]))  # fx p_x = au0 + au1 Z
        self.av = (np.float32(calib.fy) * base[1], np.float32(calib.fy * c[1]))
        self.ak = ((np.float32(t2[0]) * base[0] + np.float32(t2[1]) * base[1]).astype(np.float32),
                   np.float32(t2[0] * c[0] + t2[1] * c[1]))
        self.t22, self.t23 = np.float32(t2[2]), np.float32(t2[3])
        # ROI: image box covering the grid at every height in Z_RANGE_MM, plus a margin for hole filling
        us, vs = [], []
        for z in Z_RANGE_MM:
            u, v, _ = self._terms(np.float32(z), 0.0, 0.0)
            us += [u.min(), u.max()]
            vs += [v.min(), v.max()]
        m = 12
        self.u0 = int(max(np.floor(min(us)) - m, 0))
        self.v0 = int(max(np.floor(min(vs)) - m, 0))
        self.u1 = int(min(np.ceil(max(us)) + m + 1, calib.width))
        self.v1 = int(min(np.ceil(max(vs)) + m + 1, calib.height))
        self.scale = np.float32(calib.depth_scale_m * 1000.0)
        self.start = self._terms(np.float32(0.0), self.u0, self.v0)

    def _terms(self, Z, u0: float, v0: float):
        """ROI pixel (u, v) of every grid point at height Z (array or scalar) and its k."""
        inv = 1.0 / (self.base2 + self.c2 * Z)
        u = self.au[1] * Z
        u += self.au[0]
        u *= inv
        u += np.float32(self.cx - u0)
        v = self.av[1] * Z
        v += self.av[0]
        v *= inv
        v += np.float32(self.cy - v0)
        k = self.ak[1] * Z
        k += self.ak[0]
        k *= inv
        k += self.t22
        return u.astype(np.float32, copy=False), v.astype(np.float32, copy=False), k.astype(np.float32, copy=False)

    def height(self, depth: np.ndarray, iterations: int) -> np.ndarray:
        roi = fill_invalid_farthest(depth[self.v0:self.v1, self.u0:self.u1])
        d_mm = roi.astype(np.float32) * self.scale
        u, v, k = self.start
        for it in range(iterations):
            if it:
                u, v, k = self._terms(Z, self.u0, self.v0)
            zc = cv2.remap(d_mm, u, v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            Z = zc * k + self.t23
        return Z.astype(np.float32, copy=False)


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
