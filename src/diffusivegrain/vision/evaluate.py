"""Image-derived poses against the simulator's ground truth (checking only, never labels).

``PoseErrors`` accumulates, per frame, obstacle centre errors (Hungarian matching within
``MATCH_MM``), misses with their reason and false detections, and the robot's position and heading
errors with the heading track's flags. Obstacles that touch another obstacle or sit next to a body
are tagged so they can be reported on their own.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..geometry import MANIPULATOR_LEG_OFFSETS_MM, ROBOT_LEG_OFFSETS_MM, body_to_tank, match, wrap_angle
from .poses import SceneState, VisionConfig
from .track import FLAG_NAMES, UNRESOLVED

MATCH_MM = 40.0  # a detection further than this from every true centre is a false detection
TOUCH_MM = 6.0  # surface gap under which two obstacles count as touching
NEAR_BODY_MM = 60.0  # true centre within this of the robot / manipulator legs counts as "next to it"
COVERED_MM = 10.0  # seen surface this far above an obstacle's true top: something lies on it


def _hard_flags(gt: dict, body_pts: list[tuple[float, float]]) -> tuple[list[bool], list[bool]]:
    """Per true obstacle: touching another obstacle; next to a body."""
    obs = gt.get("obstacles", [])
    touching = [any(math.hypot(o["x"] - p["x"], o["y"] - p["y"]) < o["radius"] + p["radius"] + TOUCH_MM
                    for m, p in enumerate(obs) if m != k) for k, o in enumerate(obs)]
    near = [any(math.hypot(o["x"] - bx, o["y"] - by) < NEAR_BODY_MM + o["radius"] for bx, by in body_pts)
            for o in obs]
    return touching, near


def body_points(gt: dict) -> list[tuple[float, float]]:
    """Points on the robot / manipulator (centre and legs) from a ground-truth record."""
    pts: list[tuple[float, float]] = []
    if gt.get("robot"):
        pose = gt["robot"]
        pts.append((pose[0], pose[1]))
        pts += [body_to_tank(pose, bx, by) for bx, by in ROBOT_LEG_OFFSETS_MM.values()]
    if gt.get("manipulator"):
        pose = gt["manipulator"]
        if pose[1] < 1000:  # parked beyond the view otherwise
            pts.append((pose[0], pose[1]))
            pts += [body_to_tank(pose, bx, by) for bx, by in MANIPULATOR_LEG_OFFSETS_MM.values()]
    return pts


MISS_REASONS = ("occluded", "below_threshold", "touching", "next_to_body", "other")


def _miss_reason(j: int, xy: tuple[float, float], state: SceneState, hard: dict[str, list[bool]],
                 mmpx: float, tank_y: float, peak_mm: float, top_mm: float | None = None) -> str:
    """Why true obstacle ``j`` was not detected: occluded (under the body's pixels, or next to a
    body with the surface seen over its centre more than ``COVERED_MM`` above its true top
    ``top_mm``: a leg resting on it), too low above the local sand to pass the detector's peak
    threshold, touching another obstacle, next to a body, or none of these."""
    c, r = int(xy[0] / mmpx), int((tank_y - xy[1]) / mmpx)
    pad = max(int(round(10.0 / mmpx)), 1)
    if state.body_mask is not None:
        win = state.body_mask[max(r - pad, 0):r + pad + 1, max(c - pad, 0):c + pad + 1]
        if win.any():
            return "occluded"
    if top_mm is not None and hard["near_body"][j] and state.rel is not None and state.sand_level is not None:
        seen = (state.rel + state.sand_level)[max(r - 1, 0):r + 2, max(c - 1, 0):c + 2]
        if seen.size and float(np.median(seen)) > top_mm + COVERED_MM:
            return "occluded"
    if state.rel is not None:
        win = state.rel[max(r - pad, 0):r + pad + 1, max(c - pad, 0):c + pad + 1]
        if win.size and float(win.max()) < peak_mm:
            return "below_threshold"
    if hard["touching"][j]:
        return "touching"
    if hard["near_body"][j]:
        return "next_to_body"
    return "other"


@dataclass
class PoseErrors:
    obstacle_mm: list[float] = field(default_factory=list)
    obstacle_hard_mm: list[float] = field(default_factory=list)  # touching or next to a body
    missed: dict = field(default_factory=lambda: {k: 0 for k in MISS_REASONS})
    false: int = 0
    n_true: int = 0
    count_exact: int = 0
    frames: int = 0
    robot_mm: list[float] = field(default_factory=list)
    heading_deg: list[float] = field(default_factory=list)
    robot_missed: int = 0
    robot_flags: dict = field(default_factory=lambda: {k: 0 for k in FLAG_NAMES.values()})
    worst: list[tuple[float, str]] = field(default_factory=list)  # (error mm, where)
    worst_heading: list[tuple[float, str]] = field(default_factory=list)  # (error deg, where)

    def add(self, state: SceneState, gt: dict, where: str = "", tank_mm: tuple[float, float] = (600.0, 600.0),
            border_mm: float = 0.0, flag: int | None = None, peak_mm: float = VisionConfig().obstacle_peak_mm) -> None:
        """Compare one frame. True obstacles out of the visible tank (beyond ``border_mm``) are skipped.
        ``flag``: the heading track's flag of this frame (vision.track)."""
        self.frames += 1
        obs = gt.get("obstacles", [])
        keep = [k for k, o in enumerate(obs)
                if border_mm <= o["x"] <= tank_mm[0] - border_mm and border_mm <= o["y"] <= tank_mm[1] - border_mm]
        true = [(obs[k]["x"], obs[k]["y"]) for k in keep]
        touching, near_body = _hard_flags(gt, body_points(gt))
        hard = {"touching": [touching[k] for k in keep], "near_body": [near_body[k] for k in keep]}
        m = match(state.obstacles, true, MATCH_MM)
        for _, j, d in m:
            self.obstacle_mm.append(d)
            if hard["touching"][j] or hard["near_body"][j]:
                self.obstacle_hard_mm.append(d)
            self.worst.append((d, where))
        self.n_true += len(true)
        hit = {j for _, j, _ in m}
        width = next((a.shape[1] for a in (state.rel, state.body_mask) if a is not None), None)
        mmpx = tank_mm[0] / width if width else 1.0
        for j, xy in enumerate(true):
            if j not in hit:
                o = obs[keep[j]]  # a hemisphere's top; a rock's (height ratio < 1) lies below it
                top = o["z_base"] + o["radius"] if "z_base" in o and "radius" in o else None
                self.missed[_miss_reason(j, xy, state, hard, mmpx, tank_mm[1], peak_mm, top)] += 1
        self.false += len(state.obstacles) - len(m)
        self.count_exact += int(len(state.obstacles) == len(true))
        if gt.get("robot") is not None and not gt.get("flipped", False):
            if flag is not None:
                self.robot_flags[FLAG_NAMES[flag]] += 1
            if state.robot is None:
                self.robot_missed += int(flag != UNRESOLVED)
            else:
                x, y, phi = gt["robot"]
                self.robot_mm.append(math.hypot(state.robot[0] - x, state.robot[1] - y))
                e = abs(math.degrees(wrap_angle(state.robot[2] - phi)))
                self.heading_deg.append(e)
                self.worst_heading.append((e, where))
        self.worst = sorted(self.worst, reverse=True)[:10]
        self.worst_heading = sorted(self.worst_heading, reverse=True)[:10]

    def merge(self, other: "PoseErrors") -> None:
        for k in ("obstacle_mm", "obstacle_hard_mm", "robot_mm", "heading_deg"):
            getattr(self, k).extend(getattr(other, k))
        for k in ("false", "n_true", "count_exact", "frames", "robot_missed"):
            setattr(self, k, getattr(self, k) + getattr(other, k))
        for k in ("missed", "robot_flags"):
            d = getattr(self, k)
            for r, v in getattr(other, k).items():
                d[r] += v
        self.worst = sorted(self.worst + other.worst, reverse=True)[:10]
        self.worst_heading = sorted(self.worst_heading + other.worst_heading, reverse=True)[:10]

    def summary(self) -> dict:
        """Strict-JSON summary: a quantity with nothing to measure is None, never NaN."""
        def q(v, p):
            return round(float(np.percentile(v, p)), 3) if v else None

        missed = sum(self.missed.values())
        missed_visible = missed - self.missed["occluded"]
        return {
            "frames": self.frames,
            "obstacles_true": self.n_true,
            "obstacle_median_mm": q(self.obstacle_mm, 50),
            "obstacle_p95_mm": q(self.obstacle_mm, 95),
            "obstacle_max_mm": q(self.obstacle_mm, 100),
            "obstacle_hard_n": len(self.obstacle_hard_mm),
            "obstacle_hard_median_mm": q(self.obstacle_hard_mm, 50),
            "obstacle_hard_p95_mm": q(self.obstacle_hard_mm, 95),
            "obstacle_missed": missed,
            "obstacle_missed_by_reason": dict(self.missed),
            "obstacle_missed_unoccluded_frac": round(missed_visible / self.n_true, 5) if self.n_true else None,
            "obstacle_false": self.false,
            "obstacle_false_per_true": round(self.false / self.n_true, 5) if self.n_true else None,
            "obstacle_false_per_frame": round(self.false / self.frames, 5) if self.frames else None,
            "count_exact_frac": round(self.count_exact / self.frames, 5) if self.frames else None,
            "robot_frames": len(self.robot_mm),
            "robot_missed": self.robot_missed,
            "robot_heading_flags": dict(self.robot_flags),
            "robot_median_mm": q(self.robot_mm, 50),
            "robot_p95_mm": q(self.robot_mm, 95),
            "heading_median_deg": q(self.heading_deg, 50),
            "heading_p95_deg": q(self.heading_deg, 95),
            "heading_max_deg": q(self.heading_deg, 100),
            "worst_obstacle": [[round(d, 2), w] for d, w in self.worst[:5]],
            "worst_heading": [[round(d, 2), w] for d, w in self.worst_heading[:5]],
        }


# goal: (summary key, upper bound, what it needs to be measured)
GOALS = {
    "obstacle_median_mm": (3.0, "obstacles"), "obstacle_p95_mm": (10.0, "obstacles"),
    "obstacle_missed_unoccluded_frac": (0.03, "obstacles"), "obstacle_false_per_true": (0.02, "obstacles"),
    "obstacle_false_per_frame": (0.02, "no_obstacles"),
    "robot_median_mm": (5.0, "robot"), "heading_p95_deg": (3.0, "robot"), "heading_max_deg": (10.0, "robot"),
}


def goals_met(summary: dict, has_robot: bool, has_obstacles: bool) -> dict[str, bool]:
    """The goals that apply to a dataset (with a robot; with real obstacles or without any);
    a goal whose value is missing is not met."""
    applies = {"robot": has_robot, "obstacles": has_obstacles, "no_obstacles": not has_obstacles}
    out = {}
    for k, (bound, needs) in GOALS.items():
        if applies[needs]:
            v = summary.get(k)
            out[k] = v is not None and v <= bound
    return out
