"""Seeded initial conditions of the policy trials: every method sees the same ones (paired).

Robot start: x ~ U(230, 370) mm, y ~ U(110, 150) mm, heading up-slope +- U(0, 20) deg.
- manipulation: 4 obstacles within 0.11 m either side of the robot, 4-15 cm above (up-slope of) the
  target line y = start_y + ``line_ahead_mm``, where the legs' avalanches reach them.
- locomotion: the target square's centre 11-17 cm up-slope and up to 8 cm sideways of the start;
  2 obstacles as hazards, at least 7 cm from the straight path and the target.
- loco_manipulation: the manipulation layout, and a target square 6-10 cm to one side of the start
  and up to 4 cm up-slope, so the robot must turn and walk while it excavates.
Out-of-distribution: loco_manipulation with irregular rocks, on each slope of ``ood.slopes_deg``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..capture.protocols import TrialSpec, _random_obstacles
from ..planning.costs import CostWeights
from ..rig.base import TrialSetup
from .definitions import TASKS, Task


@dataclass(frozen=True)
class PolicyTrial:
    spec: TrialSpec
    task: Task


def task_from_labels(labels: dict, weights: CostWeights, line_tolerance_mm: float) -> Task:
    """The task a recorded rollout was run on (its trial labels), to re-score it."""
    return Task(labels["task"], weights, tuple(labels["target_xy_mm"]) if labels.get("target_xy_mm") else None,
                float(labels.get("target_half_mm", 30.0)), labels.get("line_y_mm"), line_tolerance_mm)


def policy_trials(task: str, n: int, seed: int, slope_deg: float, method: str, p: dict, weights: CostWeights,
                  obstacle_kind: str = "hemisphere", protocol: str | None = None,
                  model_digest: str = "") -> list[PolicyTrial]:
    """``n`` trials of ``task``; the setup depends on (seed, task, index) only, not on ``method``.
    ``model_digest`` (the world-model file's hash) is part of the trial id, so a rollout recorded with
    another model is never taken for this one's."""
    if task not in TASKS:
        raise ValueError(f"params: policy task must be one of {TASKS}, got {task!r}")
    half = float(p["target_half_mm"])
    ahead = float(p["line_ahead_mm"])
    tol = float(p["line_tolerance_mm"])
    out = []
    for i in range(n):
        rng = np.random.default_rng([seed, TASKS.index(task), i])
        start = (float(rng.uniform(230, 370)), float(rng.uniform(110, 150)))
        orient = float(rng.uniform(-20, 20))
        target = line = None
        if task == "locomotion":
            target = (start[0] + float(rng.uniform(-80, 80)), start[1] + float(rng.uniform(110, 170)))
            path = [(start[0] + f * (target[0] - start[0]), start[1] + f * (target[1] - start[1]), 70.0)
                    for f in np.linspace(0, 1, 8)]
            obstacles = _random_obstacles(rng, 2, 2, obstacle_kind, (20.0, 25.0), (60, 540, start[1] + 60, 540),
                                          path + [(target[0], target[1], 80.0)])
        else:
            line = start[1] + ahead
            region = (max(40.0, start[0] - 110), min(560.0, start[0] + 110), line + 40, line + 150)
            obstacles = _random_obstacles(rng, 4, 4, obstacle_kind, (20.0, 25.0), region, [])
            if task == "loco_manipulation":
                side = float(rng.choice([-1.0, 1.0]))
                target = (start[0] + side * float(rng.uniform(60, 100)), start[1] + float(rng.uniform(0, 40)))
        labels = {"task": task, "method": method, "target_xy_mm": None if target is None else [round(v, 3) for v in target],
                  "target_half_mm": half, "line_y_mm": None if line is None else round(line, 3),
                  "slope_deg": slope_deg, "obstacle_kind": obstacle_kind, "model": model_digest}
        setup = TrialSetup("robot", slope_deg, obstacles, orient, start, int(rng.integers(0, 2**31 - 1)),
                           notes=_notes(task, target, half, line))
        spec = TrialSpec(protocol or task, i, seed, setup, (), labels, stop_on=("flip", "out_of_tank"))
        out.append(PolicyTrial(spec, Task(task, weights, target, half, line, tol)))
    return out


def _notes(task, target, half, line) -> str:
    parts = [f"task {task}"]
    if target is not None:
        parts.append(f"target square {2 * half:.0f} mm wide at x={target[0]:.1f} y={target[1]:.1f} mm")
    if line is not None:
        parts.append(f"target line y={line:.1f} mm")
    return "; ".join(parts)
