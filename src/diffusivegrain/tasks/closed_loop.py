"""Closed loop on the rig interface: observe (vision), plan (world model), act, record, repeat.

``PlannerSource`` is an action source for :func:`diffusivegrain.capture.runner.capture_trial`, so
every rollout is a raw trial like any capture; the plan (chosen action, sequence, cost, predicted
poses) is recorded beside the frames in each step's ``plan`` field.

With a ``reference`` planner (the upper bound, planning on the same state), its first action is
recorded beside the plan (``plan.reference``), so a failure can be put on the model or the task.

A trial ends on success, at the step limit, when the planner stops (GRAIN's greedy policy finds no
action that lowers the cost), or on a failure read from the images (``image_events``): the robot
no longer visible (flipped), a stall (over ``stall_steps`` locomotion actions in a row, the robot
moved less than ``stall_mm`` and turned less than ``stall_deg``) or the robot's centre within
``wall_margin_mm`` of a wall. Only the locomotion actions count towards a stall: the paper's FP, LFE
and RFE are manipulation actions that trigger avalanches "while keeping the robot position change
small", so a robot that stays put while excavating has not failed. A stall ends only the trials of
``failure.stall_tasks`` (locomotion): where there are obstacles to move, a robot held by the ones it
has brought down against its legs still excavates, and one that must still walk fails at the step
limit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import cv2
import numpy as np
from scipy import ndimage

from ..geometry import LOCOMOTION_ACTIONS, TANK_MM, match, wrap_angle
from ..planning.search import state_record
from ..rig.base import ActionCommand, DepthFrame
from ..rig.calibration import CameraCalibration
from ..vision import TankGrid, detect, height_map
from ..vision.poses import VISION_PX, VisionConfig
from ..worldmodels import SystemState
from .definitions import Task

TRACK_GATE_MM = 150.0  # a hidden obstacle's next detection lies within this of where it was last seen
OBSTACLE_RADIUS_MM = 25.0  # the largest policy obstacle
VISIBLE_GATE_MM = 250.0  # an obstacle in view that is gone from its place has moved: an avalanche carries one up to 13 cm


@dataclass(frozen=True)
class Limits:
    max_steps: int
    stall_steps: int = 3  # 0: a stall ends no trial of this task
    stall_mm: float = 3.0
    stall_deg: float = 3.0
    wall_margin_mm: float = 40.0

    @classmethod
    def from_params(cls, p: dict, task: str) -> "Limits":
        steps = p.get("max_steps", {}).get(task)
        if not isinstance(steps, int) or steps < 1:
            raise ValueError(f"params: policy.max_steps.{task} must be a positive integer, got {steps!r}")
        f = p.get("failure", {})
        stalls = task in f.get("stall_tasks", ("locomotion",))
        return cls(steps, int(f.get("stall_steps", 3)) if stalls else 0, float(f.get("stall_mm", 3.0)),
                   float(f.get("stall_deg", 3.0)), float(f.get("wall_margin_mm", 40.0)))


def image_events(robots: list, limits: Limits, actions: list[str] | None = None) -> list[str]:
    """Failures read from the robot poses seen so far (None: not visible): flip | stall | out_of_tank.
    ``actions[i]`` is the action executed between ``robots[i]`` and ``robots[i + 1]``; a stall needs
    the last ``stall_steps`` of them to be locomotion actions (all, when ``actions`` is None)."""
    if not robots:
        return []
    last = robots[-1]
    if last is None:
        return ["flip"]
    out = []
    m = limits.wall_margin_mm
    if not (m <= last[0] <= TANK_MM[0] - m and m <= last[1] <= TANK_MM[1] - m):
        out.append("out_of_tank")
    k = limits.stall_steps
    walking = k > 0 and (actions is None or (len(actions) >= k and all(a in LOCOMOTION_ACTIONS for a in actions[-k:])))
    if walking and len(robots) > k and robots[-1 - k] is not None:
        a, b = np.asarray(robots[-1 - k]), np.asarray(last)
        if (math.hypot(*(b[:2] - a[:2])) < limits.stall_mm
                and abs(math.degrees(wrap_angle(float(b[2] - a[2])))) < limits.stall_deg):
            out.append("stall")
    return out


def update_tracks(tracked: np.ndarray, seen: np.ndarray, occluded: np.ndarray,
                  hiding_place: Callable[[np.ndarray], np.ndarray | None] = lambda p: None) -> np.ndarray:
    """Tracked obstacle centres (K, 2) after one frame's detections ``seen`` (M, 2).

    ``occluded[k]``: track k's last position now lies where the camera may not see an obstacle
    (under or beside the robot). The tracks in clear view are matched first, within
    ``VISIBLE_GATE_MM``: an obstacle in view that is no longer seen there has moved, so it takes a
    detection before a track the robot may simply be hiding. The rest are matched to what is left,
    within ``TRACK_GATE_MM``. A track in view still unmatched has gone where the robot hides it: it
    moves to ``hiding_place(last position)`` (the nearest robot pixel within the gate, None: none);
    an occluded one keeps its last position."""
    out = tracked.copy()
    free = np.ones(len(seen), bool)
    matched = np.zeros(len(tracked), bool)
    for group, gate in ((np.flatnonzero(~occluded), VISIBLE_GATE_MM), (np.flatnonzero(occluded), TRACK_GATE_MM)):
        cols = np.flatnonzero(free)
        for i, j, _ in match(tracked[group], seen[cols], gate):
            out[group[i]] = seen[cols[j]]
            free[cols[j]] = False
            matched[group[i]] = True
    for k in np.flatnonzero(~matched & ~occluded):
        place = hiding_place(tracked[k])
        if place is not None:
            out[k] = place
    return out


class Observer:
    """Depth frame -> SystemState: poses read by vision on its grid, obstacle identities tracked.

    The height map is made on the vision grid and resampled to ``model_grid`` (an image world
    model's input), as the converter makes the datasets. Obstacles are those seen in the first
    frame; identities are kept by :func:`update_tracks`, with a track occluded when its last
    position lies within ``occlusion_front_mm`` (ahead of the robot's centre) or
    ``occlusion_rear_mm`` (behind it) of the robot's pixels."""

    # an obstacle may be hidden while its centre is this near the robot's pixels: the vision's
    # keep-out ahead of and behind the robot's centre, and an obstacle radius
    occlusion_front_mm = VisionConfig.obstacle_front_pad_mm + OBSTACLE_RADIUS_MM
    occlusion_rear_mm = VisionConfig.obstacle_rear_pad_mm + OBSTACLE_RADIUS_MM

    def __init__(self, model_grid: TankGrid | None = None):
        self.model_grid = model_grid
        self.obstacles: np.ndarray | None = None

    def __call__(self, frame: DepthFrame, calib: CameraCalibration) -> SystemState:
        vgrid = TankGrid(VISION_PX, tuple(calib.tank_size_mm))
        hv = height_map(frame.depth, calib, vgrid)
        st = detect(hv, vgrid)
        seen = np.asarray(st.obstacles, float).reshape(-1, 2)
        if self.obstacles is None:
            self.obstacles = seen
        else:
            occluded, hiding_place = self._occlusion(self.obstacles, st.robot, st.robot_mask, vgrid)
            self.obstacles = update_tracks(self.obstacles, seen, occluded, hiding_place)
        height, mpp, mask = hv, vgrid.mm_per_px, st.robot_mask
        if self.model_grid is not None and self.model_grid.shape != vgrid.shape:
            g = self.model_grid
            height = cv2.resize(hv, (g.shape[1], g.shape[0]), interpolation=cv2.INTER_AREA)
            mask = cv2.resize(st.robot_mask.astype(np.uint8), (g.shape[1], g.shape[0]),
                              interpolation=cv2.INTER_NEAREST).astype(bool)
            mpp = g.mm_per_px
        return SystemState(robot=st.robot, obstacles=self.obstacles.copy(), height_mm=height, mm_per_px=mpp,
                           extras={"robot_mask": mask})

    def _occlusion(self, points: np.ndarray, robot, robot_mask: np.ndarray | None, grid: TankGrid):
        """Which points the robot may hide, and where it hides a point (its nearest robot pixel, in
        tank mm, when within ``TRACK_GATE_MM``)."""
        if robot is None or robot_mask is None or not robot_mask.any():
            return np.zeros(len(points), bool), lambda p: None
        dist, (ri, ci) = ndimage.distance_transform_edt(~robot_mask, return_indices=True)
        dist = dist * grid.mm_per_px

        def pixel(p):
            col, row = grid.to_px(np.asarray(p)[..., 0], np.asarray(p)[..., 1])
            return (np.clip(np.round(row).astype(int), 0, dist.shape[0] - 1),
                    np.clip(np.round(col).astype(int), 0, dist.shape[1] - 1))

        def hiding_place(p):
            r, c = pixel(p)
            if dist[r, c] > TRACK_GATE_MM:
                return None
            return np.array(grid.to_mm(ci[r, c], ri[r, c]), float)

        ahead = (points[:, 0] - robot[0]) * math.cos(robot[2]) + (points[:, 1] - robot[1]) * math.sin(robot[2]) > 0
        reach = np.where(ahead, self.occlusion_front_mm, self.occlusion_rear_mm)
        return dist[pixel(points)] <= reach, hiding_place


@dataclass
class StepInfo:
    step: int
    state: SystemState
    cost: float
    action: str | None
    plan_seconds: float | None


@dataclass
class PlannerSource:
    """Capture's action source driven by a planner (``plan(state) -> Plan``) on ``task``."""

    task: Task
    planner: object
    observer: Observer
    limits: Limits
    on_step: Callable[[StepInfo], None] | None = None
    guard: Callable[[int, SystemState], str | None] | None = None  # a stop reason before this step (deploy safety)
    reference: object | None = None  # a second planner on the same state (the upper bound): its first action is recorded
    reference_steps: tuple[int, ...] | None = None  # the steps it plans at (None: every step)
    robots: list = field(default_factory=list)
    actions: list = field(default_factory=list)  # executed, one per step
    stop_reason: str | None = None

    def next_action(self, step: int, frame: DepthFrame, calibration: CameraCalibration):
        state = self.observer(frame, calibration)
        self.robots.append(state.robot)
        cost = float(self.task.cost([state])[0])
        reason = self._stop(step, state)
        if reason is None and self.guard is not None:
            reason = self.guard(step, state)
        if reason is not None:
            self.stop_reason = reason
            if self.on_step:
                self.on_step(StepInfo(step, state, cost, None, None))
            return None
        plan = self.planner.plan(state)
        if self.on_step:
            self.on_step(StepInfo(step, state, cost, plan.action, plan.seconds))
        if plan.action is None:
            self.stop_reason = "no_improvement"
            return None
        self.actions.append(plan.action)
        note = {**plan.summary(), "observed": state_record(state), "observed_cost": round(cost, 6)}
        if self.reference is not None and (self.reference_steps is None or step in self.reference_steps):
            ref = self.reference.plan(state)
            note["reference"] = {"action": ref.action, "seconds": round(ref.seconds, 4)}
        return ActionCommand(plan.action), note

    def _stop(self, step: int, state: SystemState) -> str | None:
        events = image_events(self.robots, self.limits, self.actions)
        if events:
            return events[0]
        if self.task.score(state.robot, state.obstacles)["success"]:
            return "success"
        if step >= self.limits.max_steps:
            return "step_limit"
        return None
