"""Rigid obstacles resting on the sand: 3D-printed hemispheres (in-distribution) and irregular rocks."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from .config import ObstacleConfig
from .sand import RockMap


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
    density_g_cm3: float = 0.5  # bulk density (material x solid fraction)

    @classmethod
    def make(cls, x: float, y: float, kind: str, radius: float, shape_seed: int,
             material: ObstacleConfig = ObstacleConfig()) -> "Obstacle":
        if kind == "hemisphere":
            return cls(x, y, radius, kind, embed_mm=material.embed_mm,
                       density_g_cm3=material.pla_density_g_cm3 * material.print_fill)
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
        return cls(x, y, radius, kind, height_ratio=float(rng.uniform(0.55, 0.95)), shape=r,
                   embed_mm=material.embed_mm, density_g_cm3=material.rock_density_g_cm3)

    def radial_limit(self, theta: np.ndarray) -> np.ndarray:
        if self.kind == "hemisphere":
            return np.full_like(theta, self.radius)
        n = len(self.shape)
        pos = (theta % (2 * np.pi)) / (2 * np.pi) * n
        i0 = np.floor(pos).astype(int) % n
        f = pos - np.floor(pos)
        return self.radius * ((1 - f) * self.shape[i0] + f * self.shape[(i0 + 1) % n])

    def radius_towards(self, angle: float) -> float:
        """Outline radius in one direction (rad): :meth:`radial_limit` without numpy for hemispheres."""
        if self.kind == "hemisphere":
            return self.radius
        return float(self.radial_limit(np.float64(angle)))

    @property
    def max_radius(self) -> float:
        return float(self.radius * (self.shape.max() if self.kind == "rock" else 1.0))

    @property
    def peak_height(self) -> float:
        return self.radius * self.height_ratio - self.embed_mm

    def height_profile(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """Height above the sand level (mm) at tank points (X, Y); <= 0 outside."""
        dx, dy = np.broadcast_arrays(X - self.x, Y - self.y)  # X, Y may be broadcastable
        rho = np.hypot(dx, dy)
        lim = self.radial_limit(np.arctan2(dy, dx))
        u = np.clip(rho / lim, 0, 1)
        prof = self.radius * self.height_ratio * np.sqrt(np.clip(1 - u * u, 0, None))
        return np.where(rho < lim, prof - self.embed_mm, -1.0)

    @property
    def mass_g(self) -> float:
        """Half-ellipsoid over the outline: (2/3) x outline area x peak height, times the density."""
        area_mm2 = math.pi * self.radius ** 2 * float(np.mean(self.shape ** 2))
        return 2.0 / 3.0 * area_mm2 * self.radius * self.height_ratio * 1e-3 * self.density_g_cm3


def rock_map(obstacles: list[Obstacle], sand_h: np.ndarray, dx: float) -> RockMap:
    """Footprints, top surfaces and surrounding rings of the rocks on the sand grid; each rock
    rests on the sand under its centre."""
    ny, nx = sand_h.shape
    K = max(len(obstacles), 1)
    owner = np.full((ny, nx), -1, dtype=np.int16)
    ring = np.full((ny, nx), -1, dtype=np.int16)
    top = np.zeros((ny, nx), dtype=np.float64)
    centre = np.zeros((K, 2))
    cells = np.ones(K, dtype=np.float64)
    boxes = []
    for k, ob in enumerate(obstacles):
        centre[k] = (ob.x, ob.y)
        r = ob.max_radius + dx
        j0, j1 = max(int((ob.x - r) / dx), 0), min(int((ob.x + r) / dx) + 1, nx)
        i0, i1 = max(int((ob.y - r) / dx), 0), min(int((ob.y + r) / dx) + 1, ny)
        if j0 >= j1 or i0 >= i1:
            boxes.append(None)
            continue
        X = (np.arange(j0, j1) + 0.5)[None, :] * dx
        Y = (np.arange(i0, i1) + 0.5)[:, None] * dx
        z_base = float(sand_h[min(max(int(ob.y / dx), 0), ny - 1), min(max(int(ob.x / dx), 0), nx - 1)])
        prof = ob.height_profile(X, Y)
        inside = prof > -1.0
        sub = owner[i0:i1, j0:j1]
        mine = inside & (sub < 0)
        sub[mine] = k
        top[i0:i1, j0:j1][mine] = z_base + prof[mine]
        cells[k] = max(float(inside.sum()), 1.0)
        boxes.append((i0, i1, j0, j1, inside))
    for k, box in enumerate(boxes):
        if box is None:
            continue
        i0, i1, j0, j1, inside = box
        grown = cv2.dilate(inside.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0  # one-cell ring
        sub = ring[i0:i1, j0:j1]
        sub[grown & ~inside & (owner[i0:i1, j0:j1] < 0) & (sub < 0)] = k
    return RockMap(owner, top, ring, centre, cells)


def _contact(A: Obstacle, B: Obstacle) -> tuple[float, float, float]:
    """Unit normal from A to B and the gap between their outlines along it (negative = overlap)."""
    d = math.hypot(B.x - A.x, B.y - A.y)
    ang = math.atan2(B.y - A.y, B.x - A.x)
    ra = A.radius_towards(ang)
    rb = B.radius_towards(ang + math.pi)
    n = ((B.x - A.x) / d, (B.y - A.y) / d) if d > 1e-9 else (1.0, 0.0)
    return n[0], n[1], d - ra - rb


def collide(obstacles: list[Obstacle], disp: np.ndarray, damping: np.ndarray, slack: np.ndarray,
            passes: int = 4) -> int:
    """Quasi-static contacts in the flow: where a step would close the gap between two obstacles,
    they move on together along the contact normal (frictionless across it).

    Each obstacle is dragged by the flow with a force that falls linearly from its full drag to 0
    as it reaches the flow's displacement t, ``F = c (t - v)`` (``damping`` c, N/mm), against its
    Coulomb resistance; ``disp`` is its free displacement ``v = t - F_r / c``, and ``slack`` the
    force still needed to start one the flow cannot move (F_r - F_drag, else 0). In contact the
    forces add: ``v = (c_a v_a + c_b v_b - slack_a - slack_b) / (c_a + c_b)``, never backwards.
    Modifies ``disp`` (K, 2) in place; returns the contacts made."""
    contacts = 0
    for _ in range(passes):
        changed = False
        for a in range(len(obstacles)):
            for b in range(a + 1, len(obstacles)):
                A, B = obstacles[a], obstacles[b]
                nx, ny, gap = _contact(A, B)
                va = disp[a, 0] * nx + disp[a, 1] * ny
                vb = disp[b, 0] * nx + disp[b, 1] * ny
                if va - vb <= max(gap, 0.0) + 1e-9:  # not approaching, or stops short of touching
                    continue
                free = max(gap, 0.0)
                frac = free / (va - vb)
                va_f, vb_f = va * frac, vb * frac
                ca, cb = damping[a], damping[b]
                if va > 0:  # A pushes B along +n
                    push = ca * (va - va_f) + cb * max(vb - vb_f, 0.0) - slack[b]
                    common = max(push, 0.0) / (ca + cb) if ca + cb > 0 else 0.0
                else:  # B pushes A along -n
                    push = cb * (vb_f - vb) + ca * max(va_f - va, 0.0) - slack[a]
                    common = -max(push, 0.0) / (ca + cb) if ca + cb > 0 else 0.0
                disp[a, 0] += (va_f + common - va) * nx
                disp[a, 1] += (va_f + common - va) * ny
                disp[b, 0] += (vb_f + common - vb) * nx
                disp[b, 1] += (vb_f + common - vb) * ny
                contacts += 1
                changed = True
        if not changed:
            break
    return contacts


def impact(obstacles: list[Obstacle], k: int, ux: float, uy: float, dist: float, restitution: float) -> np.ndarray:
    """Displacements after obstacle k is struck to slide ``dist`` along unit (ux, uy) on the sand.

    Sliding against Coulomb friction, a body's slide length goes with its speed squared. If k
    reaches another obstacle on the way, the impact along the contact normal exchanges momentum
    with ``restitution`` e: v_k' = v (m_k - e m_j) / (m_k + m_j), v_j' = v m_k (1 + e) / (m_k + m_j).
    One impact per strike (the struck body's partner may not strike a third)."""
    disp = np.zeros((len(obstacles), 2))
    disp[k] = (ux * dist, uy * dist)
    A = obstacles[k]
    best = None
    for j, B in enumerate(obstacles):
        if j == k:
            continue
        nx, ny, gap = _contact(A, B)
        along = ux * nx + uy * ny
        if along <= 1e-9 or max(gap, 0.0) >= dist * along:
            continue
        reach = max(gap, 0.0) / along  # slide length to contact
        if best is None or reach < best[0]:
            best = (reach, j, nx, ny, along)
    if best is None:
        return disp
    reach, j, nx, ny, along = best
    ma, mb = A.mass_g, obstacles[j].mass_g
    speed = math.sqrt(dist - reach)  # in units where slide length = speed^2
    vn, vt = speed * along, (ux - along * nx, uy - along * ny)  # normal speed, tangential direction
    vn_a = vn * (ma - restitution * mb) / (ma + mb)
    vn_b = vn * ma * (1 + restitution) / (ma + mb)
    ta = (speed * vt[0], speed * vt[1])
    va = (ta[0] + vn_a * nx, ta[1] + vn_a * ny)
    sa = math.hypot(*va)
    disp[k] = (ux * reach + va[0] * sa, uy * reach + va[1] * sa)  # slide length |v|^2 along v
    disp[j] = (nx * vn_b * abs(vn_b), ny * vn_b * abs(vn_b))
    return disp


def resolve_contacts(obstacles: list[Obstacle], iterations: int = 4) -> int:
    """Remove residual overlaps by moving both bodies apart in inverse proportion to their mass,
    so obstacles touch without interpenetrating. Returns the number of overlaps resolved."""
    contacts = 0
    for _ in range(iterations):
        any_c = False
        for a in range(len(obstacles)):
            for b in range(a + 1, len(obstacles)):
                A, B = obstacles[a], obstacles[b]
                nx, ny, gap = _contact(A, B)
                if gap >= -1e-6:
                    continue
                any_c = True
                contacts += 1
                ma, mb = A.mass_g, B.mass_g
                fa, fb = mb / (ma + mb), ma / (ma + mb)
                A.x += nx * gap * fa
                A.y += ny * gap * fa
                B.x -= nx * gap * fb
                B.y -= ny * gap * fb
        if not any_c:
            break
    return contacts
