"""World models with hand-checkable dynamics, for planner, task and deploy tests."""
from __future__ import annotations

from typing import Sequence

import numpy as np

from diffusivegrain.geometry import apply_pose_delta
from diffusivegrain.worldmodels import SystemState, WorldModel

# body-frame (forward mm, left mm, dphi rad) of each action
MOVES = {"AF": (20.0, 0.0, 0.0), "FP": (10.0, 0.0, 0.0), "LP": (5.0, 0.0, 0.3), "RP": (5.0, 0.0, -0.3),
         "LFE": (0.0, 0.0, 0.1), "RFE": (0.0, 0.0, -0.1)}


class KinematicModel(WorldModel):
    """The robot moves by MOVES[action] in its body frame; obstacles within ``pull_mm`` ahead of the
    robot slide ``pull_step_mm`` down-slope (-y); others stay. Counts the states it was asked for."""

    name = "kinematic"
    uses_images = False

    def __init__(self, pull_mm: float = 0.0, pull_step_mm: float = 10.0):
        super().__init__(None)
        self.pull_mm, self.pull_step_mm = pull_mm, pull_step_mm
        self.calls: list[int] = []

    def step(self, states: Sequence[SystemState], actions: Sequence[str]) -> list[SystemState]:
        self.calls.append(len(states))
        out = []
        for s, a in zip(states, actions):
            robot = apply_pose_delta(s.robot, MOVES[a])
            obs = s.obstacles.copy()
            if self.pull_mm and a == "AF" and len(obs):
                d = obs - robot[:2]
                ahead = d @ np.array([np.cos(robot[2]), np.sin(robot[2])])
                near = (np.linalg.norm(d, axis=1) < self.pull_mm) & (ahead > 0)
                obs[near, 1] -= self.pull_step_mm
            out.append(s.with_(robot=robot, obstacles=obs))
        return out
