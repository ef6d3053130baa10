"""Top-down depth camera modelled on the RealSense D435i (z16 depth, 1 mm units).

The camera looks along the tank normal from ``height_above_sand_mm``. Each pixel's ray is
intersected with the composite surface (sand, obstacles, robot or manipulator, tank walls). The
depth carries stereo noise growing with z^2, 1 mm quantisation, invalid (zero) pixels where the
second imager is occluded (the band beside raised edges) and a few random dropouts.

The intersection is two fixed-point steps (ray at the height last hit), not a first-hit march.
Where a tall body stands between the camera and the ground the steps can land behind it, so the
ground a real camera would not see shows through: measured on an 80 mm box 200 mm from the nadir,
9 % of the pixels differ by > 5 mm from a first-hit march, and after rectification the box covers
its true footprint (35 extra cells of 1,782 at 3 mm), where the march gives 629 extra cells of
body height on the far side. Simulated frames are therefore kinder to the vision than a real
camera at the bodies' far edges.
"""
from __future__ import annotations

import math

import cv2
import numba as nb
import numpy as np

from ..rig.calibration import CameraCalibration, top_down_calibration
from .config import CameraConfig

SURFACE_RES_MM = 1.5  # composite surface map resolution
FLOOR_Z_MM = -900.0  # lab floor beyond the tank, far outside the working range


@nb.njit(cache=True, nogil=True)
def _ray_map(s, ku, kv, H, cx, cy, x0, y0, res, mx, my):
    """Surface-map coordinates where each pixel's ray meets the height ``s`` it last hit."""
    ny, nx = s.shape
    for i in range(ny):
        for j in range(nx):
            Z = H - s[i, j]
            mx[i, j] = ((cx + ku[i, j] * Z) - x0) / res - np.float32(0.5)
            my[i, j] = ((cy - kv[i, j] * Z) - y0) / res - np.float32(0.5)


@nb.njit(cache=True, nogil=True)
def _to_z16(s, H, fb, subpixel, noise, uniform, dropout, occluded, out):
    """Range with z^2 stereo noise, 1 mm quantisation; 0 where invalid (occluded, dropout, range)."""
    ny, nx = s.shape
    for i in range(ny):
        for j in range(nx):
            Z = H - s[i, j]
            if occluded[i, j] or uniform[i, j] < dropout or Z < 280.0 or Z > 10000.0:
                out[i, j] = 0  # D435 min-z at 848x480 and max range
                continue
            d = Z + Z * Z * subpixel / fb * noise[i, j]
            out[i, j] = np.uint16(min(max(np.rint(d), 0.0), 65535.0))


@nb.njit(cache=True, nogil=True)
def _occlusion(disp, occ):
    ny, nx = disp.shape
    for i in range(ny):
        best = -np.inf  # max over u' > u of d(u') - u'
        for j in range(nx - 1, -1, -1):
            g = disp[i, j] - np.float32(j)
            occ[i, j] = best >= g
            best = max(best, g)


class DepthCamera:
    def __init__(self, cfg: CameraConfig, tank_mm: tuple[float, float], slope_deg: float):
        self.cfg = cfg
        self.tank = tank_mm
        self.calib: CameraCalibration = top_down_calibration(
            width=cfg.width, height=cfg.height, fx=cfg.fx, fy=cfg.fy,
            height_above_sand_mm=cfg.height_above_sand_mm, tank_size_mm=tank_mm, slope_deg=slope_deg,
            serial="SIM-D435I-0001", model="Intel RealSense D435I (simulated)",
        )
        H = cfg.height_above_sand_mm
        # Surface map covers the camera's footprint at the lowest modelled surface.
        half_w = (cfg.width / 2 + 2) * H / cfg.fx
        half_h = (cfg.height / 2 + 2) * H / cfg.fy
        cxt, cyt = tank_mm[0] / 2, tank_mm[1] / 2
        self.x0, self.y0 = cxt - half_w, cyt - half_h
        self.mw = int(math.ceil(2 * half_w / SURFACE_RES_MM))
        self.mh = int(math.ceil(2 * half_h / SURFACE_RES_MM))
        xs = self.x0 + (np.arange(self.mw) + 0.5) * SURFACE_RES_MM
        ys = self.y0 + (np.arange(self.mh) + 0.5) * SURFACE_RES_MM
        self.map_x, self.map_y = xs, ys
        inside_x = (xs >= 0) & (xs < tank_mm[0])
        inside_y = (ys >= 0) & (ys < tank_mm[1])
        wall = 10.0
        rim_x = (xs >= -wall) & (xs < tank_mm[0] + wall)
        rim_y = (ys >= -wall) & (ys < tank_mm[1] + wall)
        self.inside = inside_y[:, None] & inside_x[None, :]
        rim = rim_y[:, None] & rim_x[None, :]
        self.background = np.where(rim & ~self.inside, cfg.wall_height_mm, FLOOR_Z_MM).astype(np.float32)
        # Tank interior location inside the surface map.
        self.ix0 = int(np.argmax(inside_x))
        self.iy0 = int(np.argmax(inside_y))
        self.iw = int(inside_x.sum())
        self.ih = int(inside_y.sum())
        u = np.arange(cfg.width, dtype=np.float32)[None, :]
        v = np.arange(cfg.height, dtype=np.float32)[:, None]
        self._ku = np.broadcast_to((u - self.calib.cx) / cfg.fx, (cfg.height, cfg.width)).astype(np.float32)
        self._kv = np.broadcast_to((v - self.calib.cy) / cfg.fy, (cfg.height, cfg.width)).astype(np.float32)
        H0 = np.float32(cfg.height_above_sand_mm)
        self._mx0 = (((cxt + self._ku * H0) - self.x0) / SURFACE_RES_MM - 0.5).astype(np.float32)
        self._my0 = (((cyt - self._kv * H0) - self.y0) / SURFACE_RES_MM - 0.5).astype(np.float32)
        self.frame_number = 0

    def surface_map(self, sand_h: np.ndarray) -> np.ndarray:
        """Composite surface (mm, tank z) on the map grid, starting from the sand bed."""
        surf = self.background.copy()
        sand = cv2.resize(sand_h.astype(np.float32), (self.iw, self.ih), interpolation=cv2.INTER_LINEAR)
        surf[self.iy0 : self.iy0 + self.ih, self.ix0 : self.ix0 + self.iw] = sand
        return surf

    def stamp(self, surf: np.ndarray, x: float, y: float, reach: float, fn) -> None:
        """surf = max(surf, fn(X, Y)) over the map cells within ``reach`` of (x, y)."""
        j0 = max(int((x - reach - self.x0) / SURFACE_RES_MM), 0)
        j1 = min(int((x + reach - self.x0) / SURFACE_RES_MM) + 1, self.mw)
        i0 = max(int((y - reach - self.y0) / SURFACE_RES_MM), 0)
        i1 = min(int((y + reach - self.y0) / SURFACE_RES_MM) + 1, self.mh)
        if j0 >= j1 or i0 >= i1:
            return
        X, Y = np.meshgrid(self.map_x[j0:j1], self.map_y[i0:i1])
        np.maximum(surf[i0:i1, j0:j1], fn(X, Y).astype(np.float32), out=surf[i0:i1, j0:j1])

    def stamp_polygon(self, surf: np.ndarray, corners_xy: np.ndarray, z: float) -> None:
        """Raise a flat-topped box with the given tank-frame outline to height z."""
        pts = np.round((corners_xy - [self.x0, self.y0]) / SURFACE_RES_MM - 0.5).astype(np.int32)
        j0, i0 = np.maximum(pts.min(axis=0), 0)
        j1, i1 = np.minimum(pts.max(axis=0) + 1, (surf.shape[1], surf.shape[0]))
        if j0 >= j1 or i0 >= i1:
            return
        mask = np.zeros((i1 - i0, j1 - j0), np.uint8)
        cv2.fillConvexPoly(mask, pts - [j0, i0], 1)
        sub = surf[i0:i1, j0:j1]
        sub[(mask > 0) & (sub < z)] = z

    def render(self, surf: np.ndarray, rng: np.random.Generator, timestamp: float):
        """Ray-cast the surface map into a z16 depth frame."""
        from ..rig.base import DepthFrame

        c = self.cfg
        H = np.float32(c.height_above_sand_mm)
        cxt, cyt = self.tank[0] / 2, self.tank[1] / 2
        s = cv2.remap(surf, self._mx0, self._my0, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                      borderValue=float(FLOOR_Z_MM))  # rays meet the groomed plane first
        mx, my = np.empty_like(s), np.empty_like(s)
        res = np.float32(SURFACE_RES_MM)
        for _ in range(2):  # fixed-point ray / surface intersection
            _ray_map(s, self._ku, self._kv, H, np.float32(cxt), np.float32(cyt), np.float32(self.x0),
                     np.float32(self.y0), res, mx, my)
            s = cv2.remap(surf, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                          borderValue=float(FLOOR_Z_MM))
        fb = np.float32(c.fx * c.baseline_mm)
        occluded = self._occluded(fb / (H - s))
        noise = rng.standard_normal(s.shape, dtype=np.float32)
        uniform = rng.random(s.shape, dtype=np.float32)
        out = np.empty(s.shape, np.uint16)
        _to_z16(s, H, fb, np.float32(c.subpixel), noise, uniform, np.float32(c.dropout), occluded, out)
        self.frame_number += 1
        return DepthFrame(out, timestamp, self.frame_number)

    @staticmethod
    def _occluded(disp: np.ndarray) -> np.ndarray:
        """Pixels hidden from the right imager: a point u' > u covers u when
        d(u') - d(u) >= u' - u, i.e. when the suffix maximum of d - u beats d(u) - u."""
        occ = np.empty(disp.shape, np.bool_)
        _occlusion(disp, occ)
        return occ
