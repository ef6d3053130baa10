"""Obstacle centres, the robot's pose and pixel set, from a top-down tank height map.

Shared by every stage that needs states from images (analysis, conversion, planner, evaluation):
labels come from images, as they must on the real rig.

Heights are split against a local sand level (a grey opening wider than any obstacle):
- robot: the chassis rises >= ``robot_min_mm`` above the sand; its pixel set is everything raised
  >= ``body_min_mm`` within ``robot_pad_mm`` of the chassis (legs included). Of the chassis
  rectangle's four axis directions, the heading is the one with the raised electronics block ahead
  (``robot_headings`` keeps all four with their scores, for tracking through a trial). Next to a
  wall, where the rim hides part of the chassis, the chassis' known rectangle is fitted to what is
  seen instead of a bounding rectangle to the seen part.
- manipulator: the same height classes, when the chassis-level body is a bar rather than a box;
  its pixels are excluded like the robot's.
- obstacles: raised ``obstacle_min_mm`` .. ``body_min_mm`` with a peak of at least
  ``obstacle_peak_mm`` and flanks steeper than sand can rest (thrown sand piles are not);
  touching obstacles are split by watershed on the height peaks. Around a robot none is sought
  within ``obstacle_rear_pad_mm`` of the body behind its centre (the legs' thrown sand), and within
  only ``obstacle_front_pad_mm`` ahead of it, where obstacles meet the front legs, often half buried.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy import ndimage

from .grid import TankGrid


@dataclass(frozen=True)
class VisionConfig:
    sand_window_mm: float = 90.0
    body_seed_mm: float = 55.0  # above the groomed plane: only bodies (sand +-20 mm, rocks < 35 mm)
    body_clearance_mm: float = 40.0
    robot_min_width_mm: float = 80.0
    obstacle_min_mm: float = 7.0
    obstacle_peak_mm: float = 11.0  # a hemisphere buried to within 11 mm of its top still shows
    obstacle_max_mm: float = 40.0  # the tallest obstacle (27 mm radius hemisphere) with sand piled on it
    obstacle_min_area_mm2: float = 300.0  # an obstacle half cut off by a body's keep-out zone
    obstacle_split_mm: float = 22.0  # minimum distance between two obstacle peaks
    # sand pushed into a ridge ahead of a leg: a core (above half the peak) both elongated (principal
    # axes ratio above ridge_elongation) and flat (peak under ridge_relief x the core's equivalent
    # radius). A round cap passes at any relief (a 27 mm hemisphere shown 11 mm: 0.67); a cap half
    # cut off by a keep-out zone has half the core area, so its relief grows by 1.41 (>= 0.95)
    ridge_elongation: float = 1.3
    ridge_relief: float = 0.9
    body_min_mm: float = 32.0
    robot_min_mm: float = 60.0
    head_offset_mm: float = 33.0  # electronics block: centre ahead of the body centre, half sizes
    head_half_length_mm: float = 15.0
    head_half_width_mm: float = 25.0
    robot_pad_mm: float = 22.0  # legs: body pixels within this of the chassis top
    chassis_length_mm: float = 140.0  # the chassis top plate, along the heading and across it: the robot's
    chassis_width_mm: float = 114.0  # 15 cm leg-to-leg width less two 15 mm legs and their clearance
    # Around a robot, obstacles are sought no nearer a body's top than obstacle_rear_pad_mm behind
    # its centre, where the legs throw their sand as they turn backward (measured: the spoil lies
    # 20-40 mm outside the hind legs), and obstacle_front_pad_mm ahead, where it meets obstacles.
    obstacle_front_pad_mm: float = 6.0  # the interpolated rim (body_rim_mm) and a pixel
    obstacle_rear_pad_mm: float = 40.0
    leg_reject_mm: float = 21.0  # opening that strips legs from the chassis before fitting it
    chassis_top_tol_mm: float = 10.0  # sand joined to the chassis: lower than this under its top plateau
    chassis_joined_frac: float = 0.1
    max_obstacles: int = 5
    flank_slope: float = 0.9  # tan 42 deg: steeper than sand can rest
    flank_fraction: float = 0.05
    flank_p90_slope: float = 0.7  # tan 35 deg: a segment's steepest tenth must exceed sand at rest
    # slopes are read after a Gaussian blur this wide: a quarter of a flat rock's radius, so the
    # steep rim of a rock 0.55 x as tall as wide survives (at 4.5 mm most such rocks failed)
    flank_blur_mm: float = 2.25
    body_rim_mm: float = 3.0  # one vision pixel: the bilinear remap blends a body's edge with the sand over one
    border_mm: float = 30.0  # strip along the walls hidden by the rim's parallax


@dataclass
class SceneState:
    """States read from one image. Positions in tank mm; heading in rad from +x (atan2)."""

    obstacles: list[tuple[float, float]] = field(default_factory=list)
    robot: tuple[float, float, float] | None = None
    robot_mask: np.ndarray | None = None  # the paper's p_t, (H, W) bool
    body_mask: np.ndarray | None = None  # robot or manipulator pixels, (H, W) bool
    sand_level: np.ndarray | None = None
    rel: np.ndarray | None = None  # height above the local sand level (mm)
    robot_headings: list[tuple[float, float]] = field(default_factory=list)  # (phi, block score mm), best first


def _dilate_near(mask: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """``cv2.dilate(mask, kernel)`` computed on the box around the set pixels only (the same result;
    bodies cover a small part of the tank, and large elliptic kernels cost per pixel)."""
    out = np.zeros_like(mask)
    rows, cols = np.flatnonzero(mask.any(1)), np.flatnonzero(mask.any(0))
    if rows.size == 0:
        return out
    ry, rx = kernel.shape[0] // 2, kernel.shape[1] // 2
    r0, r1 = max(rows[0] - ry, 0), min(rows[-1] + ry + 1, mask.shape[0])
    c0, c1 = max(cols[0] - rx, 0), min(cols[-1] + rx + 1, mask.shape[1])
    out[r0:r1, c0:c1] = cv2.dilate(mask[r0:r1, c0:c1], kernel)
    return out


def _body_seeds(height: np.ndarray, cfg: VisionConfig, mm_per_px: float) -> np.ndarray:
    """Pixels high enough above the groomed plane that only a robot or manipulator reaches them
    (the wall strip is left out: the rim's parallax shows there)."""
    seeds = (height >= cfg.body_seed_mm).astype(np.uint8)
    b = int(round(cfg.border_mm / 2 / mm_per_px))
    seeds[:b] = seeds[-b:] = 0
    seeds[:, :b] = seeds[:, -b:] = 0
    return seeds


def sand_level(height: np.ndarray, grid: TankGrid, cfg: VisionConfig = VisionConfig(),
               seeds: np.ndarray | None = None) -> np.ndarray:
    """Local sand surface: bodies in-painted away, then a grey opening wider than any obstacle."""
    mmpx = grid.mm_per_px
    seeds = _body_seeds(height, cfg, mmpx) if seeds is None else seeds
    z = height.astype(np.float32)
    if seeds.any():
        r = int(round(cfg.body_clearance_mm / mmpx))
        hole = _dilate_near(seeds, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
        small = cv2.resize(z, None, fx=0.25, fy=0.25, interpolation=cv2.INTER_AREA)
        hole_s = cv2.resize(hole, (small.shape[1], small.shape[0]), interpolation=cv2.INTER_NEAREST)
        filled = cv2.inpaint(small, hole_s, 3, cv2.INPAINT_TELEA)
        filled = cv2.resize(filled, (z.shape[1], z.shape[0]), interpolation=cv2.INTER_LINEAR)
        z = np.where(hole > 0, filled, z)
    # the wall strip (rim parallax, unfilled depth holes far below the sand) must not pull the
    # opening down: it takes the values just inside it
    b = int(round(cfg.border_mm / mmpx))
    if 0 < b < min(z.shape) // 2:
        z = cv2.copyMakeBorder(z[b:-b, b:-b], b, b, b, b, cv2.BORDER_REPLICATE)
    k = int(round(cfg.sand_window_mm / mmpx)) | 1
    base = cv2.morphologyEx(z, cv2.MORPH_OPEN, np.ones((k, k), np.uint8))
    return cv2.blur(base, (k // 2 | 1, k // 2 | 1))


def detect(height: np.ndarray, grid: TankGrid, cfg: VisionConfig = VisionConfig()) -> SceneState:
    """Read obstacle centres and the robot pose from a height map (mm)."""
    mmpx = grid.mm_per_px
    seeds = _body_seeds(height, cfg, mmpx)
    base = sand_level(height, grid, cfg, seeds)
    rel = height - base
    state = SceneState(sand_level=base, rel=rel)
    body_mask = np.zeros(height.shape, bool)
    robot_mask = np.zeros(height.shape, bool)
    keep_out = body_mask  # within robot_pad_mm of a body top (the bar); around a robot: _obstacle_keep_out
    if seeds.any():
        pad = int(round(cfg.robot_pad_mm / mmpx))
        kpad = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * pad + 1, 2 * pad + 1))
        body_zone = _dilate_near(seeds, kpad) > 0  # within robot_pad_mm of a body's top: legs
        body_mask = body_zone & (rel >= cfg.body_min_mm)
        keep_out = body_zone
        n, lab, stats, _ = cv2.connectedComponentsWithStats(seeds, connectivity=8)
        best = None
        for i in range(1, n):
            comp = (lab == i).astype(np.uint8)
            (_, _), (w_, h_), _ = cv2.minAreaRect(cv2.findNonZero(comp))
            short, area = min(w_, h_) * mmpx, stats[i, cv2.CC_STAT_AREA] * mmpx**2
            if short >= cfg.robot_min_width_mm and (best is None or area > best[0]):  # not the bar
                best = (area, i)
        if best is not None:
            chassis = lab == best[1]
            grow = _dilate_near(chassis.astype(np.uint8), kpad) > 0
            robot_mask = grow & body_mask
            x, y, cands = _robot_pose(_above_top_plateau(chassis, height, cfg), height, grid, cfg)
            state.robot = (x, y, cands[0][0])
            state.robot_headings = cands
            keep_out = _obstacle_keep_out(seeds, state.robot, grid, cfg)
    state.robot_mask = robot_mask
    state.body_mask = body_mask
    state.obstacles = _obstacles(rel, keep_out | body_mask, grid, cfg)
    return state


def _obstacle_keep_out(seeds: np.ndarray, robot: tuple[float, float, float], grid: TankGrid,
                       cfg: VisionConfig) -> np.ndarray:
    """Where no obstacle is sought around a robot: within ``obstacle_front_pad_mm`` of a body's
    top ahead of the robot's centre, within ``obstacle_rear_pad_mm`` behind it."""
    def near(pad_mm: float) -> np.ndarray:
        r = int(round(pad_mm / grid.mm_per_px))
        return _dilate_near(seeds, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))) > 0 \
            if r > 0 else seeds > 0
    X, Y = grid.xy_mm()
    ahead = (X - robot[0]) * math.cos(robot[2]) + (Y - robot[1]) * math.sin(robot[2]) > 0.0
    return np.where(ahead, near(cfg.obstacle_front_pad_mm), near(cfg.obstacle_rear_pad_mm))


def _above_top_plateau(chassis: np.ndarray, height: np.ndarray, cfg: VisionConfig) -> np.ndarray:
    """Sand piled against the robot at a wall can rise above the seed height and join the chassis,
    shifting its centre and outline. When more than ``chassis_joined_frac`` of the chassis lies
    over ``chassis_top_tol_mm`` under its top plateau (the most common height, in 2 mm bins),
    only the pixels above that are kept."""
    vals = height[chassis]
    hist, edges = np.histogram(vals, bins=np.arange(cfg.body_seed_mm, max(float(vals.max()), cfg.body_seed_mm) + 4.0, 2.0))
    plateau = float(edges[int(np.argmax(hist))]) + 1.0
    trimmed = chassis & (height >= plateau - cfg.chassis_top_tol_mm)
    return trimmed if trimmed.sum() < (1.0 - cfg.chassis_joined_frac) * chassis.sum() else chassis


def _robot_pose(chassis: np.ndarray, height: np.ndarray, grid: TankGrid, cfg: VisionConfig):
    """Centre of the chassis and its four axis directions, each scored by the electronics block:
    mean height in the box where the block sits if that axis is forward, above the chassis top.
    Scores use the absolute heights on the chassis, so a wrong sand level cannot flip them.
    Returns (x mm, y mm, [(phi, score mm), ...] best first)."""
    mmpx = grid.mm_per_px
    k = max(int(round(cfg.leg_reject_mm / mmpx)) | 1, 3)
    comp = cv2.morphologyEx(chassis.astype(np.uint8), cv2.MORPH_OPEN, np.ones((k, k), np.uint8))
    if not comp.any():
        comp = chassis.astype(np.uint8)
    cnts, _ = cv2.findContours(comp, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    (_, _), (_, _), ang = cv2.minAreaRect(max(cnts, key=cv2.contourArea))
    ys, xs = np.nonzero(comp)
    cx, cy = float(xs.mean()), float(ys.mean())
    strip = int(round(cfg.border_mm / mmpx))  # along the walls the rim's parallax may hide the chassis
    rows, cols = np.flatnonzero(chassis.any(1)), np.flatnonzero(chassis.any(0))
    walled = _touches_strip((rows[0], rows[-1]), (cols[0], cols[-1]), comp.shape, strip)
    if walled:
        cx, cy, ang = _fit_clipped_chassis(comp, chassis, strip, cfg, mmpx)
    top = float(np.median(height[ys, xs]))
    # pixels of the chassis' bounding box, in mm from its centre (image axes: rows run down-slope)
    r0, r1, c0, c1 = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1
    rr, cc = np.mgrid[r0:r1, c0:c1]
    dx, dy = (cc.astype(np.float32) - cx) * mmpx, (rr.astype(np.float32) - cy) * mmpx
    sub = height[r0:r1, c0:c1]
    H, W = height.shape
    # next to a wall the block may sit in the rim's blind strip: a box seen less than half is no evidence
    seen = (rr >= strip) & (rr < H - strip) & (cc >= strip) & (cc < W - strip) if walled else np.ones(sub.shape, bool)
    cands = []
    for a in np.radians(ang + 90.0 * np.arange(4)):
        along = dx * math.cos(a) + dy * math.sin(a)
        across = -dx * math.sin(a) + dy * math.cos(a)
        box = (np.abs(along - cfg.head_offset_mm) <= cfg.head_half_length_mm) & (np.abs(across) <= cfg.head_half_width_mm)
        vis = box & seen
        score = float(sub[vis].mean()) - top if vis.sum() * 2 >= max(box.sum(), 1) else 0.0
        cands.append((math.atan2(-math.sin(a), math.cos(a)), score))
    cands.sort(key=lambda c: -c[1])
    x_mm, y_mm = grid.to_mm(cx, cy)
    return float(x_mm), float(y_mm), cands


def _fit_clipped_chassis(comp: np.ndarray, raised: np.ndarray, strip: int, cfg: VisionConfig,
                         mmpx: float) -> tuple[float, float, float]:
    """Centre (px) and axis angle (deg, image axes) of a chassis next to a wall, where the rim may
    hide part of it. ``comp``: the chassis without its legs; ``raised``: everything at body height.

    The seen part alone biases a bounding-rectangle fit towards the wall's axis, so the chassis'
    known rectangle is placed where it best explains what is seen: score = chassis pixels inside
    it minus sand inside it minus chassis pixels outside it, counting nothing in the wall strip or
    on raised pixels that are not chassis (legs, what the leg opening took off). That is the
    correlation of (3 chassis - counted) with the rectangle, one filter per angle (3 deg steps,
    then 1 deg around the best)."""
    H, W = comp.shape
    ys, xs = np.nonzero(comp)
    m = int(math.ceil(max(cfg.chassis_length_mm, cfg.chassis_width_mm) / mmpx / 2)) + 2
    r0, r1, c0, c1 = max(ys.min() - m, 0), min(ys.max() + m + 1, H), max(xs.min() - m, 0), min(xs.max() + m + 1, W)
    seen = np.zeros((H, W), np.float32)
    seen[strip:H - strip, strip:W - strip] = 1.0
    seen, comp_b, raised_b = seen[r0:r1, c0:c1], comp[r0:r1, c0:c1], raised[r0:r1, c0:c1]
    seen[(raised_b > 0) & (comp_b == 0)] = 0.0
    f = 3.0 * comp_b.astype(np.float32) - seen
    k = 2 * int(math.ceil(math.hypot(cfg.chassis_length_mm, cfg.chassis_width_mm) / mmpx / 2)) + 3
    half = (cfg.chassis_length_mm / 2 / mmpx, cfg.chassis_width_mm / 2 / mmpx)
    dy, dx = np.mgrid[:k, :k].astype(np.float32) - (k - 1) / 2

    def best_at(deg: float) -> tuple[float, int, int]:
        a = math.radians(deg)
        along, across = dx * math.cos(a) + dy * math.sin(a), -dx * math.sin(a) + dy * math.cos(a)
        kern = ((np.abs(along) <= half[0]) & (np.abs(across) <= half[1])).astype(np.float32)
        score = cv2.filter2D(f, -1, kern, borderType=cv2.BORDER_CONSTANT)
        r, c = np.unravel_index(int(np.argmax(score)), score.shape)
        return float(score[r, c]), int(r), int(c)

    coarse = max(((best_at(d), d) for d in np.arange(0.0, 180.0, 3.0)), key=lambda t: t[0][0])[1]
    (_, r, c), deg = max(((best_at(d), d) for d in coarse + np.arange(-2.0, 3.0)), key=lambda t: t[0][0])
    return float(c0 + c), float(r0 + r), float(deg)


def _touches_strip(rows: tuple[int, int], cols: tuple[int, int], shape: tuple[int, int], b: int) -> bool:
    """Whether a pixel box (first and last row, first and last column) reaches the wall strip of width b."""
    H, W = shape
    return rows[0] <= b + 1 or cols[0] <= b + 1 or rows[1] >= H - b - 2 or cols[1] >= W - b - 2


def _wall_ridge(stat: np.ndarray, comp: np.ndarray, shape: tuple[int, int], b: int) -> bool:
    """Sand piled against a wall (avalanche run-out) is cut by the border strip: a candidate that
    touches the strip and is elongated along it is a ridge, not an obstacle. ``comp`` is the
    component's mask within its box ``stat``."""
    x, y, w, h = (int(v) for v in stat[:4])
    if not _touches_strip((y, y + h - 1), (x, x + w - 1), shape, b):
        return False
    (_, _), (rw, rh), _ = cv2.minAreaRect(cv2.findNonZero(comp.astype(np.uint8)))
    return max(rw, rh) > 1.6 * max(min(rw, rh), 1.0)


def _elongation(xs: np.ndarray, ys: np.ndarray) -> float:
    """Ratio of the principal axes (standard deviations) of a pixel set."""
    if xs.size < 3:
        return 1.0
    ev = np.linalg.eigvalsh(np.cov(np.vstack([xs, ys]).astype(np.float64)))
    return float(math.sqrt(ev[1] / max(ev[0], 1e-6)))


def _obstacles(rel: np.ndarray, body_mask: np.ndarray, grid: TankGrid, cfg: VisionConfig) -> list[tuple[float, float]]:
    mmpx = grid.mm_per_px
    # the interpolated rim around a body is not an obstacle, nor is anything taller than any
    # obstacle (a leg outside the body mask), so an obstacle against a leg keeps its own peak
    r = max(int(round(cfg.body_rim_mm / mmpx)), 1)
    body = body_mask | (rel > cfg.obstacle_max_mm)
    near_body = cv2.dilate(body.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))) > 0
    cand = (rel >= cfg.obstacle_min_mm) & ~near_body
    b = int(round(cfg.border_mm / mmpx))
    cand[:b] = cand[-b:] = False
    cand[:, :b] = cand[:, -b:] = False
    if not cand.any():
        return []
    n, lab, stats, _ = cv2.connectedComponentsWithStats(cand.astype(np.uint8), connectivity=8)
    # Sand never rests steeper than its angle of maximum stability; obstacle flanks do.
    sm = cv2.GaussianBlur(rel.astype(np.float32), (0, 0), cfg.flank_blur_mm / mmpx)
    gx = cv2.Sobel(sm, cv2.CV_32F, 1, 0, ksize=3) / (8 * mmpx)
    gy = cv2.Sobel(sm, cv2.CV_32F, 0, 1, ksize=3) / (8 * mmpx)
    grad = np.hypot(gx, gy)
    keep = np.zeros(n, bool)
    ridge = np.zeros(n, bool)  # sand piled along a wall, maybe with an obstacle beside it
    for i in 1 + np.flatnonzero(stats[1:, cv2.CC_STAT_AREA] * mmpx**2 >= cfg.obstacle_min_area_mm2):
        x, y, w, h = stats[i, :4]
        comp = lab[y:y + h, x:x + w] == i
        keep[i] = rel[y:y + h, x:x + w][comp].max() >= cfg.obstacle_peak_mm
        ridge[i] = keep[i] and _wall_ridge(stats[i], comp, rel.shape, b)
    mask = keep[lab]
    if not mask.any():
        return []
    # markers: height peaks at least obstacle_split_mm apart
    smooth = cv2.GaussianBlur(np.where(mask, rel, 0).astype(np.float32), (0, 0), 2.0 / mmpx)
    r = max(int(round(cfg.obstacle_split_mm / 2 / mmpx)), 1)
    dil = cv2.dilate(smooth, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
    peaks = (smooth >= dil - 1e-4) & mask & (smooth >= cfg.obstacle_peak_mm * 0.8)
    n_m, markers = cv2.connectedComponents(peaks.astype(np.uint8))
    ws_in = cv2.cvtColor(cv2.normalize(-smooth, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8), cv2.COLOR_GRAY2BGR)
    markers = markers.astype(np.int32)
    markers[~mask] = n_m  # background marker
    markers = cv2.watershed(ws_in, markers)
    H, W = rel.shape
    found = []
    for m, box in enumerate(ndimage.find_objects(np.where((markers > 0) & (markers < n_m), markers, 0), n_m - 1), 1):
        if box is None:
            continue
        # the segment's box, 2 px wider for the flank's 5 x 5 dilation
        r0, r1 = max(box[0].start - 2, 0), min(box[0].stop + 2, H)
        c0, c1 = max(box[1].start - 2, 0), min(box[1].stop + 2, W)
        rel_b, lab_b = rel[r0:r1, c0:c1], lab[r0:r1, c0:c1]
        seg = (markers[r0:r1, c0:c1] == m) & mask[r0:r1, c0:c1]
        if not seg.any():
            continue
        peak = float(rel_b[seg].max())
        # the core above half the peak: the obstacle without the sand mound it may sit in
        core = seg & (rel_b >= 0.5 * peak)
        area = core.sum() * mmpx**2
        if area < cfg.obstacle_min_area_mm2 * 0.5:
            continue
        ys, xs = np.nonzero(core)
        if peak < cfg.ridge_relief * math.sqrt(area / math.pi) and _elongation(xs, ys) > cfg.ridge_elongation:
            continue
        # of a wall ridge, only the segments whose core stands clear of the wall strip are read
        on_ridge = bool(ridge[lab_b[seg]].any())
        if on_ridge and _touches_strip((r0 + ys.min(), r0 + ys.max()), (c0 + xs.min(), c0 + xs.max()), (H, W), b):
            continue
        # no steep flank: sand (pixels taller than any obstacle never reach here: they count as body)
        flank = grad[r0:r1, c0:c1][cv2.dilate(core.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0]
        if (flank >= cfg.flank_slope).mean() < cfg.flank_fraction \
                or np.percentile(flank, 90) < (cfg.flank_slope if on_ridge else cfg.flank_p90_slope):
            continue
        w = rel_b[ys, xs].astype(np.float64)
        x_mm, y_mm = grid.to_mm(c0 + np.average(xs, weights=w), r0 + np.average(ys, weights=w))
        found.append((float(area), float(x_mm), float(y_mm)))
    found.sort(reverse=True)
    return [(x, y) for _, x, y in found[: cfg.max_obstacles]]


VISION_PX = 200  # grid the pose reader works on (3 mm/px): finer costs time, coarser accuracy


def poses_from_height(height_mm: np.ndarray, mm_per_px: float, cfg: VisionConfig = VisionConfig()) -> dict:
    """The predictors' pose callable: a (H, W) height map (mm) at ``mm_per_px`` -> ``{"obstacles":
    [(x, y), ...], "robot": (x, y, phi) | None}`` (tank mm, rad). Maps are resampled to the
    vision grid first, so images at any dataset resolution are read the same way."""
    h = np.asarray(height_mm, np.float32)
    tank = (h.shape[1] * mm_per_px, h.shape[0] * mm_per_px)
    grid = TankGrid(VISION_PX, tank)
    if h.shape != grid.shape:
        interp = cv2.INTER_AREA if h.shape[0] > grid.shape[0] else cv2.INTER_LINEAR
        h = cv2.resize(h, (grid.shape[1], grid.shape[0]), interpolation=interp)
    st = detect(h, grid, cfg)
    return {"obstacles": list(st.obstacles), "robot": st.robot}
