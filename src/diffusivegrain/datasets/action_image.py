"""The paper's RGB action image A_t (Sec. 4.1).

Each active leg's interaction path is drawn as a space-aligned gradient from blue (where the leg
enters the sand, ``ahead_mm`` in front of its hub) to red (where it leaves, ``behind_mm`` behind
it): ``effective_length_mm`` = 120 mm long, ``width_mm`` = 15 mm wide, on a black background.
Edges are anti-aliased by pixel coverage, so a 15 mm path stays visible at 18.75 mm/px.
Channel order is RGB; values are uint8 (0 = black, which the Dataset maps to -1).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry import leg_hubs
from ..vision.grid import TankGrid


@dataclass(frozen=True)
class ActionImageSpec:
    effective_length_mm: float = 120.0
    width_mm: float = 15.0
    ahead_mm: float = 30.0  # the path starts this far ahead of the hub (leg radius)

    def to_dict(self) -> dict:
        return {"effective_length_mm": self.effective_length_mm, "width_mm": self.width_mm,
                "ahead_mm": self.ahead_mm, "colour": "blue (entry, ahead of hub) -> red (exit, behind)",
                "channels": "RGB", "background": "black"}


def render_action(grid: TankGrid, hubs: list[tuple[float, float]], heading: float,
                  spec: ActionImageSpec = ActionImageSpec()) -> np.ndarray:
    """(3, H, W) uint8 RGB action image for legs at ``hubs`` sweeping along ``heading``."""
    h, w = grid.shape
    mmpx = grid.mm_per_px
    out = np.zeros((3, h, w), np.uint8)
    c, s = math.cos(heading), math.sin(heading)
    L, half, ahead = spec.effective_length_mm, spec.width_mm / 2, spec.ahead_mm
    pad = 2 * mmpx
    corners = [(S, T) for S in (ahead - L - pad, ahead + pad) for T in (-half - pad, half + pad)]
    dx = [S * c - T * s for S, T in corners]
    dy = [S * s + T * c for S, T in corners]
    for hx, hy in hubs:
        # pixel box around the path: the strip's corners, a pixel or two beyond its edges
        c0, r0 = grid.to_px(hx + min(dx), hy + max(dy))
        c1, r1 = grid.to_px(hx + max(dx), hy + min(dy))
        j0, j1 = max(int(math.floor(c0)), 0), min(int(math.ceil(c1)) + 1, w)
        i0, i1 = max(int(math.floor(r0)), 0), min(int(math.ceil(r1)) + 1, h)
        if j0 >= j1 or i0 >= i1:
            continue
        X = ((np.arange(j0, j1) + 0.5) * mmpx)[None, :].astype(np.float32)
        Y = (grid.tank_mm[1] - (np.arange(i0, i1) + 0.5) * mmpx)[:, None].astype(np.float32)
        S = (X - hx) * c + (Y - hy) * s  # along heading, + ahead
        T = -(X - hx) * s + (Y - hy) * c
        # coverage of a pixel by the strip |T| <= half, ahead - L <= S <= ahead (box-filter approximation)
        cov_t = np.clip(0.5 + (half - np.abs(T)) / mmpx, 0.0, 1.0)
        cov_t = np.minimum(cov_t, spec.width_mm / mmpx)  # thinner than a pixel: partial coverage
        cov_s = np.clip(0.5 + np.minimum(ahead - S, S - (ahead - L)) / mmpx, 0.0, 1.0)
        a = cov_t * cov_s
        f = np.clip((ahead - S) / L, 0.0, 1.0)  # 0 at entry (blue) .. 1 at exit (red)
        sub = out[:, i0:i1, j0:j1]  # rounding is monotone: the max of rounded paths = rounded max
        np.maximum(sub[0], np.rint(a * f * 255.0).astype(np.uint8), out=sub[0])
        np.maximum(sub[2], np.rint(a * (1.0 - f) * 255.0).astype(np.uint8), out=sub[2])
    return out


def action_image(grid: TankGrid, kind: str, pose: tuple[float, float, float] | None, action: str,
                 spec: ActionImageSpec = ActionImageSpec()) -> np.ndarray:
    """A_t for a robot action at the robot's pose, or a manipulator leg group at the bar's pose.
    No pose (robot not visible): an all-black image."""
    if pose is None:
        h, w = grid.shape
        return np.zeros((3, h, w), np.uint8)
    return render_action(grid, leg_hubs(kind, pose, action), pose[2], spec)
