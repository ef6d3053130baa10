"""GRAIN (Hu et al. 2024, as adapted in the paper): a ViT on the depth image concatenated with the
action image, with one of two heads (two models, each trained on its own data):

- ``robot``: the robot's next pose (1 x 3), predicted as its body-frame change (forward, left,
  dphi; ``geometry.pose_delta``) from the [CLS] token; trained on robot data.
- ``obstacles``: the next positions of up to 5 obstacles (5 x 2), predicted as displacements. Each
  obstacle slot is one query token (its current position, embedded) appended to the ViT's tokens,
  so slot i answers for obstacle i of the state; given the true count N, only the first N are
  used (the rest masked in the loss). Trained on manipulator data.

Batches: ``state`` (B,1,H,W) and ``action`` (B,3,H,W) in [-1, 1], ``robot_target`` (B,3) scaled
change, ``robot_valid`` (B,), ``obstacles`` (B,5,2) mm, ``obstacle_target`` (B,5,2) scaled
displacement, ``obstacle_present`` (B,5) (slot holds an obstacle of I_t: the query's flag) and
``obstacle_valid`` (B,5) (and its label was found: the loss mask).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import torch
from torch import nn

from .base import Predictor
from .normalizer import Normalizer
from .poses import MAX_OBSTACLES, pos_to_norm
from .vit import ViT, ViTConfig


def paper_vit() -> ViTConfig:
    """paper-facts: patch 16, dim 768, depth 6, heads 6 (400 x 400 input)."""
    return ViTConfig(in_channels=4, image_size=400, patch=16, dim=768, depth=6, heads=6)


@dataclass
class GRAINConfig:
    head: str = "robot"  # robot | obstacles
    vit: ViTConfig = field(default_factory=paper_vit)
    loss: str = "mse"  # mse | l1, on the scaled change

    def __post_init__(self) -> None:
        if isinstance(self.vit, dict):
            self.vit = ViTConfig.from_dict({"in_channels": 4, **self.vit})
        if self.head not in ("robot", "obstacles"):
            raise ValueError(f"GRAINConfig.head must be 'robot' or 'obstacles', got {self.head!r}")
        if self.loss not in ("mse", "l1"):
            raise ValueError(f"GRAINConfig.loss must be 'mse' or 'l1', got {self.loss!r}")
        if self.vit.in_channels != 4:
            raise ValueError("GRAINConfig.vit: GRAIN takes the depth image and the action image (in_channels=4)")

    def to_dict(self) -> dict[str, Any]:
        return {"head": self.head, "vit": self.vit.to_dict(), "loss": self.loss}


class GRAINPredictor(Predictor):
    kind = "grain"

    def __init__(self, cfg: GRAINConfig, normalizer: Normalizer):
        super().__init__(normalizer)
        self.cfg = cfg
        self.vit = ViT(cfg.vit)
        d = cfg.vit.dim
        if cfg.head == "robot":
            self.out = nn.Linear(d, 3)
        else:
            self.query = nn.Sequential(nn.Linear(3, d), nn.GELU(), nn.Linear(d, d))
            self.slot = nn.Parameter(torch.randn(1, MAX_OBSTACLES, d) * 0.02)
            self.out = nn.Linear(d, 2)

    def config_dict(self) -> dict[str, Any]:
        return self.cfg.to_dict()

    def head_forward(self, state_n: torch.Tensor, action_n: torch.Tensor, obstacles_mm: torch.Tensor | None = None,
                     present: torch.Tensor | None = None) -> torch.Tensor:
        """robot: (B, 3) scaled body-frame change; obstacles: (B, 5, 2) scaled displacement."""
        x = torch.cat([state_n, action_n], dim=1)
        if self.cfg.head == "robot":
            return self.out(self.vit(x)[:, 0])
        q = torch.cat([pos_to_norm(obstacles_mm), present[..., None].to(obstacles_mm.dtype)], -1)
        toks = self.vit(x, self.query(q) + self.slot)
        return self.out(toks[:, 1:1 + MAX_OBSTACLES])

    def _penalty(self, err: torch.Tensor) -> torch.Tensor:
        return err.abs() if self.cfg.loss == "l1" else err ** 2

    def compute_loss(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        if self.cfg.head == "robot":
            pred = self.head_forward(batch["state"], batch["action"])
            m = batch["robot_valid"].to(pred.dtype)[:, None]
            return (self._penalty(pred - batch["robot_target"]) * m).sum() / (m.sum() * 3).clamp(min=1)
        pred = self.head_forward(batch["state"], batch["action"], batch["obstacles"], batch["obstacle_present"])
        m = batch["obstacle_valid"].to(pred.dtype)[..., None]
        return (self._penalty(pred - batch["obstacle_target"]) * m).sum() / (m.sum() * 2).clamp(min=1)
