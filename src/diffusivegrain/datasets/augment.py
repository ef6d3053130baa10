"""Stage augment (paper Sec. 4.2): obstacles stamped into the robot dataset's depth, labels kept.

Each sample gets 1..5 hemispheres or rocks (OpenCV-drawn radial profiles) placed away from the
robot's pixels (both frames) and from all four legs' interaction regions. A stamp rests on the
local sand level, is embedded a few mm, has a sand skirt around it and the camera's noise on
top, and is max-blended into the height map. The same stamp goes into I_t and I_{t+1}: the
augmented next state is ``I_t' + (I_{t+1} - I_t)``, so the target change is the source's.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..config import validate_section
from ..vision.grid import TankGrid
from ..geometry import leg_hubs
from .action_image import ActionImageSpec, render_action
from .h5io import MAX_OBSTACLES, H5Writer, augmented_layout, open_h5, read_heights, source_fingerprint, temp_path


@dataclass(frozen=True)
class AugmentConfig:
    seed: int = 0
    n_min: int = 1
    n_max: int = 5
    radius_mm: tuple[float, float] = (20.0, 27.0)  # as the captured obstacles
    rock_fraction: float = 0.5
    clearance_mm: float = 25.0  # gap to the robot's pixels and the legs' paths
    wall_margin_mm: float = 45.0
    noise_mm: float = 0.6  # depth noise on the stamp (the camera's at ~600 mm)
    compression: str | None = "gzip1"

    @classmethod
    def from_params(cls, p: dict) -> "AugmentConfig":
        validate_section("augment", p)
        kw = {k: v for k, v in p.items() if k in cls.__dataclass_fields__}
        if "radius_mm" in kw:
            kw["radius_mm"] = tuple(float(x) for x in kw["radius_mm"])
        if kw.get("compression") in ("none", "None"):
            kw["compression"] = None
        cfg = cls(**kw)
        if cfg.n_max > MAX_OBSTACLES:
            raise ValueError(f"params: augment.n_max: at most {MAX_OBSTACLES} obstacles fit the HDF5 layout, got {cfg.n_max}")
        return cfg


def _keep_out(grid: TankGrid, masks: list[np.ndarray], pose, cfg: AugmentConfig) -> np.ndarray:
    """Pixels no obstacle may cover: robot pixels and every leg's path, grown by the clearance."""
    ko = np.zeros(grid.shape, np.uint8)
    for m in masks:
        ko |= m.astype(np.uint8)
    if pose is not None and np.all(np.isfinite(pose)):
        paths = render_action(grid, leg_hubs("robot", tuple(map(float, pose)), "AF"), float(pose[2]), ActionImageSpec())
        ko |= (paths.max(0) > 0).astype(np.uint8)
    r = max(int(math.ceil(cfg.clearance_mm / grid.mm_per_px)), 1)
    return cv2.dilate(ko, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))


def _profile(rng: np.random.Generator, kind: str, radius: float) -> tuple[np.ndarray, float]:
    """Radial limit r(theta)/radius at 64 angles and height ratio, like the simulator's obstacles."""
    th = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    if kind == "hemisphere":
        return np.ones(64), 1.0
    r = np.ones(64)
    for k in range(2, 7):
        r += rng.normal(0, 0.22 / k) * np.cos(k * th + rng.uniform(0, 2 * np.pi))
    return np.clip(r, 0.6, 1.4), float(rng.uniform(0.55, 0.95))


def stamp_obstacle(height: np.ndarray, grid: TankGrid, x: float, y: float, radius: float, shape: np.ndarray,
                   ratio: float, rng: np.random.Generator, noise_mm: float, embed_mm: float = 3.0):
    """Max-blend one obstacle into ``height`` (in place). Returns its centre of mass (x, y) in mm."""
    mmpx = grid.mm_per_px
    reach = radius * float(shape.max()) + 8.0
    c0, r0 = grid.to_px(x - reach, y + reach)
    c1, r1 = grid.to_px(x + reach, y - reach)
    h, w = height.shape
    j0, j1 = max(int(math.floor(c0)), 0), min(int(math.ceil(c1)) + 1, w)
    i0, i1 = max(int(math.floor(r0)), 0), min(int(math.ceil(r1)) + 1, h)
    X = ((np.arange(j0, j1) + 0.5) * mmpx)[None, :] - x
    Y = (grid.tank_mm[1] - (np.arange(i0, i1) + 0.5) * mmpx)[:, None] - y
    rho = np.hypot(X, Y)
    th = np.arctan2(Y, X) % (2 * np.pi)
    pos = th / (2 * np.pi) * len(shape)
    k0 = np.floor(pos).astype(int) % len(shape)
    f = pos - np.floor(pos)
    lim = radius * ((1 - f) * shape[k0] + f * shape[(k0 + 1) % len(shape)])
    u = np.clip(rho / lim, 0, 1)
    sub = height[i0:i1, j0:j1]
    ring = (rho > lim + 4.0) & (rho < lim + 8.0)
    base = float(np.median(sub[ring])) if ring.any() else float(np.median(sub))
    top = radius * ratio * np.sqrt(np.clip(1 - u * u, 0, None)) - embed_mm
    body = np.where(rho < lim, base + top, -1e9)
    # sand skirt: a few mm of sand leaning on the obstacle, fading out over 6 mm
    skirt = base + 2.0 * np.clip(1 - (rho - lim) / 6.0, 0, 1)
    stamp = np.maximum(body, np.where(rho >= lim, skirt, -1e9)).astype(np.float32)
    stamp += (rng.standard_normal(stamp.shape) * noise_mm * (rho < lim)).astype(np.float32)
    # anti-aliased rim: blur the stamp where it meets the sand
    k = max(int(round(1.5 / mmpx)) * 2 + 1, 3)
    stamp = np.where(stamp > -1e8, stamp, sub).astype(np.float32)
    stamp = cv2.GaussianBlur(stamp, (k, k), 0) if k > 1 and min(stamp.shape) >= k else stamp
    np.maximum(sub, stamp, out=sub)
    added = np.clip(body - base, 0, None) * (rho < lim)
    if added.sum() <= 0:
        return x, y
    return (float(x + (added * X).sum() / added.sum()), float(y + (added * Y).sum() / added.sum()))


def augment_sample(state: np.ndarray, next_state: np.ndarray, masks: list[np.ndarray], pose,
                   grid: TankGrid, cfg: AugmentConfig, rng: np.random.Generator):
    """-> (augmented I_t, augmented I_{t+1}, list of (x, y, radius, kind))."""
    ko = _keep_out(grid, masks, pose, cfg)
    n = int(rng.integers(cfg.n_min, cfg.n_max + 1))
    placed: list[tuple[float, float, float, str]] = []
    aug = state.copy()
    centres = []
    tx, ty = grid.tank_mm
    mmpx = grid.mm_per_px
    for _ in range(200 * n):
        if len(placed) == n:
            break
        r = float(rng.uniform(*cfg.radius_mm))
        kind = "rock" if rng.random() < cfg.rock_fraction else "hemisphere"
        shape, ratio = _profile(rng, kind, r)
        rmax = r * float(shape.max())
        m = cfg.wall_margin_mm + rmax
        x, y = float(rng.uniform(m, tx - m)), float(rng.uniform(m, ty - m))
        if any(math.hypot(x - px, y - py) < rmax + pr + 6.0 for px, py, pr, _ in placed):
            continue
        c, rr = grid.to_px(x, y)
        rad = int(math.ceil(rmax / mmpx)) + 1
        win = ko[max(int(rr) - rad, 0):int(rr) + rad + 1, max(int(c) - rad, 0):int(c) + rad + 1]
        yy, xx = np.mgrid[0:win.shape[0], 0:win.shape[1]]
        cy0, cx0 = int(rr) - max(int(rr) - rad, 0), int(c) - max(int(c) - rad, 0)
        if (win[(yy - cy0) ** 2 + (xx - cx0) ** 2 <= rad * rad] > 0).any():
            continue
        centres.append(stamp_obstacle(aug, grid, x, y, r, shape, ratio, rng, cfg.noise_mm))
        placed.append((x, y, rmax, kind))
    delta = next_state - state
    return aug, aug + delta, [(cx, cy, p[2], p[3]) for (cx, cy), p in zip(centres, placed)]


def augment_file(source: str | Path, out: str | Path, cfg: AugmentConfig) -> dict:
    """robot.h5 -> robot_augmented.h5: per sample, a reference to the source sample and the stamps'
    added height (int16 steps, zero away from the obstacles), not a second copy of its frames.
    ``augmented_from`` holds the source's path relative to the file; read it with SampleReader."""
    source, out = Path(source), Path(out)
    with open_h5(source) as f:
        shape = tuple(int(v) for v in f.attrs["resolution"])
        grid = TankGrid(shape[1], tuple(map(float, f.attrs["tank_mm"])))
        n = f["samples/action_id"].shape[0]
        writer = None
        ok = False
        counts = []
        try:
            writer = H5Writer(out, shape, cfg.compression, layout=augmented_layout)
            S = {k: f[f"samples/{k}"] for k in ("state_frame", "next_frame")}
            F = {k: f[f"frames/{k}"] for k in ("robot_mask", "robot")}
            for i in range(n):
                a, b = int(S["state_frame"][i]), int(S["next_frame"][i])
                s_mm, n_mm = read_heights(f, a), read_heights(f, b)
                ma, mb = F["robot_mask"][a], F["robot_mask"][b]
                rng = np.random.default_rng([cfg.seed, i])
                aug_s, _, obs = augment_sample(s_mm, n_mm, [ma, mb], F["robot"][a], grid, cfg, rng)
                counts.append(len(obs))
                ob = np.full((1, MAX_OBSTACLES, 2), np.nan, np.float32)
                for k, (x, y, _, _) in enumerate(obs):
                    ob[0, k] = (x, y)
                writer.add_samples({"source_sample": np.array([i]), "stamp_mm": (aug_s - s_mm)[None],
                                    "obstacles": ob, "n_obstacles": np.array([len(obs)])})
            trials = [{"trial_id": t.decode(), "protocol": p.decode(), "split": s.decode(), "sha256": h.decode()}
                      for t, p, s, h in zip(f["trials/trial_id"][()], f["trials/protocol"][()],
                                            f["trials/split"][()], f["trials/sha256"][()])]
            splits = {k: f[f"splits/{k}"][()] for k in ("train", "val", "test")}
            attrs = {k: f.attrs[k] for k in f.attrs}
            attrs.update({"dataset": "robot_augmented", "n_frames": 0, "n_samples": writer.n_samples,
                          "augmented_from": os.path.relpath(source.resolve(), out.resolve().parent), "source_fingerprint": source_fingerprint(f),
                          "augment": json.dumps({k: v for k, v in cfg.__dict__.items()}, sort_keys=True),
                          "augment_note": "samples/stamp: height added to both I_t and I_t+1 of source sample "
                                          "samples/source_sample; samples/obstacles: the inserted centres of mass; "
                                          "robot poses, masks, actions and targets are the source's"})
            writer.finish(trials, splits, attrs)
            ok = True
        finally:
            if writer is not None:
                writer.close(commit=ok)
            else:  # interrupted before the writer was bound
                temp_path(out).unlink(missing_ok=True)
    c = np.asarray(counts)
    return {"n_samples": int(n), "obstacles_mean": float(c.mean()) if n else 0.0,
            "obstacles_min": int(c.min()) if n else 0, "obstacles_max": int(c.max()) if n else 0}
