"""The simulated tank: sand bed, obstacles, legs, the quadruped and the gantry manipulator.

All positions are in the tank frame (mm; x lateral, y up-slope). Headings are angles from +x,
counter-clockwise (the paper's atan2 convention), so a robot facing up-slope has phi = pi/2.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..geometry import DANGER_HALF_ANGLE, body_to_tank, wrap_angle
from .config import SimConfig
from .obstacles import Obstacle, collide, impact, resolve_contacts, rock_map
from .sand import FlowAtRocks, SandBed, fit_plane
from .two_layer import RollingAtRocks, TwoLayerBed

BODY_LEG_OFFSETS = {  # body frame (x right, y forward), in units of (leg_x, leg_y)
    "LF": (-1.0, 1.0), "RF": (1.0, 1.0), "LH": (-1.0, -1.0), "RH": (1.0, -1.0),
}
SETTLE_CHUNK = 24  # flow iterations between obstacle updates
G_M_S2 = 9.81


@dataclass
class Pose:
    x: float
    y: float
    phi: float  # heading, rad from +x

    def to_world(self, bx: float, by: float) -> tuple[float, float]:
        """Body-frame (x right, y forward) -> tank frame."""
        return body_to_tank((self.x, self.y, self.phi), bx, by)

    def as_list(self) -> list[float]:
        return [self.x, self.y, self.phi]


@dataclass
class InteractionReport:
    excavated_mm3: float = 0.0
    flow_iterations: int = 0
    moved_mm3: float = 0.0
    events: list[str] = field(default_factory=list)


class SimWorld:
    def __init__(self, cfg: SimConfig, slope_deg: float, rng: np.random.Generator):
        s = cfg.sand
        self.cfg = cfg
        self.rng = rng
        if s.flow_model == "two_layer":
            self.sand: SandBed | TwoLayerBed = TwoLayerBed(
                cfg.tank_mm, s.grid_mm, slope_deg, s.angle_of_repose_deg, s.angle_max_stability_deg,
                s.thin_flow_stop_angle_deg, s.h_stop_length_mm, s.rolling_speed, s.exchange_rate,
                s.release_rate)
        else:
            self.sand = SandBed(cfg.tank_mm, s.grid_mm, slope_deg, s.angle_of_repose_deg,
                                s.angle_max_stability_deg, s.flow_depth_mm, s.relax, s.tol_mm,
                                thin_stop_angle_deg=s.thin_flow_stop_angle_deg,
                                h_stop_length_mm=s.h_stop_length_mm or 0.0, stop_rule=s.stop_rule)
        self.obstacles: list[Obstacle] = []
        # where each obstacle was when a leg first touched it (benchmarks clear it before an action,
        # to tell the avalanche's move from the leg's push)
        self.first_touch: dict[int, tuple[float, float]] = {}
        self.robot: Pose | None = None
        self.manipulator: Pose | None = None  # bar centre and heading of the leg pair
        self.flipped = False
        self.time_s = 0.0

    # --- set-up ---------------------------------------------------------------------------
    def groom(self) -> None:
        """Level the sand at the slope, with smooth random perturbations (terrain memory starts here)."""
        s = self.cfg.sand
        ny, nx = self.sand.h.shape
        coarse = max(2, int(round(self.cfg.tank_mm[0] / s.groom_wavelength_mm)))
        noise = self.rng.normal(0.0, 1.0, (coarse + 1, coarse + 1))
        import cv2

        field_ = cv2.resize(noise, (nx, ny), interpolation=cv2.INTER_CUBIC)
        field_ *= s.groom_amplitude_mm / max(field_.std(), 1e-9)
        self.sand.h[:] = field_ - field_.mean()
        self.sand.at_rest()
        self.sand.lost_mm3 = 0.0
        for _ in range(20):  # groomed = relaxed: no cell left steeper than it can rest
            self.sand.settle()
            if not self.sand.is_flowing():
                break

    def place_obstacle(self, ob: Obstacle) -> None:
        self.obstacles.append(ob)
        self._update_obstacle_bases()

    # --- sand helpers ---------------------------------------------------------------------
    def sand_height_at(self, x: float, y: float) -> float:
        dx = self.sand.dx
        j = min(max(int(x / dx), 0), self.sand.nx - 1)
        i = min(max(int(y / dx), 0), self.sand.ny - 1)
        return float(self.sand.h[i, j])

    def _local_frame(self, x0: float, y0: float, heading: float, reach: float):
        """Cells within ``reach`` of (x0, y0), with along-heading s and lateral t coordinates."""
        dx = self.sand.dx
        j0, j1 = max(int((x0 - reach) / dx), 0), min(int((x0 + reach) / dx) + 1, self.sand.nx)
        i0, i1 = max(int((y0 - reach) / dx), 0), min(int((y0 + reach) / dx) + 1, self.sand.ny)
        X, Y = np.meshgrid((np.arange(j0, j1) + 0.5) * dx, (np.arange(i0, i1) + 0.5) * dx)
        c, s_ = math.cos(heading), math.sin(heading)
        S = (X - x0) * c + (Y - y0) * s_
        T = -(X - x0) * s_ + (Y - y0) * c
        return (slice(i0, i1), slice(j0, j1)), S, T

    def carve_leg(
        self, x: float, y: float, heading: float, hub_z: float, s_range: tuple[float, float] | None = None
    ) -> float:
        """One leg-sand interaction: the C-leg sweeps backward and flings the sand behind it.

        Cuts the sand under the leg's circular arc (radius R, hub at ``hub_z``) and the furrow it
        ploughs leaving the sand, within the leg width, and throws the same volume behind. ``s_range`` limits the cut to part of
        the arc (along-heading coordinates), for sub-steps of one sweep. Returns the volume (mm^3).
        """
        L = self.cfg.leg
        dx = self.sand.dx
        sl, S, T = self._local_frame(x, y, heading, L.effective_length_mm + dx)
        h = self.sand.h[sl]
        in_strip = np.abs(T) <= L.width_mm / 2
        if s_range is not None:
            in_strip &= (S >= s_range[0]) & (S < s_range[1]) | ((S < -L.radius_mm) & (s_range[0] <= -L.radius_mm + 1e-6))
        arc = np.where(np.abs(S) < L.radius_mm, hub_z - np.sqrt(np.clip(L.radius_mm**2 - S**2, 0, None)), np.inf)
        # Leaving the sand, the leg ploughs a shallower furrow behind it: together with the arc, the
        # effective action region (12.0 cm x 1.5 cm, paper Sec. 4.1).
        plough_end = L.radius_mm - L.effective_length_mm
        furrow = (S <= -L.radius_mm + dx) & (S >= plough_end)
        arc = np.where(furrow, np.minimum(arc, hub_z - L.hub_height_mm - L.plough_depth_mm), arc)
        cut = np.where(in_strip, np.clip(h - arc, 0, None), 0.0)
        vol = float(cut.sum() * dx * dx)
        if vol <= 0:
            return 0.0
        self.sand.remove(*sl, cut)
        self._deposit(x, y, heading, plough_end - L.throw_distance_mm, vol)
        return vol

    def _deposit(self, x: float, y: float, heading: float, s_centre: float, vol: float) -> None:
        """Ballistic landing of thrown sand around ``s_centre`` behind the leg; what lands outside
        the tank is lost."""
        L = self.cfg.leg
        dx = self.sand.dx
        sig_s, sig_t = L.throw_spread_mm, L.width_mm / 2 + L.throw_spread_mm / 2
        cxm, cym = x + s_centre * math.cos(heading), y + s_centre * math.sin(heading)
        reach = 3.5 * max(sig_s, sig_t)
        j0, j1 = int(math.floor((cxm - reach) / dx)), int(math.ceil((cxm + reach) / dx))
        i0, i1 = int(math.floor((cym - reach) / dx)), int(math.ceil((cym + reach) / dx))
        X, Y = np.meshgrid((np.arange(j0, j1) + 0.5) * dx, (np.arange(i0, i1) + 0.5) * dx)
        c, s_ = math.cos(heading), math.sin(heading)
        S = (X - cxm) * c + (Y - cym) * s_
        T = -(X - cxm) * s_ + (Y - cym) * c
        w = np.exp(-0.5 * (S / sig_s) ** 2 - 0.5 * (T / sig_t) ** 2)
        w /= w.sum()
        a0, a1 = max(i0, 0), min(i1, self.sand.ny)
        b0, b1 = max(j0, 0), min(j1, self.sand.nx)
        landed = 0.0
        if a1 > a0 and b1 > b0:
            part = w[a0 - i0 : a1 - i0, b0 - j0 : b1 - j0]
            self.sand.add_rolling(slice(a0, a1), slice(b0, b1), part * (vol / (dx * dx)))
            landed = float(part.sum())
        self.sand.lost_mm3 += vol * (1.0 - landed)

    # --- obstacles ------------------------------------------------------------------------
    def _update_obstacle_bases(self) -> None:
        for ob in self.obstacles:
            ob.z_base = self.sand_height_at(ob.x, ob.y)

    def settle(self, max_chunks: int = 400) -> tuple[int, float]:
        """Let the avalanche run out; obstacles are dragged by the flowing layer against their
        Coulomb resistance (:meth:`_flow_mechanics`), slide off undermined support, and collide."""
        self.sand.seed_unstable()
        if not self.obstacles:
            it, moved, _ = self.sand.relax(max_iters=max_chunks * SETTLE_CHUNK)
            return it, moved
        total_it, total_moved = 0, 0.0
        rocks = None
        at = np.zeros((len(self.obstacles), 2))
        slid_last = [True] * len(self.obstacles)
        for _ in range(max_chunks):
            pos = np.array([(ob.x, ob.y) for ob in self.obstacles])
            if rocks is None or np.abs(pos - at).max() > 0.25 * self.sand.dx:  # footprints moved
                rocks = rock_map(self.obstacles, self.sand.h, self.sand.dx)
                at = pos
            it, moved, tracer = self.sand.relax(rocks, SETTLE_CHUNK)
            total_it += it
            total_moved += moved
            if isinstance(tracer, RollingAtRocks):
                disp, damping, slack = self._riding_mechanics(tracer)
            else:
                disp, damping, slack = self._flow_mechanics(tracer)
            for k, ob in enumerate(self.obstacles):
                if not (slid_last[k] or self._flow_near(ob)):
                    continue  # support unchanged since it was last found stable
                sx, sy = self._support_slide(ob)
                slid_last[k] = sx != 0.0 or sy != 0.0
                disp[k, 0] += sx
                disp[k, 1] += sy
            hit = collide(self.obstacles, disp, damping, slack)
            for ob, (ddx, ddy) in zip(self.obstacles, disp):
                self._move_in_tank(ob, float(ddx), float(ddy))
            cleared = self.clear_robot_body()
            if resolve_contacts(self.obstacles) or hit or cleared:
                slid_last = [True] * len(self.obstacles)
            # a slide the chassis, a wall or a neighbour holds back, or a creep on a face barely past
            # the friction angle (net move under a tenth of a cell per chunk), does not keep the
            # avalanche going: the settle ends when the sand is at rest
            net = np.hypot(*(np.array([(ob.x, ob.y) for ob in self.obstacles]) - pos).T)
            slid = any(s and n > 0.1 * self.sand.dx for s, n in zip(slid_last, net))
            if slid:
                self.sand.seed_unstable()
            elif not self.sand.is_flowing():
                break
        self._update_obstacle_bases()
        return total_it, total_moved

    def _mechanics_start(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
        """Zeroed displacements, dampings and slacks per obstacle, the resistive-force coefficient
        (N/mm^3) and the base's Coulomb coefficient: what both flow mechanics start from."""
        K = len(self.obstacles)
        return (np.zeros((K, 2)), np.zeros(K), np.zeros(K), self.cfg.obstacle.rft_n_cm3 * 1e-3,
                math.tan(math.radians(self.cfg.sand.obstacle_friction_deg)))

    def _flow_mechanics(self, flow: FlowAtRocks) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Each obstacle's displacement in the flow: carried by the grains under it and pushed by
        the grains against it, against what still holds it (a force balance per settle chunk).

        Two drives, each falling linearly to 0 as the obstacle catches up with its grains, as a
        drag does, and neither able to pull: the grains under the flowing share ``c`` of the
        footprint (:class:`FlowAtRocks`), moving ``d_c = b / c``, carry the base by Coulomb
        friction, ``F_c = mu W cos(slope) c``; the grains stopped at its rim, moving
        ``d_p = t - b``, push its face by granular resistive force (Li, Zhang & Goldman 2013),
        ``F_p = rft w h^2 / 2``, h the moving layer's thickness beside it (sand eroded or deposited
        since the bed was last at rest) up to its exposed height. Resistance ``F_r``: friction on
        the share still on static sand, ``mu W cos(slope) (1 - c)``, the buried part below the
        flowing layer, ``rft w max(embed - flow_depth, 0)^2 / 2`` (all of it where no sand under
        it flows), and the weight's component against the motion. One drive alone moves it by
        ``d (1 - F_r / F)``; both together, while it is slower than either, by
        ``(F_c + F_p - F_r) / (F_c / |d_c| + F_p / |d_p|)`` along their force-weighted direction;
        the obstacle takes the fastest of these. Returns the displacements, the dampings (N/mm)
        and the slacks ``max(F_r - F_c - F_p, 0)`` (N) for :func:`collide`."""
        disp, damping, slack, rft, mu = self._mechanics_start()
        moved_layer = np.abs(self.sand.h - self.sand.h_rest)
        dx = self.sand.dx
        for k, ob in enumerate(self.obstacles):
            weight = ob.mass_g * 1e-3 * G_M_S2
            width = 2.0 * ob.radius
            r = ob.max_radius + dx
            j0, j1 = max(int((ob.x - r) / dx), 0), min(int((ob.x + r) / dx) + 1, self.sand.nx)
            i0, i1 = max(int((ob.y - r) / dx), 0), min(int((ob.y + r) / dx) + 1, self.sand.ny)
            layer = float(moved_layer[i0:i1, j0:j1].max()) if j1 > j0 and i1 > i0 else 0.0
            h = min(layer, max(ob.peak_height, 0.0))
            c = float(flow.cover[k])
            normal = mu * weight * self.sand.cos_phi
            drives = []  # (force N, displacement of its grains)
            if c > 0.0:
                drives.append((normal * c, flow.base[k] / c))
            push = flow.displacement[k] - flow.base[k]
            if h > 0.0 and np.any(push != 0.0):
                drives.append((0.5 * rft * width * h * h, push))
            buried = max(ob.embed_mm - (self.sand.flow_depth if c > 0.0 else 0.0), 0.0)
            hold = normal * (1.0 - c) + 0.5 * rft * width * buried * buried
            slack[k] = max(hold - sum(f for f, _ in drives), 0.0)

            def resistance(d: np.ndarray) -> float:  # up-slope motion lifts the weight
                return max(hold + d[1] / math.hypot(*d) * weight * self.sand.sin_phi, 0.0)

            best, best_damping = np.zeros(2), 0.0
            for f, d in drives:
                t = math.hypot(*d)
                if f > resistance(d):
                    v = d * (1.0 - resistance(d) / f)
                    if math.hypot(*v) > math.hypot(*best):
                        best, best_damping = v, f / t
            if len(drives) == 2:
                (fc, dc), (fp, dp) = drives
                tc, tp = math.hypot(*dc), math.hypot(*dp)
                u = fc * dc / tc + fp * dp / tp
                if math.hypot(*u) > 0.0:
                    u = u / math.hypot(*u)
                    speed = (fc + fp - resistance(u)) / (fc / tc + fp / tp)
                    if math.hypot(*best) < speed <= min(tc, tp):
                        best, best_damping = speed * u, fc / tc + fp / tp
            disp[k], damping[k] = best, best_damping
            slack[k] = max(slack[k], 0.0) if not best.any() else 0.0
        return disp, damping, slack

    def _riding_mechanics(self, rolling: RollingAtRocks) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The two-layer flow's obstacle mechanics: a body resting on rolling grains rides them,
        resisted by what still holds it to the static bed beneath.

        ``t``: the rolling grains' mean displacement over the obstacle's footprint and ring, ``r``
        their mean thickness, ``c`` the share of those cells rolling (:class:`RollingAtRocks`).
        The share of the weight the moving grains carry is their buoyancy on the part of the body
        sunk in them, ``s = c min(1, rho_sand A min(r, embed) / m)`` (A the footprint): a printed
        hemisphere, lighter than the sand it displaces, floats on a rolling layer as thick as its
        burial; granite sinks through it and stays on the static bed.

        Drive: the moving grains drag the base they carry by Coulomb friction, ``mu W cos(slope) s``,
        and push its face with granular resistive force (Li, Zhang & Goldman 2013)
        ``rft w r^2 / 2``. Resistance: friction of the part still on the static bed,
        ``mu W cos(slope) (1 - s)``, the buried part below the rolling layer,
        ``rft w max(embed - r, 0)^2 / 2``, and the weight's component against the motion. Over one
        chunk the obstacle moves ``v = t (1 - F_r / F_d)``, clipped to [0, t]: never faster than
        the grains. Returns the displacements, dampings and slacks for :func:`collide`."""
        disp, damping, slack, rft, mu = self._mechanics_start()
        rho_sand = self.cfg.sand.bulk_density_g_cm3
        for k, ob in enumerate(self.obstacles):
            t_vec = rolling.displacement[k]
            t = math.hypot(*t_vec)
            if t <= 0.0:
                continue
            weight = ob.mass_g * 1e-3 * G_M_S2
            width = 2.0 * ob.radius
            r = float(rolling.thickness[k])
            area = ob.mass_g / (ob.density_g_cm3 * 2.0 / 3.0 * ob.radius * ob.height_ratio * 1e-3)  # mm^2
            buoyant = rho_sand * 1e-3 * area * min(r, ob.embed_mm)  # g of sand displaced in the flow
            share = float(rolling.cover[k]) * min(1.0, buoyant / ob.mass_g)
            normal = mu * weight * self.sand.cos_phi
            f_drive = normal * share + 0.5 * rft * width * min(r, max(ob.peak_height, 0.0)) ** 2
            uy = t_vec[1] / t
            f_res = max(normal * (1.0 - share) + 0.5 * rft * width * max(ob.embed_mm - r, 0.0) ** 2
                        + uy * weight * self.sand.sin_phi, 0.0)  # up-slope motion lifts the weight
            slack[k] = max(f_res - f_drive, 0.0)
            if f_drive > f_res:
                disp[k] = t_vec * (1.0 - f_res / f_drive)
                damping[k] = f_drive / t
        return disp, damping, slack

    def _move_in_tank(self, ob: Obstacle, ddx: float, ddy: float) -> None:
        ob.x = min(max(ob.x + ddx, ob.radius), self.cfg.tank_mm[0] - ob.radius)
        ob.y = min(max(ob.y + ddy, ob.radius), self.cfg.tank_mm[1] - ob.radius)

    def clear_robot_body(self) -> list[int]:
        """The chassis is rigid and rides lower than any obstacle's top: an obstacle whose footprint
        reaches under it is pushed out through the nearest face (then obstacle contacts are
        resolved again). Returns the indices of the obstacles it pushed (empty: none)."""
        if self.robot is None or self.flipped or not self.obstacles:
            return []
        R, p = self.cfg.robot, self.robot
        c, s_ = math.cos(p.phi), math.sin(p.phi)
        hx, hy = R.width_mm / 2, R.length_mm / 2
        moved: list[int] = []
        for k, ob in enumerate(self.obstacles):
            dx, dy = ob.x - p.x, ob.y - p.y
            u, v = dx * s_ - dy * c, dx * c + dy * s_  # body frame: u right, v forward
            r = ob.max_radius
            qu, qv = abs(u) - hx, abs(v) - hy
            if qu >= r or qv >= r or (qu > 0 and qv > 0 and math.hypot(qu, qv) >= r):
                continue
            if qu > 0 and qv > 0:  # beside a corner: out along the corner's normal
                d = r - math.hypot(qu, qv)
                nu, nv = math.copysign(qu, u), math.copysign(qv, v)
                norm = math.hypot(nu, nv)
                du, dv = d * nu / norm, d * nv / norm
            elif qu >= qv:  # through the nearer side face
                du, dv = math.copysign(r - qu, u), 0.0
            else:
                du, dv = 0.0, math.copysign(r - qv, v)
            self._move_in_tank(ob, du * s_ + dv * c, -du * c + dv * s_)
            moved.append(k)
        if moved:
            resolve_contacts(self.obstacles)
        return moved

    def _flow_near(self, ob: Obstacle) -> bool:
        dx = self.sand.dx
        r = ob.max_radius + 2 * dx
        j0, j1 = max(int((ob.x - r) / dx), 0), min(int((ob.x + r) / dx) + 1, self.sand.nx)
        i0, i1 = max(int((ob.y - r) / dx), 0), min(int((ob.y + r) / dx) + 1, self.sand.ny)
        return self.sand.flowing_near(slice(i0, i1), slice(j0, j1))

    def _support_slide(self, ob: Obstacle) -> tuple[float, float]:
        """Rigid-body sliding: if the sand plane supporting the obstacle (least-squares fit over its
        footprint and rim) is steeper than the obstacle-sand friction angle, it slides down-hill,
        per settle chunk by the excess of the incline's tangent over the friction's, relative to the
        friction's, times a grid cell (at most one cell)."""
        dx = self.sand.dx
        gx, gy, n = fit_plane(self.sand.h, ob.x, ob.y, ob.max_radius + dx, dx)
        if n < 6:
            return 0.0, 0.0
        # the fitted plane's normal in the world frame (tank tilted by phi about x): (-gx, -gy cos - sin,
        # cos - gy sin); its incline's tangent is the horizontal part over the vertical part
        ex = gx
        ey = self.sand.sin_phi + self.sand.cos_phi * gy
        tan_s = math.hypot(ex, ey) / max(self.sand.cos_phi - self.sand.sin_phi * gy, 1e-6)
        tan_f = math.tan(math.radians(self.cfg.sand.obstacle_friction_deg))
        if tan_s <= tan_f:
            return 0.0, 0.0
        dist = min(dx, dx * (tan_s - tan_f) / tan_f)
        norm = math.hypot(ex, ey)
        return -dist * ex / norm, -dist * ey / norm

    def leg_hits(self, x: float, y: float, heading: float, furrow: bool = False) -> list[int]:
        """Obstacles whose footprint the leg's sweep (arc chord x leg width) touches; with
        ``furrow``, those on the furrow it ploughs behind the arc instead."""
        L = self.cfg.leg
        c, s_ = math.cos(heading), math.sin(heading)
        hits = []
        for k, ob in enumerate(self.obstacles):
            S = (ob.x - x) * c + (ob.y - y) * s_
            T = -(ob.x - x) * s_ + (ob.y - y) * c
            if abs(T) >= L.width_mm / 2 + ob.max_radius * 0.9:
                continue
            on_chord = abs(S) < L.radius_mm + ob.max_radius * 0.6
            on_furrow = not on_chord and L.radius_mm - L.effective_length_mm - ob.max_radius * 0.6 < S < 0
            if on_furrow if furrow else on_chord:
                hits.append(k)
        return hits

    def push_obstacle(self, k: int, heading: float, dist: float) -> None:
        """The leg knocks obstacle k backward to slide ``dist``; an obstacle in its way takes its
        share through the impact (:func:`impact`)."""
        self.first_touch.setdefault(k, (self.obstacles[k].x, self.obstacles[k].y))
        disp = impact(self.obstacles, k, -math.cos(heading), -math.sin(heading), dist,
                      self.cfg.obstacle.restitution)
        for ob, (ddx, ddy) in zip(self.obstacles, disp):
            self._move_in_tank(ob, float(ddx), float(ddy))
        resolve_contacts(self.obstacles)

    # --- actuators ------------------------------------------------------------------------
    def leg_positions(self, pose: Pose, legs: tuple[str, ...], spacing_x: float, spacing_y: float):
        return {leg: pose.to_world(BODY_LEG_OFFSETS[leg][0] * spacing_x, BODY_LEG_OFFSETS[leg][1] * spacing_y)
                for leg in legs}

    def manipulator_sweep(self, legs: tuple[str, ...], s_range: tuple[float, float]) -> InteractionReport:
        """Part of one leg-sand interaction of the gantry legs at the fixed manipulator pose."""
        assert self.manipulator is not None
        rep = InteractionReport()
        half = self.cfg.manipulator.leg_spacing_mm / 2
        for leg, (x, y) in self.leg_positions(self.manipulator, legs, half, 0.0).items():
            for k in self.leg_hits(x, y, self.manipulator.phi) + self.leg_hits(x, y, self.manipulator.phi, furrow=True):
                rep.events.append(f"leg_obstacle_contact:{leg}:{k}")
                self.push_obstacle(k, self.manipulator.phi, 0.25 * self.cfg.leg.radius_mm * self._arc_frac(s_range))
        for p in range(self.cfg.leg.passes):
            for leg, (x, y) in self.leg_positions(self.manipulator, legs, half, 0.0).items():
                rep.excavated_mm3 += self.carve_leg(x, y, self.manipulator.phi, self.cfg.leg.hub_height_mm, s_range)
            if p < self.cfg.leg.passes - 1:
                self.settle(max_chunks=self.cfg.leg.pass_settle_chunks)
        rep.flow_iterations, rep.moved_mm3 = self.settle()
        return rep

    def _arc_frac(self, s_range: tuple[float, float]) -> float:
        return (s_range[1] - s_range[0]) / (2 * self.cfg.leg.radius_mm)

    def plan_robot_interaction(self, legs: tuple[str, ...]) -> tuple[np.ndarray, list[str]]:
        """Body-frame twist of one leg-sand interaction (half a rotation), and contact events."""
        assert self.robot is not None
        R = self.cfg.robot
        pose = self.robot
        pos = self.leg_positions(pose, tuple(BODY_LEG_OFFSETS), R.leg_x_mm, R.leg_y_mm)
        events: list[str] = []
        stalled = self.flipped
        for leg in legs:
            for k in self.leg_hits(*pos[leg], pose.phi):
                ob = self.obstacles[k]
                events.append(f"leg_obstacle_contact:{leg}:{k}")
                bearing = math.atan2(ob.y - pose.y, ob.x - pose.x)
                delta = wrap_angle(bearing - pose.phi)
                if abs(delta) <= DANGER_HALF_ANGLE and leg in ("LF", "RF"):
                    if ob.peak_height >= 0.8 * self.cfg.leg.radius_mm:
                        events.append("flip")
                        self.flipped = True
                    else:
                        events.append("stall")
                    stalled = True
                self.push_obstacle(k, pose.phi, 0.25 * self.cfg.leg.radius_mm)
            for k in self.leg_hits(*pos[leg], pose.phi, furrow=True):  # ploughed along behind the leg
                events.append(f"leg_obstacle_contact:{leg}:{k}")
                self.push_obstacle(k, pose.phi, 0.25 * self.cfg.leg.radius_mm)
        du = np.zeros(3) if stalled else self._body_motion(pose, legs, pos)
        return du, events

    def robot_sweep(self, legs: tuple[str, ...], du: np.ndarray, s_range: tuple[float, float]) -> InteractionReport:
        """Part of one interaction: the body moves by ``du`` while the legs dig along the way."""
        assert self.robot is not None
        R = self.cfg.robot
        rep = InteractionReport()
        if self.flipped:
            return rep
        mid = self._moved(self.robot, 0.5 * du)
        legs_at = self.leg_positions(mid, legs, R.leg_x_mm, R.leg_y_mm)
        hubs = {leg: self.sand_height_at(x, y) + self.cfg.leg.hub_height_mm for leg, (x, y) in legs_at.items()}
        for p in range(self.cfg.leg.passes):
            for leg, (x, y) in legs_at.items():
                rep.excavated_mm3 += self.carve_leg(x, y, mid.phi, hubs[leg], s_range)
            if p < self.cfg.leg.passes - 1:
                self.settle(max_chunks=self.cfg.leg.pass_settle_chunks)
        self.robot = self._moved(self.robot, du)
        for k in self.clear_robot_body():  # the chassis shoves what it walked onto
            rep.events.append(f"chassis_obstacle_contact:{k}")
        rep.flow_iterations, rep.moved_mm3 = self.settle()
        return rep

    def robot_in_tank(self, margin: float = 0.0) -> bool:
        if self.robot is None:
            return True
        half = 0.5 * math.hypot(self.cfg.robot.width_mm, self.cfg.robot.length_mm) * 0.7
        return (half - margin <= self.robot.x <= self.cfg.tank_mm[0] - half + margin
                and half - margin <= self.robot.y <= self.cfg.tank_mm[1] - half + margin)

    def _moved(self, pose: Pose, du: np.ndarray) -> Pose:
        """Apply a body-frame twist (dx right, dy forward, dphi) to a pose."""
        x, y = pose.to_world(du[0], du[1])
        return Pose(x, y, pose.phi + du[2])

    def _body_motion(self, pose: Pose, active: tuple[str, ...], pos: dict) -> np.ndarray:
        """Quasi-static resistive balance of the four legs (body-frame twist for one interaction).

        Rotating legs fluidise the sand and pull toward a stride ``d_i`` with a low resistance;
        planted legs resist with ``passive_drag_ratio`` times more. Each leg's resistance scales
        with the normal load it carries (Coulomb friction of a planted leg; granular resistive
        force grows with the pressure under a rotating one), and on the incline the load shifts
        down-slope (``leg_loads``). Gravity pulls the body down-slope through the share of the
        weight the rotating legs carry: a planted leg holds its share by static friction (the
        bed's slopes lie below the repose angle, tan(slope) < mu), a fluidised one cannot.
        Minimises sum_i C_i |A_i u - d_i|^2 - 2 g.u over u = (dx, dy, dphi).
        """
        R = self.cfg.robot
        M = np.zeros((3, 3))
        rhs = np.zeros(3)
        phi_s = math.radians(self.sand.slope_deg)
        loads = self.leg_loads(pose)
        sum_c_all = 0.0
        for leg, (bx, by) in BODY_LEG_OFFSETS.items():
            xi, yi = bx * R.leg_x_mm, by * R.leg_y_mm
            A = np.array([[1.0, 0.0, -yi], [0.0, 1.0, xi]])
            if leg in active:
                c = loads[leg]
                d = np.array([0.0, self._stride(pose, *pos[leg])])
            else:
                c = R.passive_drag_ratio * loads[leg]
                d = np.zeros(2)
            sum_c_all += c
            M += c * A.T @ A
            rhs += c * A.T @ d
        # Gravity: with all four legs rotating the body slips gravity_slip_mm at 20 deg.
        unheld = sum(loads[leg] for leg in active) / len(BODY_LEG_OFFSETS)
        g_mag = R.gravity_slip_mm * 4.0 * unheld * math.sin(phi_s) / math.sin(math.radians(20.0))
        down_world = np.array([0.0, -1.0])
        fx, fy = math.cos(pose.phi), math.sin(pose.phi)
        g_body = np.array([down_world @ np.array([fy, -fx]), down_world @ np.array([fx, fy])]) * g_mag
        rhs[:2] += g_body
        return np.linalg.solve(M, rhs)

    def leg_loads(self, pose: Pose) -> dict[str, float]:
        """Normal load of each leg relative to a quarter of the body weight, on the incline.

        Rigid-body statics of a four-legged stance (load linear in the leg position): the in-plane
        weight component W sin(slope), acting at the centre of mass ``com_height_mm`` above the
        contacts, tips the body down-slope, so sum_i N_i r_i = h W sin(slope) e_down. Facing
        up-slope the hind legs carry 1 + tan(slope) h / leg_y of the mean load, the front legs the
        rest; across the slope the down-hill side does.
        """
        R = self.cfg.robot
        t = math.tan(math.radians(self.sand.slope_deg)) * R.com_height_mm
        fx, fy = math.cos(pose.phi), math.sin(pose.phi)
        e_fwd, e_right = -fy, fx  # down-slope unit vector (0, -1) along forward (fx, fy) and right (fy, -fx)
        raw = {leg: max(0.05, 1.0 + t * (e_fwd * by / R.leg_y_mm + e_right * bx / R.leg_x_mm))
               for leg, (bx, by) in BODY_LEG_OFFSETS.items()}
        mean = sum(raw.values()) / len(raw)
        return {leg: v / mean for leg, v in raw.items()}

    def _stride(self, pose: Pose, x: float, y: float) -> float:
        """Forward travel a rotating leg gives on the local terrain (slip grows uphill and in loose sand)."""
        R = self.cfg.robot
        fx, fy = math.cos(pose.phi), math.sin(pose.phi)
        ahead = self.sand_height_at(x + 20 * fx, y + 20 * fy)
        behind = self.sand_height_at(x - 20 * fx, y - 20 * fy)
        groomed_pitch = math.atan(math.tan(math.radians(self.sand.slope_deg)) * fy)
        pitch = math.atan(math.tan(groomed_pitch) + (ahead - behind) / 40.0)
        loose = abs(self.sand_height_at(x, y))
        slip = R.slip_per_deg * max(0.0, math.degrees(pitch - groomed_pitch)) + R.loose_slip_per_mm * loose
        noise = 1.0 + R.stride_noise * float(self.rng.standard_normal())
        return R.stride_mm * self.traction(groomed_pitch) * max(0.0, 1.0 - slip) * max(noise, 0.0)

    def traction(self, pitch: float) -> float:
        """Share of a rotating leg's stride left after holding the body on the incline.

        Resistive-force theory (Li, Zhang & Goldman 2013): the sand's resistance to a leg grows
        with depth up to the Coulomb yield stress, so the horizontal force the sand can return is
        at most ``tan(theta_max)`` times the normal load, theta_max the angle of maximum
        stability (the steepest slope static sand holds). Climbing at pitch p, the weight's
        along-slope part ``W sin p`` uses ``tan p / tan theta_max`` of it, and the leg slips by that
        share of its stride: none on the level, all of it as the slope nears theta_max (robots
        on granular slopes slip more and fail near the sand's angle of repose: Marvi et al. 2014,
        Science 346, 224). Down-hill legs keep their stride."""
        tan_max = math.tan(math.radians(self.cfg.sand.angle_max_stability_deg))
        return max(0.0, 1.0 - max(math.tan(pitch), 0.0) / tan_max)

    # --- state ----------------------------------------------------------------------------
    def ground_truth(self) -> dict:
        return {
            "robot": self.robot.as_list() if self.robot else None,
            "manipulator": self.manipulator.as_list() if self.manipulator else None,
            "obstacles": [
                {"x": ob.x, "y": ob.y, "kind": ob.kind, "radius": ob.radius, "z_base": ob.z_base}
                for ob in self.obstacles
            ],
            "flipped": self.flipped,
            "sand_volume_mm3": self.sand.volume_mm3,
            "sand_lost_mm3": self.sand.lost_mm3,
        }
