"""Image-derived poses against the simulator's ground truth (checking only, never labels).

``PoseErrors`` accumulates, per frame, obstacle centre errors (Hungarian matching within
``match_mm``), misses and false detections, and the robot's position and heading errors. Obstacles
that touch another obstacle or sit next to a body are tagged so they can be reported on their own.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..geometry import MANIPULATOR_LEG_OFFSETS_MM, ROBOT_LEG_OFFSETS_MM, body_to_tank, match, wrap_angle
from .poses import SceneState

MATCH_MM = 40.0  # a detection further than this from every true centre is a false detection
TOUCH_MM = 6.0  # surface gap under which two obstacles count as touching
NEAR_BODY_MM = 60.0  # true centre within this of the robot / manipulator legs counts as "next to it"


def _hard_flags(gt: dict, body_pts: list[tuple[float, float]]) -> list[bool]:
    obs = gt.get("obstacles", [])
    flags = []
    for k, o in enumerate(obs):
        hard = any(
            math.hypot(o["x"] - p["x"], o["y"] - p["y"]) < o["radius"] + p["radius"] + TOUCH_MM
            for m, p in enumerate(obs) if m != k
        )
        hard |= any(math.hypot(o["x"] - bx, o["y"] - by) < NEAR_BODY_MM + o["radius"] for bx, by in body_pts)
        flags.append(hard)
    return flags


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


@dataclass
class PoseErrors:
    obstacle_mm: list[float] = field(default_factory=list)
    obstacle_hard_mm: list[float] = field(default_factory=list)  # touching or next to a body
    missed: int = 0
    missed_occluded: int = 0  # of the missed: true centre under the robot / manipulator pixels
    false: int = 0
    n_true: int = 0
    count_exact: int = 0
    frames: int = 0
    robot_mm: list[float] = field(default_factory=list)
    heading_deg: list[float] = field(default_factory=list)
    robot_missed: int = 0
    worst: list[tuple[float, str]] = field(default_factory=list)  # (error mm, where)

    def add(self, state: SceneState, gt: dict, where: str = "", tank_mm: tuple[float, float] = (600.0, 600.0),
            border_mm: float = 0.0) -> None:
        """Compare one frame. True obstacles out of the visible tank (beyond ``border_mm``) are skipped."""
        self.frames += 1
        obs = gt.get("obstacles", [])
        keep = [k for k, o in enumerate(obs)
                if border_mm <= o["x"] <= tank_mm[0] - border_mm and border_mm <= o["y"] <= tank_mm[1] - border_mm]
        true = [(obs[k]["x"], obs[k]["y"]) for k in keep]
        hard_all = _hard_flags(gt, body_points(gt))
        hard = [hard_all[k] for k in keep]
        m = match(state.obstacles, true, MATCH_MM)
        for _, j, d in m:
            self.obstacle_mm.append(d)
            if hard[j]:
                self.obstacle_hard_mm.append(d)
            self.worst.append((d, where))
        self.n_true += len(true)
        self.missed += len(true) - len(m)
        if state.body_mask is not None and state.body_mask.any():
            hit = {j for _, j, _ in m}
            H, W = state.body_mask.shape
            mmpx = tank_mm[0] / W
            pad = max(int(round(10.0 / mmpx)), 1)
            for j, (x, y) in enumerate(true):
                if j in hit:
                    continue
                c, r = int(x / mmpx), int((tank_mm[1] - y) / mmpx)
                win = state.body_mask[max(r - pad, 0):r + pad + 1, max(c - pad, 0):c + pad + 1]
                self.missed_occluded += int(win.any())
        self.false += len(state.obstacles) - len(m)
        self.count_exact += int(len(state.obstacles) == len(true))
        if gt.get("robot") is not None and not gt.get("flipped", False):
            if state.robot is None:
                self.robot_missed += 1
            else:
                x, y, phi = gt["robot"]
                self.robot_mm.append(math.hypot(state.robot[0] - x, state.robot[1] - y))
                self.heading_deg.append(abs(math.degrees(wrap_angle(state.robot[2] - phi))))
        self.worst = sorted(self.worst, reverse=True)[:10]

    def merge(self, other: "PoseErrors") -> None:
        for k in ("obstacle_mm", "obstacle_hard_mm", "robot_mm", "heading_deg"):
            getattr(self, k).extend(getattr(other, k))
        for k in ("missed", "missed_occluded", "false", "n_true", "count_exact", "frames", "robot_missed"):
            setattr(self, k, getattr(self, k) + getattr(other, k))
        self.worst = sorted(self.worst + other.worst, reverse=True)[:10]

    def summary(self) -> dict[str, float]:
        def q(v, p):
            return float(np.percentile(v, p)) if v else float("nan")

        return {
            "frames": self.frames,
            "obstacles_true": self.n_true,
            "obstacle_median_mm": q(self.obstacle_mm, 50),
            "obstacle_p95_mm": q(self.obstacle_mm, 95),
            "obstacle_max_mm": q(self.obstacle_mm, 100),
            "obstacle_hard_n": len(self.obstacle_hard_mm),
            "obstacle_hard_median_mm": q(self.obstacle_hard_mm, 50),
            "obstacle_hard_p95_mm": q(self.obstacle_hard_mm, 95),
            "obstacle_missed": self.missed,
            "obstacle_missed_occluded": self.missed_occluded,
            "obstacle_false": self.false,
            "count_exact_frac": self.count_exact / self.frames if self.frames else float("nan"),
            "robot_frames": len(self.robot_mm),
            "robot_missed": self.robot_missed,
            "robot_median_mm": q(self.robot_mm, 50),
            "robot_p95_mm": q(self.robot_mm, 95),
            "heading_median_deg": q(self.heading_deg, 50),
            "heading_p95_deg": q(self.heading_deg, 95),
            "heading_max_deg": q(self.heading_deg, 100),
        }


GOALS = {"obstacle_median_mm": 3.0, "obstacle_p95_mm": 10.0, "robot_median_mm": 5.0, "heading_p95_deg": 3.0}


def goals_met(summary: dict[str, float]) -> dict[str, bool]:
    """The issue's goals; NaN (nothing to measure) counts as met."""
    return {k: not (summary.get(k, float("nan")) > v) for k, v in GOALS.items()}
