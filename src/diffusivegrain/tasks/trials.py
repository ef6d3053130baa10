"""The policy trials: every method sees the same seeded initial conditions (paired), drawn by
:func:`diffusivegrain.capture.task_layouts.task_layout` from ``policy.geometry``.
Out-of-distribution: loco_manipulation with irregular rocks, on each slope of ``ood.slopes_deg``.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..capture.protocols import TrialSpec
from ..capture.task_layouts import target_half, task_layout
from ..planning.costs import CostWeights
from .definitions import Task


@dataclass(frozen=True)
class PolicyTrial:
    spec: TrialSpec
    task: Task


def task_from_labels(labels: dict, weights: CostWeights, line_tolerance_mm: float, placed: int = 0) -> Task:
    """The task a recorded rollout was run on (its trial labels; ``placed``: the obstacles its setup
    placed), to re-score it."""
    return Task(labels["task"], weights, tuple(labels["target_xy_mm"]) if labels.get("target_xy_mm") else None,
                float(labels.get("target_half_mm") or 0.0), labels.get("line_y_mm"), line_tolerance_mm,
                line_aim_mm=min(float(labels.get("line_aim_mm", 0.0)), line_tolerance_mm), placed=placed)


def policy_trials(task: str, n: int, seed: int, slope_deg: float, method: str, p: dict, weights: CostWeights,
                  obstacle_kind: str = "hemisphere", protocol: str | None = None,
                  model_digest: str = "") -> list[PolicyTrial]:
    """``n`` trials of ``task``; the setup depends on (seed, task, index) and the geometry only, not
    on ``method``. ``model_digest`` (the world-model file's hash) is part of the trial id, so a
    rollout recorded with another model is never taken for this one's."""
    half = target_half(p, task)
    tol = float(p["line_tolerance_mm"])
    aim = float(p.get("line_aim_mm", 0.0))
    out = []
    for i in range(n):
        setup, target, line = task_layout(task, i, seed, slope_deg, p, obstacle_kind)
        labels = {"task": task, "method": method, "target_xy_mm": None if target is None else [round(v, 3) for v in target],
                  "target_half_mm": half, "line_y_mm": None if line is None else round(line, 3),
                  "line_aim_mm": aim,
                  "slope_deg": slope_deg, "obstacle_kind": obstacle_kind, "model": model_digest}
        spec = TrialSpec(protocol or task, i, seed, setup, (), labels, stop_on=("flip", "out_of_tank"))
        out.append(PolicyTrial(spec, Task(task, weights, target, half or 0.0, line, tol, aim,
                                          placed=len(setup.obstacles))))
    return out
