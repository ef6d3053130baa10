"""Rigid obstacles resting on the sand: 3D-printed hemispheres (in-distribution) and irregular rocks."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class Obstacle:
    x: float  # tank frame, mm
    y: float
    radius: float  # footprint radius, mm (mean radius for rocks)
    kind: str = "hemisphere"
    height_ratio: float = 1.0  # peak height / radius
    shape: np.ndarray = field(default_factory=lambda: np.ones(1))  # radial profile r(theta)/radius, rocks only
    z_base: float = 0.0  # sand level under the obstacle (mm)
    embed_mm: float = 3.0

    @classmethod
    def make(cls, x: float, y: float, kind: str, radius: float, shape_seed: int) -> "Obstacle":
        if kind == "hemisphere":
            return cls(x, y, radius, kind)
        if kind != "rock":
            raise ValueError(f"obstacle kind must be 'hemisphere' or 'rock', got {kind!r}")
        rng = np.random.default_rng(shape_seed)
        n = 64
        th = np.linspace(0, 2 * np.pi, n, endpoint=False)
        r = np.ones(n)
        for k in range(2, 7):  # angular harmonics: elongation and facets
            r += rng.normal(0, 0.22 / k) * np.cos(k * th + rng.uniform(0, 2 * np.pi))
        r += rng.normal(0, 0.12) * np.cos(2 * th + rng.uniform(0, 2 * np.pi))
        r = np.clip(r, 0.55, 1.5)
        return cls(x, y, radius, kind, height_ratio=float(rng.uniform(0.55, 0.95)), shape=r)

    def radial_limit(self, theta: np.ndarray) -> np.ndarray:
        if self.kind == "hemisphere":
            return np.full_like(theta, self.radius)
        n = len(self.shape)
        pos = (theta % (2 * np.pi)) / (2 * np.pi) * n
        i0 = np.floor(pos).astype(int) % n
        f = pos - np.floor(pos)
        return self.radius * ((1 - f) * self.shape[i0] + f * self.shape[(i0 + 1) % n])

    @property
    def max_radius(self) -> float:
        return float(self.radius * (self.shape.max() if self.kind == "rock" else 1.0))

    @property
    def peak_height(self) -> float:
        return self.radius * self.height_ratio - self.embed_mm

    def height_profile(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """Height above the sand level (mm) at tank points (X, Y); <= 0 outside."""
        dxy = np.stack([X - self.x, Y - self.y])
        rho = np.hypot(dxy[0], dxy[1])
        lim = self.radial_limit(np.arctan2(dxy[1], dxy[0]))
        u = np.clip(rho / lim, 0, 1)
        prof = self.radius * self.height_ratio * np.sqrt(np.clip(1 - u * u, 0, None))
        return np.where(rho < lim, prof - self.embed_mm, -1.0)

    @property
    def mass_proxy(self) -> float:
        return self.radius ** 3 * self.height_ratio


def footprint_owner(obstacles: list[Obstacle], nx: int, ny: int, dx: float) -> tuple[np.ndarray, np.ndarray]:
    """Cell ownership map (-1 free, k under obstacle k) and the cell count of each footprint."""
    owner = np.full((ny, nx), -1, dtype=np.int16)
    counts = np.ones(max(len(obstacles), 1), dtype=np.float64)
    for k, ob in enumerate(obstacles):
        r = ob.max_radius
        j0, j1 = max(int((ob.x - r) / dx), 0), min(int((ob.x + r) / dx) + 1, nx)
        i0, i1 = max(int((ob.y - r) / dx), 0), min(int((ob.y + r) / dx) + 1, ny)
        if j0 >= j1 or i0 >= i1:
            counts[k] = 1.0
            continue
        X, Y = np.meshgrid((np.arange(j0, j1) + 0.5) * dx, (np.arange(i0, i1) + 0.5) * dx)
        inside = ob.height_profile(X, Y) > -1.0
        sub = owner[i0:i1, j0:j1]
        sub[inside & (sub < 0)] = k
        counts[k] = max(float(inside.sum()), 1.0)
    return owner, counts


def resolve_contacts(obstacles: list[Obstacle], moved: np.ndarray, iterations: int = 4) -> int:
    """Push touching obstacles apart; the mover pushes, the pushed one shares the displacement.

    ``moved`` (K,) is how far each obstacle just travelled: the faster one is the pusher, and
    overlap is split in proportion to the other's inertia (mass proxy), so obstacles touch without
    interpenetrating. Returns the number of contacts resolved.
    """
    contacts = 0
    for _ in range(iterations):
        any_c = False
        for a in range(len(obstacles)):
            for b in range(a + 1, len(obstacles)):
                A, B = obstacles[a], obstacles[b]
                d = math.hypot(B.x - A.x, B.y - A.y)
                ang = math.atan2(B.y - A.y, B.x - A.x)
                ra = float(A.radial_limit(np.array([ang]))[0])
                rb = float(B.radial_limit(np.array([ang + math.pi]))[0])
                overlap = ra + rb - d
                if overlap <= 1e-6:
                    continue
                any_c = True
                contacts += 1
                ux, uy = ((B.x - A.x) / d, (B.y - A.y) / d) if d > 1e-9 else (1.0, 0.0)
                ma = A.mass_proxy * (1.0 + 1.0 / (1e-3 + moved[a]))
                mb = B.mass_proxy * (1.0 + 1.0 / (1e-3 + moved[b]))
                fa, fb = mb / (ma + mb), ma / (ma + mb)  # a resting body (static friction) barely gives way
                A.x -= ux * overlap * fa
                A.y -= uy * overlap * fa
                B.x += ux * overlap * fb
                B.y += uy * overlap * fb
        if not any_c:
            break
    return contacts
