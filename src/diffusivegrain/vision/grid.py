"""The rectified top-down image grid over the tank.

Row 0 is the up-slope end (the camera's view), column 0 the tank's x = 0 side. Pixel (r, c)
covers tank x = (c + 0.5) * mm_per_px, y = tank_y - (r + 0.5) * mm_per_px.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TankGrid:
    size_px: int
    tank_mm: tuple[float, float] = (600.0, 600.0)

    @property
    def mm_per_px(self) -> float:
        return self.tank_mm[0] / self.size_px

    @property
    def shape(self) -> tuple[int, int]:
        return (int(round(self.tank_mm[1] / self.mm_per_px)), self.size_px)

    def xy_mm(self) -> tuple[np.ndarray, np.ndarray]:
        """Tank coordinates (X, Y) of every pixel centre, each (H, W)."""
        h, w = self.shape
        x = (np.arange(w) + 0.5) * self.mm_per_px
        y = self.tank_mm[1] - (np.arange(h) + 0.5) * self.mm_per_px
        return np.meshgrid(x.astype(np.float32), y.astype(np.float32))

    def to_px(self, x_mm, y_mm):
        """Tank mm -> (col, row) as floats."""
        return np.asarray(x_mm) / self.mm_per_px - 0.5, (self.tank_mm[1] - np.asarray(y_mm)) / self.mm_per_px - 0.5

    def to_mm(self, col, row):
        return (np.asarray(col) + 0.5) * self.mm_per_px, self.tank_mm[1] - (np.asarray(row) + 0.5) * self.mm_per_px
