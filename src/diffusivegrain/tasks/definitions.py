"""The paper's three tasks (Sec. 5.3, Fig. 5) and the out-of-distribution one: goals, costs, scores.

- manipulation: bring the obstacles below a target line y = ``line_y_mm`` (down-slope of it), near
  the robot; an obstacle within ``line_tolerance_mm`` above it counts as below. The planner's target
  d_o,i of an obstacle is its projection onto y = line + ``line_aim_mm`` (inside that band) while it
  is above it and the obstacle itself once below, so its cost ends where success is sure and the
  planner turns to the obstacles and the walking still to do. The manipulation MAE is the mean
  height of the obstacles above the line itself.
- locomotion: bring the robot's centre into the target square (centre ``target_xy_mm``, half side
  ``target_half_mm``); the MAE is the robot-to-centre distance.
- loco_manipulation: both at once; its MAE is the mean of the two parts (both are reported).
Success needs every part within its threshold, and, where obstacles are to be moved, as many tracked
obstacles as the trial placed (``placed``: an obstacle the vision never found cannot be confirmed at
its target; the operator of the real rig knows how many they put down). Every method is scored by
the same function.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..capture.task_layouts import TASKS
from ..planning.costs import CostWeights, line_targets, loco_manipulation_cost, locomotion_cost, manipulation_cost
from ..worldmodels import SystemState


@dataclass(frozen=True)
class Task:
    kind: str  # one of TASKS
    weights: CostWeights
    target_xy_mm: tuple[float, float] | None = None
    target_half_mm: float = 30.0
    line_y_mm: float | None = None
    line_tolerance_mm: float = 10.0  # an obstacle counts as below the line within this
    line_aim_mm: float = 0.0  # the planner's obstacle targets lie this far above the line (<= line_tolerance_mm)
    missing_robot_cost: float = 1.0e3  # a prediction without a visible robot (lost, flipped)
    placed: int = 0  # obstacles the trial placed (0: not known)

    def __post_init__(self) -> None:
        if self.kind not in TASKS:
            raise ValueError(f"task kind must be one of {TASKS}, got {self.kind!r}")
        if self.kind != "manipulation" and self.target_xy_mm is None:
            raise ValueError(f"task {self.kind}: needs target_xy_mm")
        if self.kind != "locomotion" and self.line_y_mm is None:
            raise ValueError(f"task {self.kind}: needs line_y_mm")
        if not 0.0 <= self.line_aim_mm <= self.line_tolerance_mm:
            raise ValueError(f"task {self.kind}: line_aim_mm must lie in [0, line_tolerance_mm], "
                             f"got {self.line_aim_mm} and {self.line_tolerance_mm}")

    @property
    def moves_obstacles(self) -> bool:
        return self.kind != "locomotion"

    def cost(self, states: Sequence[SystemState]) -> np.ndarray:
        """The task's cost of each state (batched; obstacles padded and masked)."""
        n = max([len(s.obstacles) for s in states] + [1])
        robot = np.zeros((len(states), 3))
        obst = np.zeros((len(states), n, 2))
        mask = np.zeros((len(states), n), bool)
        seen = np.ones(len(states), bool)
        for i, s in enumerate(states):
            if s.robot is None:
                seen[i] = False
            else:
                robot[i] = s.robot
            obst[i, :len(s.obstacles)] = s.obstacles
            mask[i, :len(s.obstacles)] = True
        w = self.weights
        if self.kind == "locomotion":
            c = locomotion_cost(robot, obst, mask, self.target_xy_mm, w)
        else:
            aims = line_targets(obst, self.line_y_mm + self.line_aim_mm)
            c = (manipulation_cost(robot, obst, mask, aims, w) if self.kind == "manipulation"
                 else loco_manipulation_cost(robot, obst, mask, self.target_xy_mm, aims, w))
        return np.where(seen, c, self.missing_robot_cost)

    def score(self, robot, obstacles) -> dict:
        """Errors (cm) and success of one final state: ``robot_cm`` (locomotion part),
        ``obstacle_cm`` (manipulation part), ``mae_cm`` (the task's MAE) and ``success``."""
        out: dict = {}
        ok = True
        if self.kind != "manipulation":
            if robot is None:
                out["robot_cm"], ok = float("nan"), False
            else:
                d = np.asarray(robot[:2], float) - np.asarray(self.target_xy_mm, float)
                out["robot_cm"] = float(np.hypot(*d)) / 10.0
                ok &= bool(np.all(np.abs(d) <= self.target_half_mm))
        if self.kind != "locomotion":
            o = np.asarray(obstacles, float).reshape(-1, 2)
            above = np.maximum(o[:, 1] - self.line_y_mm, 0.0) if len(o) else np.zeros(0)
            out["obstacle_cm"] = float(above.mean()) / 10.0 if len(o) else float("nan")
            out["obstacles_unseen"] = max(self.placed - len(o), 0)
            ok &= bool(len(o) > 0 and np.all(above <= self.line_tolerance_mm) and not out["obstacles_unseen"])
        parts = [out[k] for k in ("robot_cm", "obstacle_cm") if k in out]
        out["mae_cm"] = float(np.mean(parts))
        out["success"] = bool(ok)
        return out
