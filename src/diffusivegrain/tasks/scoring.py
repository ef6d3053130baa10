"""Score a recorded rollout from its images (as on the real rig), with the simulator's truth beside.

Success, MAE, flips and stalls come from the vision module's reading of the recorded frames (the
settled frame before the first action and after every action); ``gt_*`` fields are the same scores
from the simulator's ground truth, a check only. Each record also says why the trial ended
(``stop_reason``) and, where the upper bound planned beside the method on the same states, whether
the method's first action was the upper bound's at each step (``agrees_with_upper_bound``).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..planning.costs import CostWeights
from ..raw import RawTrial
from ..rig.base import DepthFrame
from .closed_loop import Limits, Observer, image_events
from .trials import task_from_labels

FAILURES = ("flip", "stall", "out_of_tank")


STOP_REASONS = ("success", "flip", "stall", "out_of_tank", "step_limit", "no_improvement")


def stop_reason(steps: list[dict], failure: str | None, success: bool, limits: Limits) -> str:
    """Why the trial ended, in the closed loop's order: a failure read from the images, success, the
    step limit, a failure the rig reported, else the planner stopped (GRAIN: no action lowers the cost)."""
    if failure is not None:
        return failure
    if success:
        return "success"
    if len(steps) >= limits.max_steps:
        return "step_limit"
    last = steps[-1]["events"] if steps else []
    for e in last:
        if e.split(":")[0] in FAILURES:
            return e.split(":")[0]
    return "no_improvement"


def score_rollout(path: str | Path, weights: CostWeights, limits: Limits, line_tolerance_mm: float) -> dict:
    trial = RawTrial(path)
    labels = trial.meta["labels"]
    task = task_from_labels(labels, weights, line_tolerance_mm, placed=len(trial.meta["setup"].get("obstacles") or ()))
    frames = [trial.steps[0]["frame_before"]] if trial.steps else [0]
    frames += [s["frame_after"] for s in trial.steps]
    observe = Observer()
    robots, failure, state = [], None, None
    for k, i in enumerate(frames):
        state = observe(DepthFrame(trial.frame(i), trial.frames[i]["timestamp"], i), trial.calibration)
        robots.append(state.robot)
        ev = image_events(robots, limits, [st["action"] for st in trial.steps[:k]])
        if ev and failure is None:
            failure = ev[0]
    s = task.score(state.robot, state.obstacles)
    plans = [st["plan"] for st in trial.steps if "plan" in st]
    agree = [p["action"] == p["reference"]["action"] for p in plans if "reference" in p]
    rec = {"trial_id": trial.trial_id, "task": labels["task"], "method": labels["method"], "index": trial.meta["index"],
           "slope_deg": trial.meta["slope_deg"], "steps": len(trial.steps), "failure": failure,
           "success": bool(s["success"] and failure is None), "mae_cm": s["mae_cm"],
           "robot_cm": s.get("robot_cm"), "obstacle_cm": s.get("obstacle_cm"), "obstacles_unseen": s.get("obstacles_unseen", 0),
           "final_cost": float(task.cost([state])[0]),
           "plan_seconds": [st["plan"]["seconds"] for st in trial.steps if "plan" in st],
           "model_steps": [st["plan"]["model_steps"] for st in trial.steps if "plan" in st],
           "rig_events": sorted({e for st in trial.steps for e in st["events"] if e.split(":")[0] in FAILURES}),
           "stop_reason": stop_reason(trial.steps, failure, bool(s["success"]), limits),
           "upper_bound_actions": [p["reference"]["action"] for p in plans if "reference" in p] or None,
           "agrees_with_upper_bound": agree or None,
           "agreement": float(np.mean(agree)) if agree else None}
    gt = {r["frame"]: r for r in trial.ground_truth}
    last = gt.get(frames[-1])
    if last is not None:
        robot = None if last.get("flipped") or last["robot"] is None else last["robot"]
        obst = np.array([[o["x"], o["y"]] for o in last["obstacles"]], float).reshape(-1, 2)
        g = task.score(robot, obst)
        rec.update({"gt_success": bool(g["success"] and not last.get("flipped")), "gt_mae_cm": g["mae_cm"],
                    "gt_robot_cm": g.get("robot_cm"), "gt_obstacle_cm": g.get("obstacle_cm"),
                    "gt_flipped": bool(last.get("flipped"))})
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in rec.items()}
