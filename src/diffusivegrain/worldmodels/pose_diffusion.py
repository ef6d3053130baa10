"""Pose-Diffusion as a world model: f_r and f_e retrained on poses (``predictors.pose_diffusion``).

The robot model sees the robot's pose, the obstacles and the robot action (0-5). The obstacle model
was trained on manipulator data, where the bar's pose stands in for the robot's and the action is a
leg group (6-8); a robot action is put to it as the bar the robot's front legs form: the bar pose
is the robot pose moved forward to the front hubs (``ROBOT_LEG_OFFSETS_MM``, 60 mm), and the group
is the front legs the action drives (FP, AF: both; LFE, LP: left; RFE, RP: right). No robot seen:
nothing moves.
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import torch

from ..geometry import ACTION_IDS, ROBOT_LEG_OFFSETS_MM, apply_pose_delta, body_to_tank
from ..predictors.pose_diffusion import pose_condition
from ..predictors.poses import MOVE_SCALE_MM, delta_from_norm
from .base import SystemState
from .grain import _TwoPartPoseModel, moved_obstacles, obstacle_slots
from .registry import register

FRONT_GROUP = {"FP": "both", "AF": "both", "LFE": "left", "LP": "left", "RFE": "right", "RP": "right"}


def bar_stand_in(pose: np.ndarray) -> np.ndarray:
    x, y = body_to_tank(pose, 0.0, ROBOT_LEG_OFFSETS_MM["LF"][1])
    return np.array([x, y, pose[2]])


@register("pose_diffusion")
class PoseDiffusion(_TwoPartPoseModel):
    uses_images = False
    # params' worldmodel sampler is the image models'; the vector models sample as they were trained
    # and validated (their saved scheduler config), unless a caller passes a sampler explicitly
    option_keys = ("seed", "batch_size", "device")

    def __init__(self, robot, obstacles, input_spec, dataset_hashes=None, sampler: str | None = None,
                 num_inference_steps: int | None = None, seed: int = 0, **options: Any):
        super().__init__(robot, obstacles, input_spec, dataset_hashes, **options)
        self.sampler, self.num_inference_steps, self.seed = sampler, num_inference_steps, int(seed)

    def _sample(self, model, cond: torch.Tensor) -> torch.Tensor:
        return model.sample(cond.to(self.device), self.sampler, self.num_inference_steps, [self.seed] * len(cond)).cpu()

    def _step(self, states, actions):
        seen = [j for j, s in enumerate(states) if s.robot is not None]
        res = [s.with_(obstacles=s.obstacles.copy(), height_mm=None, extras={}) for s in states]
        if not seen:
            return res
        sub = [states[j] for j in seen]
        ob, present = obstacle_slots(sub)
        robot = torch.tensor(np.stack([s.robot for s in sub]), dtype=torch.float32)
        ids = torch.tensor([ACTION_IDS[actions[j]] for j in seen])
        d = delta_from_norm(self._sample(self.robot_model, pose_condition(robot, ob, present, ids))).numpy()
        bar = torch.tensor(np.stack([bar_stand_in(s.robot) for s in sub]), dtype=torch.float32)
        gids = torch.tensor([ACTION_IDS[FRONT_GROUP[actions[j]]] for j in seen])
        disp = (self._sample(self.obstacle_model, pose_condition(bar, ob, present, gids)).view(len(sub), -1, 2)
                * MOVE_SCALE_MM).numpy()
        for k, j in enumerate(seen):
            res[j] = res[j].with_(robot=apply_pose_delta(sub[k].robot, d[k]), obstacles=moved_obstacles(sub[k], disp[k]))
        return res
