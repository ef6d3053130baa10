"""Seeded initial conditions of the policy tasks (the robot's start, the obstacles, the targets),
shared by the policy trials (:mod:`diffusivegrain.tasks.trials`) and the experiment set's
``layout: tasks`` (:func:`diffusivegrain.capture.protocols.experiment`).

The geometry is ``policy.geometry`` (README "Policy tasks" gives each value and why; the defaults
below are the library's when a key is left out). Robot start: x ~ U(start_x_mm), y ~ U(start_y_mm),
heading up-slope +- U(0, heading_deg).
- manipulation: ``obstacles`` obstacles within ``lateral_mm`` either side of the robot,
  ``above_line_mm`` up-slope of the target line y = start_y + ``line_ahead_mm``.
- locomotion: the target square's centre ``target_ahead_mm`` ahead of the start along its heading
  and ``target_side_mm`` to either side of that heading; ``hazards`` obstacles off the path (``path_clearance_mm`` from the
  straight path, ``target_clearance_mm`` from the target).
- loco_manipulation: the manipulation layout, and a target square ``target_ahead_mm`` ahead of the
  start along its heading and ``target_side_mm`` to one side, so the robot must walk while it excavates.
"""
from __future__ import annotations

import math

import numpy as np

from ..rig.base import TrialSetup
from .protocols import _random_obstacles

TASKS = ("manipulation", "locomotion", "loco_manipulation")

PLACEMENT_ATTEMPTS = 20

GEOMETRY_DEFAULTS = {
    "start_x_mm": [230.0, 370.0], "start_y_mm": [110.0, 150.0], "heading_deg": 20.0,
    "obstacle_radius_mm": [20.0, 25.0],
    "manipulation": {"obstacles": 4, "lateral_mm": 110.0, "above_line_mm": [25.0, 150.0]},
    "locomotion": {"target_ahead_mm": [170.0, 230.0], "target_side_mm": [0.0, 30.0], "hazards": 2,
                   "path_clearance_mm": 70.0, "target_clearance_mm": 80.0},
    "loco_manipulation": {"target_ahead_mm": [45.0, 70.0], "target_side_mm": [0.0, 30.0]},
}


def geometry(p: dict) -> dict:
    """``policy.geometry`` over the library's defaults (one level of task sections merged)."""
    g = p.get("geometry") or {}
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in GEOMETRY_DEFAULTS.items()}
    for k, v in g.items():
        out[k] = {**out[k], **v} if isinstance(v, dict) else v
    return out


def target_half(p: dict, task: str) -> float | None:
    """Half the side of ``task``'s success square (``params: policy.target_half_mm``); None without a target."""
    half = p["target_half_mm"].get(task)
    return None if half is None else float(half)


def task_layout(task: str, i: int, seed: int, slope_deg: float, p: dict, obstacle_kind: str = "hemisphere"):
    """Trial ``i`` of ``task``'s seeded initial condition: (setup, target square centre or None,
    target line y or None). Depends on (seed, task, i), ``p`` (``params: policy``: its geometry,
    ``line_ahead_mm``) and the obstacle kind only."""
    if task not in TASKS:
        raise ValueError(f"params: policy task must be one of {TASKS}, got {task!r}")
    half = target_half(p, task)
    ahead = float(p["line_ahead_mm"])
    g = geometry(p)
    radius = tuple(map(float, g["obstacle_radius_mm"]))
    rng = np.random.default_rng([seed, TASKS.index(task), i])
    start = (float(rng.uniform(*g["start_x_mm"])), float(rng.uniform(*g["start_y_mm"])))
    orient = float(rng.uniform(-g["heading_deg"], g["heading_deg"]))
    target = line = None
    if task == "locomotion":
        lo = g["locomotion"]
        side = float(rng.choice([-1.0, 1.0])) * float(rng.uniform(*lo["target_side_mm"]))
        target = _ahead_of(start, orient, float(rng.uniform(*lo["target_ahead_mm"])), side)
        c = float(lo["path_clearance_mm"])
        path = [(start[0] + f * (target[0] - start[0]), start[1] + f * (target[1] - start[1]), c)
                for f in np.linspace(0, 1, 8)]
        k = int(lo["hazards"])
        obstacles = _random_obstacles(rng, k, k, obstacle_kind, radius, (60, 540, start[1] + 60, 540),
                                      path + [(target[0], target[1], float(lo["target_clearance_mm"]))])
    else:
        m = g["manipulation"]
        line = start[1] + ahead
        lat = float(m["lateral_mm"])
        lo_y, hi_y = (float(v) for v in m["above_line_mm"])
        region = (max(40.0, start[0] - lat), min(560.0, start[0] + lat), line + lo_y, line + hi_y)
        k = int(m["obstacles"])
        for _ in range(PLACEMENT_ATTEMPTS):  # a fresh draw when the sequential placement boxed itself in
            obstacles = _random_obstacles(rng, k, k, obstacle_kind, radius, region, [])
            if len(obstacles) == k:
                break
        else:
            raise ValueError(f"params: policy.geometry.manipulation: {task} trial {i}: {PLACEMENT_ATTEMPTS} draws "
                             f"found room for only {len(obstacles)} of its {k} obstacles in the band "
                             f"above_line_mm {[lo_y, hi_y]} x lateral_mm {lat}; widen the band")
        if task == "loco_manipulation":
            lm = g["loco_manipulation"]
            side = float(rng.choice([-1.0, 1.0])) * float(rng.uniform(*lm["target_side_mm"]))
            target = _ahead_of(start, orient, float(rng.uniform(*lm["target_ahead_mm"])), side)
    setup = TrialSetup("robot", slope_deg, obstacles, orient, start, int(rng.integers(0, 2**31 - 1)),
                       notes=_notes(task, target, half, line))
    return setup, target, line


def _ahead_of(start, orient_deg: float, ahead: float, side: float) -> tuple[float, float]:
    """The point ``ahead`` mm along the start heading (up-slope + ``orient_deg``) and ``side`` mm to its
    right (negative: left) of ``start``."""
    phi = math.pi / 2 + math.radians(orient_deg)
    return (start[0] + ahead * math.cos(phi) + side * math.sin(phi),
            start[1] + ahead * math.sin(phi) - side * math.cos(phi))


def _notes(task, target, half, line) -> str:
    parts = [f"task {task}"]
    if target is not None:
        parts.append(f"target square {2 * half:.0f} mm wide at x={target[0]:.1f} y={target[1]:.1f} mm")
    if line is not None:
        parts.append(f"target line y={line:.1f} mm")
    return "; ".join(parts)
