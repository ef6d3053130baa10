"""GRAIN as a world model: a ViT robot head and a ViT obstacle head on (I_t, A_t) (``predictors.grain``).

The robot's next pose is x_0 moved by the predicted body-frame change; obstacle i of the state
moves by slot i's predicted displacement (the first ``MAX_OBSTACLES``; more stay where they are).
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import torch

from ..geometry import apply_pose_delta
from ..predictors.base import Predictor
from ..predictors.model_file import predictor_from_part, predictor_part
from ..predictors.poses import MAX_OBSTACLES, MOVE_SCALE_MM, delta_from_norm
from .base import SystemState, WorldModel
from .registry import register
from .scene import action_batch
from .spec import InputSpec


def obstacle_slots(states: Sequence[SystemState]) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, 5, 2) mm and (B, 5) presence of each state's first ``MAX_OBSTACLES`` obstacles."""
    ob = torch.zeros(len(states), MAX_OBSTACLES, 2)
    present = torch.zeros(len(states), MAX_OBSTACLES, dtype=torch.bool)
    for i, s in enumerate(states):
        k = min(len(s.obstacles), MAX_OBSTACLES)
        ob[i, :k] = torch.as_tensor(s.obstacles[:k], dtype=torch.float32)
        present[i, :k] = True
    return ob, present


def moved_obstacles(s: SystemState, disp_mm: np.ndarray) -> np.ndarray:
    out = s.obstacles.copy()
    k = min(len(out), MAX_OBSTACLES)
    out[:k] += disp_mm[:k]
    return out


class _TwoPartPoseModel(WorldModel):
    parts = ("robot", "obstacles")
    option_keys = ("batch_size", "device")

    def __init__(self, robot: Predictor, obstacles: Predictor, input_spec: InputSpec | None,
                 dataset_hashes: dict[str, str] | None = None, batch_size: int = 64, device: str = "cpu"):
        super().__init__(input_spec)
        self.device = torch.device(device)
        self.robot_model, self.obstacle_model = robot.to(self.device).eval(), obstacles.to(self.device).eval()
        self.dataset_hashes, self.batch_size = dict(dataset_hashes or {}), int(batch_size)

    @classmethod
    def from_parts(cls, parts, config, input_spec, source, **options):
        return cls(predictor_from_part(parts["robot"], source), predictor_from_part(parts["obstacles"], source),
                   input_spec, {k: parts[k]["dataset_hash"] for k in cls.parts}, **options)

    def part_dicts(self):
        return {"robot": predictor_part(self.robot_model, self.dataset_hashes.get("robot", "")),
                "obstacles": predictor_part(self.obstacle_model, self.dataset_hashes.get("obstacles", ""))}

    @torch.no_grad()
    def step(self, states: Sequence[SystemState], actions: Sequence[str]) -> list[SystemState]:
        self._check_batch(states, actions)
        out: list[SystemState] = []
        for i in range(0, len(states), self.batch_size):
            out += self._step(states[i:i + self.batch_size], actions[i:i + self.batch_size])
        return out

    def _step(self, states: Sequence[SystemState], actions: Sequence[str]) -> list[SystemState]:
        """One batch of at most ``batch_size`` states."""
        raise NotImplementedError


@register("grain")
class GRAIN(_TwoPartPoseModel):
    uses_images = True

    def _step(self, states, actions):
        norm = self.robot_model.normalizer
        x0 = [None if s.robot is None else np.asarray(s.robot, float) for s in states]
        img = norm.state_to_norm(torch.from_numpy(np.stack([s.height_mm for s in states]).astype(np.float32))[:, None])
        a = action_batch(self.input_spec, x0, actions)
        img, a = img.clamp(-1, 1).to(self.device), a.to(self.device)
        d = delta_from_norm(self.robot_model.head_forward(img, a).cpu()).numpy()
        ob, present = obstacle_slots(states)
        disp = (self.obstacle_model.head_forward(img, a, ob.to(self.device), present.to(self.device)).cpu()
                * MOVE_SCALE_MM).numpy()
        return [s.with_(robot=None if p is None else apply_pose_delta(p, d[i]), obstacles=moved_obstacles(s, disp[i]),
                        height_mm=None, extras={})
                for i, (s, p) in enumerate(zip(states, x0))]
