"""Two-layer granular surface flow on a tilted tank: a rolling layer over a static bed
(``sim.sand.flow_model: two_layer``; the default is the single-layer relaxation of :mod:`.sand`).

The sand surface is a height map ``h[iy, ix]`` (mm along the tank normal, groomed surface = 0) on a
square grid of spacing ``dx`` (mm); ``iy`` runs up-slope. ``r[iy, ix]`` is the thickness of the
rolling (flowing) layer on top of the static bed ``b = h - r``. Gravity elevation of a point is
``E = y sin(phi) + z cos(phi)``. The model is BCRE's (Bouchaud, Cates, Ravi Prakash & Edwards 1994)
in two dimensions (Hadeler & Kuttler 1999), with Pouliquen's thickness-dependent stopping angle
(Pouliquen 1999; Forterre & Pouliquen 2003) as the exchange threshold:

    d b / dt = -Gamma
    d r / dt = -div(q) + Gamma,       q = -c r grad E  (rolling grains drift down the free surface)
    Gamma    = k r (tan theta_b - tan theta_stop(r))   where r > 0   (erosion > 0, capture < 0)
             + k_s (tan theta_b - tan theta_max)_+ dx  (spontaneous failure of a static bed)
    tan theta_stop(r) = min(tan theta_max, tan theta_1 + (tan theta_2 - tan theta_1) / (1 + r / L))

``theta_b`` is the static bed's local slope against the horizontal, ``theta_max`` the angle of
maximum stability. Rolling grains erode a bed steeper than their stopping angle and are captured by
a shallower one; a thick rolling layer stops at ``theta_1``, a thin one at steeper slopes. A static
bed fails by itself only above ``theta_max``, so a bed between the two angles is bistable (Daerr &
Douady 1999): it rests until rolling grains arrive, then feeds them. Erosion lowers the bed, which
steepens the slope above it until that fails too: the failure retrogresses up-slope.

Numerical scheme (explicit, one flow step per iteration; see docs/simulator.md):

- bed slope: 3x3 Sobel gradient of the bed, the tank's tilt added exactly, one-sided at the walls;
- transport: donor-cell fluxes to the 8 neighbours, ``F = r c w_k max(E_i - E_k, 0) dx / d_k^2``
  with weights w = 1 (edge) and 1/2 (diagonal), which make both the drift and the spreading of a
  lump isotropic to second order (the 9-point Laplacian's 4:1 ratio); a cell never sends more than
  it holds, so thicknesses stay non-negative and volume is conserved to rounding;
- exchange: erosion per step at most the height that would bring the bed to its threshold over half
  a cell; capture at most the rolling layer;
- only cells that hold rolling grains or whose neighbourhood changed are visited.

Obstacles are solid (:class:`RockMap`): rolling grains flowing towards a rock see its top, not the
sand beneath, so they bank up against it and flow around it unless they overtop it, and a rock
shields the sand behind it. Sand beneath a rock can still fail and roll out from under it. Per
rock, the kernel accumulates the rolling layer's displacement, its thickness and coverage over the
footprint and the one-cell ring around it, for the force balance in :mod:`.world`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from .sand import _OFFS, RockMap, check_angles
ROLLING_MIN_MM = 1e-3  # a rolling layer thinner than this is captured (ends a flow)


@nb.njit(cache=True, nogil=True, inline="always")
def _steepest(h, r, owner, top, i, j, ny, nx, dx, sin_phi, cos_phi):
    """tan of the static bed's (h - r) steepest descent from cell (i, j) to a neighbour: the drop in
    elevation E over the horizontal run of the link (x is horizontal; a step along y runs cos(phi)
    horizontally). Another rock's footprint counts at the rock's top: a wall, not a drop."""
    ec = (i + 0.5) * dx * sin_phi + (h[i, j] - r[i, j]) * cos_phi
    oc = owner[i, j]
    best = 0.0
    for k in range(8):
        di = _OFFS[k, 0]
        dj = _OFFS[k, 1]
        ii = i + di
        jj = j + dj
        if ii < 0 or ii >= ny or jj < 0 or jj >= nx:
            continue
        zn = h[ii, jj] - r[ii, jj]
        on = owner[ii, jj]
        if on >= 0 and on != oc and top[ii, jj] > zn:
            zn = top[ii, jj]
        drop = ec - ((ii + 0.5) * dx * sin_phi + zn * cos_phi)
        if drop > 0.0:
            t = drop / (dx * math.sqrt(dj * dj + (di * cos_phi) ** 2))
            if t > best:
                best = t
    return best


@nb.njit(cache=True, nogil=True)
def _flow(
    h, r, dirty, owner, top, ring, n_rocks, tan_1, tan_2, tan_max, stop_len, sin_phi, cos_phi, dx,
    speed, exchange, release, max_steps, rock_disp, rock_r, rock_cover, rock_steps,
):
    """Run up to ``max_steps`` flow steps in place. Returns (steps, rolled volume mm^3, still flowing).

    ``dirty``: cells whose neighbourhood changed since the last call (updated in place: on return it
    marks the cells to visit next time). Per rock k: ``rock_disp[k]`` accumulates the mean
    displacement of the rolling grains over its footprint and ring (mm), ``rock_r[k]`` and
    ``rock_cover[k]`` the sums over steps of the mean thickness where grains roll (mm) and the share
    of cells rolling,
    ``rock_steps[k]`` the steps in which grains rolled there.
    """
    ny, nx = h.shape
    wk = np.empty(8)
    dk = np.empty(8)
    ek = np.empty((8, 2))
    for k in range(8):
        di = _OFFS[k, 0]
        dj = _OFFS[k, 1]
        diag = di != 0 and dj != 0
        wk[k] = 0.5 if diag else 1.0
        dk[k] = dx * (math.sqrt(2.0) if diag else 1.0)
        ek[k, 0] = dj * dx / dk[k]
        ek[k, 1] = di * dx / dk[k]
    dh = np.zeros((ny, nx))
    dr = np.zeros((ny, nx))
    fk = np.empty(8)
    visit = dirty.copy()
    for i in range(ny):
        for j in range(nx):
            if r[i, j] > 0.0:
                visit[i, j] = 1
    changed = np.zeros((ny, nx), dtype=np.uint8)
    K = n_rocks
    s_mom = np.zeros((K, 2))
    s_r = np.zeros(K)
    s_cov = np.zeros(K)
    s_n = np.zeros(K)
    rolled = 0.0
    step = 0
    flowing = False
    # bounding box of the cells to visit
    i_lo, i_hi, j_lo, j_hi = ny, -1, nx, -1
    for i in range(ny):
        for j in range(nx):
            if visit[i, j]:
                i_lo = min(i_lo, i)
                i_hi = max(i_hi, i)
                j_lo = min(j_lo, j)
                j_hi = max(j_hi, j)
    # cell counts of each rock's footprint + ring, for means
    if K > 0:
        for i in range(ny):
            for j in range(nx):
                o = owner[i, j]
                if o < 0:
                    o = ring[i, j]
                if o >= 0:
                    s_n[o] += 1.0
    while step < max_steps and i_hi >= i_lo:
        step += 1
        for k in range(K):
            s_mom[k, 0] = 0.0
            s_mom[k, 1] = 0.0
            s_r[k] = 0.0
            s_cov[k] = 0.0
        active = False
        for i in range(i_lo, i_hi + 1):
            y_e = (i + 0.5) * dx * sin_phi
            for j in range(j_lo, j_hi + 1):
                if not visit[i, j]:
                    continue
                rc = r[i, j]
                tb = _steepest(h, r, owner, top, i, j, ny, nx, dx, sin_phi, cos_phi)
                # exchange with the bed: capture ~ r (BCRE); erosion saturates once the layer is
                # thicker than the h_stop length (thick flows, Boutreux, Raphael & de Gennes 1998)
                ex = 0.0
                if rc > 0.0:
                    ts = min(tan_max, tan_1 + (tan_2 - tan_1) / (1.0 + rc / stop_len))
                    if tb < ts:
                        ex = -min(exchange * rc * (ts - tb), rc)
                    else:
                        ex = min(exchange * min(rc, stop_len) * (tb - ts), 0.5 * (tb - ts) * dx)
                elif tb > tan_max:  # a static surface steeper than it can stand fails by itself
                    ex = max(min(release, 0.5) * (tb - tan_max) * dx, 4.0 * ROLLING_MIN_MM)
                if ex != 0.0:
                    dr[i, j] += ex  # the surface h is unchanged by an exchange
                    changed[i, j] = 1
                    active = True
                rl = rc + ex
                if rl <= 0.0:
                    continue
                active = True
                # transport of the rolling layer to the neighbours (donor cell)
                oc = owner[i, j]
                hc = h[i, j]
                ec = y_e + hc * cos_phi
                tot = 0.0
                for k in range(8):
                    ii = i + _OFFS[k, 0]
                    jj = j + _OFFS[k, 1]
                    fk[k] = 0.0
                    if ii < 0 or ii >= ny or jj < 0 or jj >= nx:
                        continue
                    hn = h[ii, jj]
                    on = owner[ii, jj]
                    en = (ii + 0.5) * dx * sin_phi + hn * cos_phi
                    if ec <= en:
                        continue
                    f = speed * wk[k] * (ec - en) * dx / (dk[k] * dk[k])
                    if on >= 0 and on != oc and top[ii, jj] > hc:  # another rock's face: banked
                        s_mom[on, 0] += rl * f * dk[k] * ek[k, 0]
                        s_mom[on, 1] += rl * f * dk[k] * ek[k, 1]
                        continue
                    fk[k] = f
                    tot += f
                scale = 1.0 if tot <= 1.0 else 1.0 / tot
                out = 0.0
                mx = 0.0
                my = 0.0
                for k in range(8):
                    if fk[k] == 0.0:
                        continue
                    q = rl * fk[k] * scale
                    ii = i + _OFFS[k, 0]
                    jj = j + _OFFS[k, 1]
                    dh[ii, jj] += q
                    dr[ii, jj] += q
                    changed[ii, jj] = 1
                    out += q
                    mx += q * dk[k] * ek[k, 0]
                    my += q * dk[k] * ek[k, 1]
                if out > 0.0:
                    dh[i, j] -= out
                    dr[i, j] -= out
                    changed[i, j] = 1
                    rolled += out
                if K > 0:
                    o = oc if oc >= 0 else ring[i, j]
                    if o >= 0:
                        s_mom[o, 0] += mx
                        s_mom[o, 1] += my
                        s_r[o] += rl
                        s_cov[o] += 1.0
        for k in range(K):
            if s_r[k] > 0.0:
                rock_disp[k, 0] += s_mom[k, 0] / (s_r[k] / max(s_cov[k], 1.0) * max(s_n[k], 1.0))
                rock_disp[k, 1] += s_mom[k, 1] / (s_r[k] / max(s_cov[k], 1.0) * max(s_n[k], 1.0))
                rock_r[k] += s_r[k] / max(s_cov[k], 1.0)
                rock_cover[k] += s_cov[k] / max(s_n[k], 1.0)
                rock_steps[k] += 1.0
        # apply; the next visit: rolling cells and the neighbourhoods of changed cells
        a_lo, a_hi = max(i_lo - 1, 0), min(i_hi + 1, ny - 1)
        b_lo, b_hi = max(j_lo - 1, 0), min(j_hi + 1, nx - 1)
        for i in range(a_lo, a_hi + 1):
            for j in range(b_lo, b_hi + 1):
                visit[i, j] = 0
        n_lo, n_hi, m_lo, m_hi = ny, -1, nx, -1
        for i in range(a_lo, a_hi + 1):
            for j in range(b_lo, b_hi + 1):
                if changed[i, j]:
                    h[i, j] += dh[i, j]
                    rn = r[i, j] + dr[i, j]
                    dh[i, j] = 0.0
                    dr[i, j] = 0.0
                    r[i, j] = rn if rn > ROLLING_MIN_MM else 0.0
                if changed[i, j] or r[i, j] > 0.0:
                    for di in range(-1, 2):
                        for dj in range(-1, 2):
                            ii = i + di
                            jj = j + dj
                            if 0 <= ii < ny and 0 <= jj < nx:
                                visit[ii, jj] = 1
                    n_lo = min(n_lo, i - 1)
                    n_hi = max(n_hi, i + 1)
                    m_lo = min(m_lo, j - 1)
                    m_hi = max(m_hi, j + 1)
                changed[i, j] = 0
        i_lo, i_hi = max(n_lo, 0), min(n_hi, ny - 1)
        j_lo, j_hi = max(m_lo, 0), min(m_hi, nx - 1)
        if not active:
            break
    # what is left to visit next time
    flowing = False
    for i in range(ny):
        for j in range(nx):
            dirty[i, j] = visit[i, j]
            if visit[i, j]:
                flowing = True
    return step, rolled * dx * dx, flowing


@nb.njit(cache=True, nogil=True)
def _unstable(h, r, tan_max, sin_phi, cos_phi, dx, seed):
    ny, nx = h.shape
    owner = np.full((ny, nx), -1, dtype=np.int16)
    top = np.zeros((ny, nx))
    for i in range(ny):
        for j in range(nx):
            if _steepest(h, r, owner, top, i, j, ny, nx, dx, sin_phi, cos_phi) > tan_max:
                for di in range(-1, 2):
                    for dj in range(-1, 2):
                        ii = i + di
                        jj = j + dj
                        if 0 <= ii < ny and 0 <= jj < nx:
                            seed[ii, jj] = 1


@dataclass
class RollingAtRocks:
    """What the rolling layer did at each rock during one :meth:`SandBed.relax` call."""

    displacement: np.ndarray  # (K, 2) mm: the rolling grains' mean displacement over footprint + ring
    thickness: np.ndarray  # (K,) mm: mean thickness where grains roll there, over the steps they rolled
    cover: np.ndarray  # (K,) share of footprint + ring cells rolling, over the same steps


class TwoLayerBed:
    """The sand surface of the tank: a static bed and the rolling layer on it (the interface of
    :class:`.sand.SandBed`)."""

    def __init__(
        self,
        size_mm: tuple[float, float],
        dx_mm: float,
        slope_deg: float,
        angle_of_repose_deg: float,
        angle_max_stability_deg: float,
        thin_stop_angle_deg: float,
        h_stop_length_mm: float,
        rolling_speed: float = 1.0,
        exchange_rate: float = 1.0,
        release_rate: float = 0.5,
        max_steps: int = 4000,
    ):
        check_angles(slope_deg, angle_of_repose_deg, angle_max_stability_deg)
        if thin_stop_angle_deg < angle_of_repose_deg:
            raise ValueError("sim.sand: thin_flow_stop_angle_deg must not be below angle_of_repose_deg")
        if h_stop_length_mm <= 0:
            raise ValueError("sim.sand: h_stop_length_mm must be positive")
        self.dx = float(dx_mm)
        self.nx = int(round(size_mm[0] / dx_mm))
        self.ny = int(round(size_mm[1] / dx_mm))
        self.slope_deg = float(slope_deg)
        phi = math.radians(slope_deg)
        self.sin_phi, self.cos_phi = math.sin(phi), math.cos(phi)
        self.tan_1 = math.tan(math.radians(angle_of_repose_deg))
        self.tan_2 = math.tan(math.radians(min(thin_stop_angle_deg, 89.0)))
        self.tan_max = math.tan(math.radians(angle_max_stability_deg))
        self.stop_len = float(h_stop_length_mm)
        self.speed = float(rolling_speed)
        self.exchange = float(exchange_rate)
        self.release = float(release_rate)
        self.max_steps = int(max_steps)
        self.h = np.zeros((self.ny, self.nx), dtype=np.float64)  # surface: bed + rolling layer
        self.r = np.zeros((self.ny, self.nx), dtype=np.float64)  # rolling layer thickness
        self.dirty = np.zeros((self.ny, self.nx), dtype=np.uint8)  # cells to visit in the next step
        self.lost_mm3 = 0.0  # sand thrown out of the tank
        self.flow_iterations = 0  # flow steps run on this bed (benchmarks: cost per action)

    @property
    def volume_mm3(self) -> float:
        """Sand volume, the rolling layer included."""
        return float(self.h.sum() * self.dx * self.dx)

    def tan_stop(self, rolling_mm: float) -> float:
        """Stopping slope (tan) of a rolling layer of this thickness (Pouliquen's law, capped)."""
        return min(self.tan_max, self.tan_1 + (self.tan_2 - self.tan_1) / (1.0 + rolling_mm / self.stop_len))

    def seed_unstable(self) -> None:
        """Mark for a visit the cells around any static bed steeper than the angle of maximum stability."""
        _unstable(self.h, self.r, self.tan_max, self.sin_phi, self.cos_phi, self.dx, self.dirty)

    def mark_changed(self, rows: slice, cols: slice) -> None:
        """Cells changed from outside (cut, thrown, placed): visit them and their neighbours."""
        i0 = max((rows.start or 0) - 1, 0)
        j0 = max((cols.start or 0) - 1, 0)
        i1 = min((self.ny if rows.stop is None else rows.stop) + 1, self.ny)
        j1 = min((self.nx if cols.stop is None else cols.stop) + 1, self.nx)
        self.dirty[i0:i1, j0:j1] = 1

    def add_rolling(self, rows: slice, cols: slice, depth_mm: np.ndarray) -> None:
        """Loose sand landing on the surface (thrown by a leg): it arrives as rolling grains."""
        self.h[rows, cols] += depth_mm
        self.r[rows, cols] += depth_mm
        self.mark_changed(rows, cols)

    def remove(self, rows: slice, cols: slice, depth_mm: np.ndarray) -> None:
        """Sand cut from the surface: rolling grains first, then the bed."""
        self.h[rows, cols] -= depth_mm
        self.r[rows, cols] = np.maximum(self.r[rows, cols] - depth_mm, 0.0)
        self.mark_changed(rows, cols)

    def relax(self, rocks: "RockMap | None" = None, max_iters: int | None = None) -> tuple[int, float, RollingAtRocks]:
        """Run the flow. Returns (steps, rolled volume mm^3, the rolling layer at each rock)."""
        K = 0 if rocks is None else len(rocks.centre)
        if rocks is None:
            rocks = RockMap.empty(self.h.shape)
        disp = np.zeros((K, 2))
        thick = np.zeros(K)
        cover = np.zeros(K)
        steps_at = np.zeros(K)
        steps, rolled, _ = _flow(
            self.h, self.r, self.dirty, rocks.owner, rocks.top, rocks.ring, K, self.tan_1, self.tan_2,
            self.tan_max, self.stop_len, self.sin_phi, self.cos_phi, self.dx, self.speed, self.exchange,
            self.release, max_iters or self.max_steps, disp, thick, cover, steps_at,
        )
        self.flow_iterations += steps
        n = np.maximum(steps_at, 1.0)
        return steps, rolled, RollingAtRocks(disp, thick / n, cover / n)

    def settle(self, max_iters: int | None = None) -> tuple[int, float]:
        """Run bare sand (no obstacles) to rest."""
        self.seed_unstable()
        iters, moved, _ = self.relax(max_iters=max_iters)
        return iters, moved

    def is_flowing(self) -> bool:
        return bool(self.dirty.any())

    def flowing_near(self, rows: slice, cols: slice) -> bool:
        return bool(self.dirty[rows, cols].any() or self.r[rows, cols].any())

    def at_rest(self) -> None:
        """The surface as it is now is at rest (a newly groomed bed): no rolling grains."""
        self.r[:] = 0.0
        self.dirty[:] = 0
