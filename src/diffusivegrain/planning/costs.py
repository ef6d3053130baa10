"""The paper's planning costs (Sec. "Cost Functions for Different Modes", appendix), vectorised.

Every function takes a batch of candidate states: robot poses ``(B, 3)`` (x, y mm; phi rad) and
obstacle centres ``(B, N, 2)`` mm with a validity mask ``(B, N)`` (fewer than N obstacles seen),
and returns ``(B,)`` costs. Lengths enter the costs in ``length_unit_mm`` units (cm by default, the
unit of the paper's MAE), so the paper's weights balance terms of the size they had there.

- locomotion        C_l  = w1 C_rt + w2 C_rs
- manipulation      C_m  = w3 sum_i ||o_i - d_o,i|| + w4 C_rs
- loco-manipulation C_lo = w5 C_l + w6 C_m
- C_rt = ||x_p - d_r||;  C_rs = sum_i AngFactor(D_i) / ||x_p - o_i||, D_i = atan2(o_y - y, o_x - x) - phi
  (wrapped), AngFactor(D) = exp(alpha (beta - |D|)) for |D| <= beta, else 1.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ..geometry import wrap_angle


@dataclass(frozen=True)
class CostWeights:
    w1: float = 0.6
    w2: float = 0.4
    w3: float = 0.8
    w4: float = 0.2
    w5: float = 0.4
    w6: float = 0.6
    alpha: float = 4.0
    beta_rad: float = np.pi / 4
    length_unit_mm: float = 10.0
    min_distance_mm: float = 1.0  # C_rs's 1/d is capped here (an obstacle under the robot's centre)

    @classmethod
    def from_params(cls, p: dict) -> "CostWeights":
        known = {f.name for f in fields(cls)}
        unknown = set(p) - known
        if unknown:
            raise ValueError(f"params: planning.costs: unknown key(s) {sorted(unknown)}; known: {sorted(known)}")
        bad = [k for k, v in p.items() if not isinstance(v, (int, float)) or isinstance(v, bool)]
        if bad:
            raise ValueError(f"params: planning.costs.{bad[0]} must be a number, got {p[bad[0]]!r}")
        w = cls(**{k: float(v) for k, v in p.items()})
        if w.length_unit_mm <= 0 or w.min_distance_mm <= 0:
            raise ValueError("params: planning.costs.length_unit_mm and min_distance_mm must be > 0")
        return w


def _batch(robot, obstacles, mask):
    robot = np.asarray(robot, float).reshape(-1, 3)
    obstacles = np.asarray(obstacles, float).reshape(robot.shape[0], -1, 2)
    mask = np.ones(obstacles.shape[:2], bool) if mask is None else np.asarray(mask, bool).reshape(obstacles.shape[:2])
    return robot, obstacles, mask


def ang_factor(delta, w: CostWeights) -> np.ndarray:
    """exp(alpha (beta - |D|)) inside the danger cone |D| <= beta, 1 outside."""
    a = np.abs(wrap_angle(np.asarray(delta, float)))
    return np.where(a <= w.beta_rad, np.exp(w.alpha * (w.beta_rad - a)), 1.0)


def target_cost(robot, target_xy, w: CostWeights) -> np.ndarray:
    """C_rt: robot-to-target distance, in length units."""
    robot = np.asarray(robot, float).reshape(-1, 3)
    return np.linalg.norm(robot[:, :2] - np.asarray(target_xy, float).reshape(-1, 2), axis=1) / w.length_unit_mm


def risk_cost(robot, obstacles, mask, w: CostWeights) -> np.ndarray:
    """C_rs: obstacles close to the robot and in front of it (within beta of its heading) cost most."""
    robot, obstacles, mask = _batch(robot, obstacles, mask)
    d = obstacles - robot[:, None, :2]
    dist = np.maximum(np.linalg.norm(d, axis=2), w.min_distance_mm) / w.length_unit_mm
    delta = np.arctan2(d[..., 1], d[..., 0]) - robot[:, None, 2]
    return np.where(mask, ang_factor(delta, w) / dist, 0.0).sum(axis=1)


def line_targets(obstacles, line_y_mm: float) -> np.ndarray:
    """Manipulation targets d_o,i: an obstacle's projection onto the line y = line_y while it is
    above (up-slope of) it, the obstacle itself once below, so ||o_i - d_o,i|| is its height above."""
    o = np.asarray(obstacles, float)
    return np.stack([o[..., 0], np.minimum(o[..., 1], line_y_mm)], axis=-1)


def manipulation_cost(robot, obstacles, mask, obstacle_targets, w: CostWeights) -> np.ndarray:
    robot, obstacles, mask = _batch(robot, obstacles, mask)
    gap = np.linalg.norm(obstacles - np.asarray(obstacle_targets, float).reshape(obstacles.shape), axis=2)
    placement = np.where(mask, gap, 0.0).sum(axis=1) / w.length_unit_mm
    return w.w3 * placement + w.w4 * risk_cost(robot, obstacles, mask, w)


def locomotion_cost(robot, obstacles, mask, target_xy, w: CostWeights) -> np.ndarray:
    return w.w1 * target_cost(robot, target_xy, w) + w.w2 * risk_cost(robot, obstacles, mask, w)


def loco_manipulation_cost(robot, obstacles, mask, target_xy, obstacle_targets, w: CostWeights) -> np.ndarray:
    return (w.w5 * locomotion_cost(robot, obstacles, mask, target_xy, w)
            + w.w6 * manipulation_cost(robot, obstacles, mask, obstacle_targets, w))
