"""Height-field granular flow on a tilted tank, with stick-slip hysteresis.

The sand surface is a height map ``h[iy, ix]`` (mm along the tank normal, groomed surface = 0) on a
square grid of spacing ``dx`` (mm); ``iy`` runs up-slope. Gravity elevation of a cell is
``E = y sin(phi) + h cos(phi)``. Sand moves from a cell to one of its 8 neighbours when the local
slope ``dE / horizontal distance`` exceeds a threshold (Kim et al. 2019 relaxation rule):

- a static cell starts to flow above ``tan(theta_start)``, the angle of maximum stability;
- a flowing cell, or a static cell touched by flowing sand, keeps flowing down to
  ``tan(theta_stop)``, the angle of repose (Daerr & Douady 1999 hysteresis);
- with Pouliquen's h_stop law enabled, the stopping angle of agitated sand depends on the thickness
  ``h_m`` of the moving layer in the cell (the sand that arrived, or was mobilised, since the bed
  was last at rest, ``|h - h_rest|``): ``tan theta_stop(h_m) = tan theta_1 + (tan theta_2 - tan theta_1) / (1 + h_m / L)``
  (Pouliquen 1999; Forterre & Pouliquen 2003), theta_1 the angle of repose of thick layers, capped
  at the angle of maximum stability. A thick deposit runs out onto slopes just above theta_1 and
  thins until it stops, leaving a layer of about h_stop; an undisturbed cell next to flowing sand
  stops at the thin-layer limit, so a scarp retrogresses only where the failure below it is deep.

A groomed slope below ``theta_start`` therefore stays put, while a pit triggers an avalanche that
retrogresses up-slope until slopes fall below the angle of repose, and deposits down-slope.
Transfers conserve volume exactly; the tank walls are closed.

Obstacles are solid (:class:`RockMap`): sand flowing towards a rock sees the rock's top, not the
sand beneath it, so it banks up against the rock and flows around it unless it overtops it, and a
rock shields the sand behind it. Sand leaving a rock's footprint carries the rock: each transfer of
height ``q`` moves the surface layer of thickness ``flow_depth`` by ``q * dx / flow_depth`` along
the transfer, and a rock moves with the mean surface displacement of its footprint. Sand that
arrives at a rock (flows into the ring of cells around its footprint, towards it) is stopped there
and gives its momentum to the rock's cross-section the same way.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

_OFFS = np.array(
    [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)], dtype=np.int64
)  # (diy, dix)


@nb.njit(cache=True, nogil=True)
def _relax(
    h, flowing, owner, top, ring, centre, n_owner_cells, width_cells, disp, base, gave, tan_start, tan_stop,
    sin_phi, cos_phi, dx, flow_depth, relax, max_iters, tol, h_rest, tan_thin, stop_len, stop_on_excess=False,
):
    """Iterate the flow rule in place. Returns (iterations, volume moved in mm^3).

    ``owner``/``top``/``ring``/``centre``: the :class:`RockMap` arrays; ``disp`` (K, 2) accumulates
    each rock's tracer displacement (mm), ``base`` (K, 2) the part of it from sand leaving the rock's
    footprint (the grains under it), and ``gave`` marks the cells that gave sand away.

    Only cells that may change are visited: a cell is revisited when it, or a neighbour, changed
    height or flow state in the previous iteration (all others are at rest by construction).

    A cell stays flowing while its outflow in this iteration exceeds ``tol``, or, with
    ``stop_on_excess``, while the excess height it would give in one full relaxation (``relax`` = 1)
    does: then ``relax`` is only the pseudo-time step, and where flows stop does not depend on it.

    ``stop_len`` > 0 enables the h_stop law (see the module docstring) with ``tan_stop`` the
    thick-layer angle, ``tan_thin`` the thin-layer angle and ``h_rest`` the surface when the bed was
    last at rest; ``stop_len`` <= 0 gives the thickness-independent rule.
    """
    ny, nx = h.shape
    # per-direction constants: horizontal distance, unit-vector norm, gravity part of dE
    Hk = np.empty(8)
    Nk = np.empty(8)
    Gk = np.empty(8)
    iHk = np.empty(8)
    ex_k = np.empty(8)  # this cell's excess slope towards each neighbour (<= 0: no flow)
    for k in range(8):
        di = _OFFS[k, 0]
        dj = _OFFS[k, 1]
        Hk[k] = dx * math.sqrt(dj * dj + (di * cos_phi) ** 2)
        Nk[k] = math.sqrt(di * di + dj * dj)
        Gk[k] = -di * dx * sin_phi
        iHk[k] = 1.0 / Hk[k]
    dh = np.zeros_like(h)
    nxt = np.zeros((ny, nx), dtype=np.uint8)
    active = np.zeros((ny, nx), dtype=np.uint8)
    touched = np.zeros((ny, nx), dtype=np.uint8)
    agitated = np.zeros((ny, nx), dtype=np.uint8)  # flowing, or next to a flowing cell
    moved_total = 0.0
    i_lo, i_hi, j_lo, j_hi = ny, -1, nx, -1
    for i in range(ny):
        for j in range(nx):
            if flowing[i, j]:
                for k in range(8):
                    ii = i + _OFFS[k, 0]
                    jj = j + _OFFS[k, 1]
                    if 0 <= ii < ny and 0 <= jj < nx:
                        active[ii, jj] = 1
                        agitated[ii, jj] = 1
                active[i, j] = 1
                agitated[i, j] = 1
                i_lo = min(i_lo, i - 1)
                i_hi = max(i_hi, i + 1)
                j_lo = min(j_lo, j - 1)
                j_hi = max(j_hi, j + 1)
    it = 0
    for it in range(max_iters):
        if i_hi < i_lo:
            break
        i_lo = max(i_lo, 0)
        j_lo = max(j_lo, 0)
        i_hi = min(i_hi, ny - 1)
        j_hi = min(j_hi, nx - 1)
        any_move = False
        for i in range(i_lo, i_hi + 1):
            for j in range(j_lo, j_hi + 1):
                if not active[i, j]:
                    continue
                hc = h[i, j]
                if not agitated[i, j]:  # neither it nor a neighbour flowed last iteration
                    b = tan_start
                elif stop_len > 0.0:
                    # moving layer: the sand that arrived (deposit) or was mobilised (erosion)
                    # since the bed was last at rest
                    hm = abs(hc - h_rest[i, j])
                    b = min(tan_start, tan_stop + (tan_thin - tan_stop) / (1.0 + hm / stop_len))
                else:
                    b = tan_stop
                oc = owner[i, j]
                # no overshoot: a cell gives away at most its excess over its steepest downhill
                # neighbour, so it never ends lower than the sand it flowed to
                ex_sum = 0.0
                ex_max = 0.0
                for k in range(8):
                    ii = i + _OFFS[k, 0]
                    jj = j + _OFFS[k, 1]
                    if ii < 0 or ii >= ny or jj < 0 or jj >= nx:
                        ex_k[k] = 0.0
                        continue
                    hn = h[ii, jj]
                    on = owner[ii, jj]
                    if on >= 0 and on != oc and top[ii, jj] > hn:  # another rock: a wall
                        hn = top[ii, jj]
                    ex = (Gk[k] + (hc - hn) * cos_phi) * iHk[k] - b
                    ex_k[k] = ex
                    if ex > 0.0:
                        ex *= Hk[k]
                        ex_sum += ex
                        ex_max = max(ex_max, ex)
                if ex_sum == 0.0:
                    continue
                rel = relax if relax * ex_sum <= ex_max else ex_max / ex_sum
                rel_h = rel / (2.0 * cos_phi)
                out = 0.0
                for k in range(8):
                    if ex_k[k] <= 0.0:
                        continue
                    di = _OFFS[k, 0]
                    dj = _OFFS[k, 1]
                    ii = i + di
                    jj = j + dj
                    q = rel_h * ex_k[k] * Hk[k]
                    norm = Nk[k]
                    rk = owner[ii, jj]  # overtopping a rock
                    if rk < 0:
                        rk = ring[ii, jj]  # arriving next to a rock
                    if rk >= 0 and rk != oc and (centre[rk, 0] - (jj + 0.5) * dx) * dj + (centre[rk, 1] - (ii + 0.5) * dx) * di > 0.0:
                        # sand stopped by the rock: its momentum goes to the rock's cross-section
                        step = q * dx / flow_depth / width_cells[rk]
                        disp[rk, 0] += step * dj / norm
                        disp[rk, 1] += step * di / norm
                    dh[i, j] -= q
                    dh[ii, jj] += q
                    touched[ii, jj] = 1
                    out += q
                    if oc >= 0:
                        step = q * dx / flow_depth / n_owner_cells[oc]
                        disp[oc, 0] += step * dj / norm
                        disp[oc, 1] += step * di / norm
                        base[oc, 0] += step * dj / norm
                        base[oc, 1] += step * di / norm
                if out > 0.0:
                    touched[i, j] = 1
                if (ex_sum / (2.0 * cos_phi) if stop_on_excess else out) > tol:
                    gave[i, j] = 1
                    nxt[i, j] = 1
                    any_move = True
                    moved_total += out
        # apply, and find the cells to visit next: changed cells, changed flow states, neighbours
        a_lo, a_hi = max(i_lo - 1, 0), min(i_hi + 1, ny - 1)
        b_lo, b_hi = max(j_lo - 1, 0), min(j_hi + 1, nx - 1)
        n_lo, n_hi, m_lo, m_hi = ny, -1, nx, -1
        for i in range(a_lo, a_hi + 1):
            for j in range(b_lo, b_hi + 1):
                active[i, j] = 0
                agitated[i, j] = 0
        for i in range(a_lo, a_hi + 1):
            for j in range(b_lo, b_hi + 1):
                changed = touched[i, j] or (flowing[i, j] != nxt[i, j])
                if touched[i, j]:
                    h[i, j] += dh[i, j]
                    dh[i, j] = 0.0
                    touched[i, j] = 0
                flowing[i, j] = nxt[i, j]
                nxt[i, j] = 0
                if changed or flowing[i, j]:
                    # a cell's outflow depends on its own and its neighbours' heights and flow states
                    fl = flowing[i, j]
                    for di in range(-1, 2):
                        for dj in range(-1, 2):
                            ii = i + di
                            jj = j + dj
                            if 0 <= ii < ny and 0 <= jj < nx:
                                active[ii, jj] = 1
                                if fl:
                                    agitated[ii, jj] = 1
                    n_lo = min(n_lo, i - 1)
                    n_hi = max(n_hi, i + 1)
                    m_lo = min(m_lo, j - 1)
                    m_hi = max(m_hi, j + 1)
        i_lo, i_hi, j_lo, j_hi = n_lo, n_hi, m_lo, m_hi
        if not any_move:
            break
    return it + 1, moved_total * dx * dx


@nb.njit(cache=True, nogil=True)
def _steepness_seed(h, tan_start, sin_phi, cos_phi, dx, seed):
    ny, nx = h.shape
    for k in range(8):
        di = _OFFS[k, 0]
        dj = _OFFS[k, 1]
        H = dx * math.sqrt(dj * dj + (di * cos_phi) ** 2)
        for i in range(max(-di, 0), ny - max(di, 0)):
            for j in range(max(-dj, 0), nx - max(dj, 0)):
                E = (i * dx) * sin_phi + h[i, j] * cos_phi
                En = ((i + di) * dx) * sin_phi + h[i + di, j + dj] * cos_phi
                if (E - En) / H > tan_start:
                    seed[i, j] = 1


def steepness_seed(h: np.ndarray, tan_start: float, sin_phi: float, cos_phi: float, dx: float) -> np.ndarray:
    """Mark cells whose steepest downhill slope exceeds the angle of maximum stability."""
    seed = np.zeros(h.shape, dtype=np.uint8)
    _steepness_seed(h, tan_start, sin_phi, cos_phi, dx, seed)
    return seed


@nb.njit(cache=True, nogil=True)
def fit_plane(h, x, y, r, dx):
    """Least-squares plane z = gx X + gy Y + c through the cells within ``r`` of (x, y) (mm).
    Returns (gx, gy, cells used); (0, 0, n) when fewer than 6 cells."""
    ny, nx = h.shape
    j0, j1 = max(int((x - r) / dx), 0), min(int((x + r) / dx) + 1, nx)
    i0, i1 = max(int((y - r) / dx), 0), min(int((y + r) / dx) + 1, ny)
    n = 0
    sx = sy = sxx = sxy = syy = sz = sxz = syz = 0.0
    for i in range(i0, i1):
        Y = (i + 0.5) * dx - y
        for j in range(j0, j1):
            X = (j + 0.5) * dx - x
            if X * X + Y * Y > r * r:
                continue
            z = h[i, j]
            n += 1
            sx += X
            sy += Y
            sxx += X * X
            sxy += X * Y
            syy += Y * Y
            sz += z
            sxz += X * z
            syz += Y * z
    if n < 6:
        return 0.0, 0.0, n
    A = np.array([[sxx, sxy, sx], [sxy, syy, sy], [sx, sy, float(n)]])
    b = np.array([sxz, syz, sz])
    g = np.linalg.solve(A, b)
    return g[0], g[1], n


@dataclass
class RockMap:
    """Rocks as the flow rule sees them, on the sand grid.

    owner: (ny, nx) int16, k under rock k, else -1; top: (ny, nx) mm, rock k's upper surface over
    its footprint; ring: (ny, nx) int16, k in the one-cell ring around rock k's footprint, else -1;
    centre: (K, 2) mm, rock centres; cells: (K,) footprint cell counts.
    """

    owner: np.ndarray
    top: np.ndarray
    ring: np.ndarray
    centre: np.ndarray
    cells: np.ndarray

    @classmethod
    def empty(cls, shape: tuple[int, int]) -> "RockMap":
        none = np.full(shape, -1, dtype=np.int16)
        return cls(none, np.zeros(shape), none.copy(), np.zeros((1, 2)), np.ones(1))


def check_angles(slope_deg: float, angle_of_repose_deg: float, angle_max_stability_deg: float) -> None:
    """The tank's slope and the material's angles, as every sand bed needs them."""
    if not 0 <= slope_deg < angle_max_stability_deg:
        raise ValueError(
            f"sand bed: slope {slope_deg} deg must be in [0, sim.sand.angle_max_stability_deg = "
            f"{angle_max_stability_deg})"
        )
    if angle_of_repose_deg > angle_max_stability_deg:
        raise ValueError("sim.sand: angle_of_repose_deg must not exceed angle_max_stability_deg")


@dataclass
class FlowAtRocks:
    """What the flowing surface layer did at each rock during one :meth:`SandBed.relax` call."""

    displacement: np.ndarray  # (K, 2) mm: tracer displacement, grains leaving the footprint and arriving at it
    base: np.ndarray  # (K, 2) mm: the part from grains leaving the footprint (mean over the footprint)
    cover: np.ndarray  # (K,) share of the footprint's cells that gave sand away


class SandBed:
    """The sand surface of the tank and its flow rule (``sim.sand.flow_model: relaxation``)."""

    def __init__(
        self,
        size_mm: tuple[float, float],
        dx_mm: float,
        slope_deg: float,
        angle_of_repose_deg: float,
        angle_max_stability_deg: float,
        flow_depth_mm: float,
        relax: float = 0.125,
        tol_mm: float = 1e-3,
        max_iters: int = 4000,
        thin_stop_angle_deg: float = 90.0,
        h_stop_length_mm: float = 0.0,
        stop_rule: str = "outflow",
    ):
        check_angles(slope_deg, angle_of_repose_deg, angle_max_stability_deg)
        self.dx = float(dx_mm)
        self.nx = int(round(size_mm[0] / dx_mm))
        self.ny = int(round(size_mm[1] / dx_mm))
        self.slope_deg = float(slope_deg)
        phi = math.radians(slope_deg)
        self.sin_phi, self.cos_phi = math.sin(phi), math.cos(phi)
        self.tan_stop = math.tan(math.radians(angle_of_repose_deg))
        self.tan_start = math.tan(math.radians(angle_max_stability_deg))
        # h_stop law: h_stop_length_mm <= 0 disables it (every moving layer stops at the angle of
        # repose); otherwise angle_of_repose_deg is its thick-layer angle theta_1
        if h_stop_length_mm > 0 and thin_stop_angle_deg < angle_of_repose_deg:
            raise ValueError("sim.sand: thin_flow_stop_angle_deg must not be below angle_of_repose_deg")
        self.tan_thin = math.tan(math.radians(min(thin_stop_angle_deg, 89.0)))
        self.h_stop_length = float(max(h_stop_length_mm, 0.0))
        self.flow_depth = float(flow_depth_mm)
        self.relax_factor = float(relax)
        self.tol = float(tol_mm)
        if stop_rule not in ("outflow", "excess"):
            raise ValueError(f"sim.sand.stop_rule: outflow or excess, got {stop_rule!r}")
        self.stop_on_excess = stop_rule == "excess"
        self.max_iters = int(max_iters)
        self.h = np.zeros((self.ny, self.nx), dtype=np.float64)
        self.flowing = np.zeros((self.ny, self.nx), dtype=np.uint8)
        self.h_rest = np.zeros((self.ny, self.nx), dtype=np.float64)  # surface when last at rest
        self.lost_mm3 = 0.0  # sand thrown out of the tank
        self.flow_iterations = 0  # flow-rule iterations run on this bed (benchmarks: cost per action)

    @property
    def volume_mm3(self) -> float:
        return float(self.h.sum() * self.dx * self.dx)

    def seed_unstable(self) -> None:
        """Mark cells steeper than the angle of maximum stability as flowing."""
        self.flowing |= steepness_seed(self.h, self.tan_start, self.sin_phi, self.cos_phi, self.dx)

    def relax(self, rocks: "RockMap | None" = None, max_iters: int | None = None) -> tuple[int, float, "FlowAtRocks"]:
        """Run the flow rule. Returns (iterations, moved volume mm^3, what the flow did at each rock)."""
        if rocks is None:
            rocks = RockMap.empty(self.h.shape)
        cells = np.maximum(rocks.cells, 1.0)
        disp = np.zeros((len(cells), 2), dtype=np.float64)
        base = np.zeros((len(cells), 2), dtype=np.float64)
        gave = np.zeros(self.h.shape, dtype=np.uint8)
        iters, moved = _relax(
            self.h, self.flowing, rocks.owner, rocks.top, rocks.ring, rocks.centre, cells,
            np.maximum(2.0 * np.sqrt(cells / math.pi), 1.0), disp, base, gave, self.tan_start, self.tan_stop,
            self.sin_phi, self.cos_phi, self.dx, self.flow_depth, self.relax_factor,
            max_iters or self.max_iters, self.tol, self.h_rest, self.tan_thin, self.h_stop_length,
            self.stop_on_excess,
        )
        self.flow_iterations += iters
        if not self.flowing.any():
            self.mark_rest()
        mine = rocks.owner[gave.astype(bool)]
        cover = np.bincount(mine[mine >= 0], minlength=len(cells))[: len(cells)] / cells
        return iters, moved, FlowAtRocks(disp, base, np.minimum(cover, 1.0))

    def mark_rest(self) -> None:
        """The bed is at rest: sand added from here on (thrown, dumped) is a moving layer."""
        self.h_rest[:] = self.h

    def settle(self, max_iters: int | None = None) -> tuple[int, float]:
        """Relax bare sand (no obstacles) to rest."""
        self.seed_unstable()
        iters, moved, _ = self.relax(max_iters=max_iters)
        return iters, moved

    def is_flowing(self) -> bool:
        return bool(self.flowing.any())

    def flowing_near(self, rows: slice, cols: slice) -> bool:
        return bool(self.flowing[rows, cols].any())

    def remove(self, rows: slice, cols: slice, depth_mm: np.ndarray) -> None:
        """Sand cut from the surface."""
        self.h[rows, cols] -= depth_mm

    def add_rolling(self, rows: slice, cols: slice, depth_mm: np.ndarray) -> None:
        """Loose sand landing on the surface (thrown by a leg): a moving layer, the bed's rest
        surface unchanged."""
        self.h[rows, cols] += depth_mm

    def at_rest(self) -> None:
        """The surface as it is now is at rest (a newly groomed bed)."""
        self.mark_rest()
        self.flowing[:] = 0
