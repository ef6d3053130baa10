"""A small synthetic stand-in for the converted HDF5 Dataset and a blob 'vision module'.

Env items: 1-3 Gaussian bumps (obstacles, 12 mm) on flat sand; the action is a coloured bar; the
label moves the obstacle nearest the bar 3 px down-slope. Robot items: one 25 mm tall elongated
blob (robot) moved 2 px along its heading (more for action 5).
"""
from __future__ import annotations

import math

import numpy as np
import torch
from scipy import ndimage
from torch.utils.data import Dataset

from diffusivegrain.predictors import Normalizer

NORM = {"state_range_mm": np.array([-10.0, 40.0]), "delta_range_mm": np.array([-30.0, 30.0]), "mm_per_px": 5.0}
MM_PER_PX = 5.0


def _bump(h: int, w: int, cx: float, cy: float, amp: float, sx: float, sy: float = None, phi: float = 0.0):
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    sy = sx if sy is None else sy
    c, s = math.cos(phi), math.sin(phi)
    u, v = c * (xx - cx) + s * (yy - cy), -s * (xx - cx) + c * (yy - cy)
    return amp * np.exp(-0.5 * ((u / sx) ** 2 + (v / sy) ** 2))


class SyntheticDataset(Dataset):
    def __init__(self, n: int = 16, size: int = 32, kind: str = "env", seed: int = 0):
        self.norm = Normalizer.from_dict(NORM)
        rng = np.random.default_rng(seed)
        self.items = [self._make(rng, size, kind) for _ in range(n)]

    def _make(self, rng, n: int, kind: str) -> dict:
        action = -np.ones((3, n, n), np.float32)
        f = n / 32.0  # geometry scales with the image size
        if kind == "env":
            k = int(rng.integers(1, 4))
            centres = [(rng.uniform(6 * f, n - 6 * f), rng.uniform(8 * f, n - 4 * f)) for _ in range(k)]
            bx = rng.uniform(6 * f, n - 6 * f)
            x0, x1, y1 = int(bx - 2 * f), int(bx + 2 * f), int(6 * f)
            action[0, int(2 * f):y1, x0:x1] = 1.0
            action[2, int(2 * f):y1, x0:x1] = 0.0
            j = int(np.argmin([abs(c[0] - bx) for c in centres]))
            moved = [(c[0], c[1] - 3.0 * f) if i == j else c for i, c in enumerate(centres)]
            s0 = sum(_bump(n, n, cx, cy, 12.0, 1.5 * f) for cx, cy in centres)
            s1 = sum(_bump(n, n, cx, cy, 12.0, 1.5 * f) for cx, cy in moved)
            aid = 6 + int(rng.integers(0, 3))
        else:
            aid = int(rng.integers(0, 6))
            cx, cy, phi = rng.uniform(10 * f, n - 10 * f), rng.uniform(10 * f, n - 10 * f), rng.uniform(-0.5, 0.5)
            step = (4.0 if aid == 5 else 1.5) * f
            s0 = _bump(n, n, cx, cy, 25.0, 3.0 * f, 1.5 * f, phi)
            s1 = _bump(n, n, cx + step * math.cos(phi), cy + step * math.sin(phi), 25.0, 3.0 * f, 1.5 * f, phi)
            action[aid % 3, 0:int(3 * f), int(4 * aid * f):int((4 * aid + 3) * f)] = 1.0
        st = torch.as_tensor(self.norm.state_to_norm(s0)[None], dtype=torch.float32)
        tg = torch.as_tensor(self.norm.delta_to_norm(s1 - s0)[None], dtype=torch.float32).clamp(-1, 1)
        return {"state": st, "action": torch.as_tensor(action), "target": tg, "action_id": torch.tensor(aid)}

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, i: int) -> dict:
        return self.items[i]


def blob_poses(height_mm: np.ndarray, mm_per_px: float) -> dict:
    """Obstacles: 6-20 mm blobs (centroid); robot: the >20 mm blob (centroid + principal axis)."""
    h = np.asarray(height_mm, float)
    out = {"obstacles": [], "robot": None}
    lab, k = ndimage.label(h > 5.0)
    for i in range(1, k + 1):
        m = lab == i
        ys, xs = np.nonzero(m)
        w = h[m]
        cx, cy = float((xs * w).sum() / w.sum()), float((ys * w).sum() / w.sum())
        if h[m].max() > 20.0:
            cov = np.cov(np.stack([xs - cx, ys - cy]), aweights=w)
            ev, evec = np.linalg.eigh(cov)
            phi = math.atan2(evec[1, -1], evec[0, -1])
            phi = (phi + math.pi / 2) % math.pi - math.pi / 2  # axis, not direction
            out["robot"] = (cx * mm_per_px, cy * mm_per_px, phi)
        else:
            out["obstacles"].append((cx * mm_per_px, cy * mm_per_px))
    return out
