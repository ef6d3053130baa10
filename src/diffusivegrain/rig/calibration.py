"""Camera intrinsics and the camera-to-tank extrinsics recorded with every trial.

Tank frame (mm): origin at the down-slope left corner of the groomed sand surface, x lateral,
y up-slope along the tilted floor, z along the tank normal (out of the sand). The groomed
surface is z = 0. The tank is tilted by ``slope_deg`` about its x axis.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np


@dataclass(frozen=True)
class CameraCalibration:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    depth_scale_m: float  # metres per z16 unit
    tank_from_camera: tuple[tuple[float, ...], ...]  # 4x4 rigid transform, mm
    tank_size_mm: tuple[float, float] = (600.0, 600.0)
    slope_deg: float = 20.0
    distortion: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
    serial: str = ""
    model: str = ""
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        T = np.asarray(self.tank_from_camera, dtype=float)
        if T.shape != (4, 4):
            raise ValueError(f"tank_from_camera must be 4x4, got {T.shape}")
        if self.width <= 0 or self.height <= 0 or self.fx <= 0 or self.fy <= 0 or self.depth_scale_m <= 0:
            raise ValueError(f"invalid camera intrinsics: {self}")

    @property
    def T(self) -> np.ndarray:
        return np.asarray(self.tank_from_camera, dtype=float)

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])

    def to_dict(self) -> dict:
        d = asdict(self)
        d["tank_from_camera"] = [list(r) for r in self.tank_from_camera]
        d["tank_size_mm"] = list(self.tank_size_mm)
        d["distortion"] = list(self.distortion)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "CameraCalibration":
        required = ("width", "height", "fx", "fy", "cx", "cy", "depth_scale_m", "tank_from_camera")
        missing = [k for k in required if k not in d]
        if missing:
            raise KeyError(f"calibration is missing field(s) {missing}")
        d = dict(d)
        d["tank_from_camera"] = tuple(tuple(float(v) for v in row) for row in d["tank_from_camera"])
        d["tank_size_mm"] = tuple(d.get("tank_size_mm", (600.0, 600.0)))
        d["distortion"] = tuple(d.get("distortion", (0.0,) * 5))
        return cls(**d)

    # --- geometry -------------------------------------------------------------------------
    def deproject(self, depth_mm: np.ndarray) -> np.ndarray:
        """(H, W) z-depth in mm -> (H, W, 3) points in the tank frame (mm). Zero depth gives NaN."""
        h, w = depth_mm.shape
        u = np.arange(w, dtype=np.float32)[None, :]
        v = np.arange(h, dtype=np.float32)[:, None]
        z = depth_mm.astype(np.float32)
        z = np.where(z > 0, z, np.nan)
        xc = (u - self.cx) * z / self.fx
        yc = (v - self.cy) * z / self.fy
        R, t = self.T[:3, :3].astype(np.float32), self.T[:3, 3].astype(np.float32)
        pts = np.stack([xc, yc, z], axis=-1) @ R.T + t
        return pts

    def project(self, points_tank: np.ndarray) -> np.ndarray:
        """(..., 3) tank-frame points (mm) -> (..., 2) pixel coordinates (u, v) and camera z-depth."""
        Tinv = np.linalg.inv(self.T)
        p = np.asarray(points_tank, dtype=float) @ Tinv[:3, :3].T + Tinv[:3, 3]
        u = self.fx * p[..., 0] / p[..., 2] + self.cx
        v = self.fy * p[..., 1] / p[..., 2] + self.cy
        return np.stack([u, v, p[..., 2]], axis=-1)


def top_down_calibration(
    width: int = 848,
    height: int = 480,
    fx: float = 427.0,
    fy: float = 427.0,
    height_above_sand_mm: float = 600.0,
    tank_size_mm: tuple[float, float] = (600.0, 600.0),
    slope_deg: float = 20.0,
    offset_mm: tuple[float, float] = (0.0, 0.0),
    yaw_deg: float = 0.0,
    serial: str = "",
    model: str = "",
) -> CameraCalibration:
    """A camera looking along the tank normal, image up = up-slope, centred over the tank."""
    cx, cy = (width - 1) / 2.0, (height - 1) / 2.0
    a = np.deg2rad(yaw_deg)
    # camera x -> tank x, camera y -> tank -y, camera z -> tank -z (then yaw about tank z)
    base = np.diag([1.0, -1.0, -1.0])
    Rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]])
    T = np.eye(4)
    T[:3, :3] = Rz @ base
    T[:3, 3] = [tank_size_mm[0] / 2 + offset_mm[0], tank_size_mm[1] / 2 + offset_mm[1], height_above_sand_mm]
    return CameraCalibration(
        width=width, height=height, fx=fx, fy=fy, cx=cx, cy=cy, depth_scale_m=0.001,
        tank_from_camera=tuple(tuple(r) for r in T), tank_size_mm=tuple(tank_size_mm),
        slope_deg=slope_deg, serial=serial, model=model,
    )
