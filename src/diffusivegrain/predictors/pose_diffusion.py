"""Pose-Diffusion: f_e and f_r retrained on pose inputs, as conditional DDPMs over vectors.

Condition (B, 3 + 2N + 1 + N), N = ``MAX_OBSTACLES`` = 5: the robot state (x, y, phi: x and y
scaled to [-1, 1], phi / pi), the N obstacle states (x, y scaled to [-1, 1]), the action index
0-8 (/ 4 - 1: robot actions 0-5, manipulator leg groups 6-8) and, for padding, N presence flags:
an absent obstacle's slot is zero and its flag 0, and it is masked out of the loss.
Output (``target``): ``robot`` -> (B, 3) scaled body-frame change of the robot; ``obstacles`` ->
(B, 2N) scaled obstacle displacements. Together the two models give B x (3 + 2N).

The denoiser is an MLP with a sinusoidal timestep embedding; vectors travel as (B, C, 1, 1) so
the image diffusion (``ConditionalDiffusion``, the schedulers and samplers of f_e) is reused.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Sequence

import torch
from torch import nn

from .base import Predictor
from .diffusion import ConditionalDiffusion, DiffusionConfig
from .normalizer import Normalizer
from .poses import MAX_OBSTACLES, pos_to_norm

COND_DIM = 3 + 2 * MAX_OBSTACLES + 1 + MAX_OBSTACLES
OUT_DIM = {"robot": 3, "obstacles": 2 * MAX_OBSTACLES}


def pose_condition(robot: torch.Tensor, obstacles: torch.Tensor, present: torch.Tensor, action_id: torch.Tensor) -> torch.Tensor:
    """robot (B,3) mm/rad, obstacles (B,5,2) mm, present (B,5) bool, action_id (B,) -> (B, COND_DIM)."""
    r = torch.cat([pos_to_norm(robot[:, :2]), robot[:, 2:3] / math.pi], 1)
    ob = torch.where(present[..., None], pos_to_norm(obstacles), torch.zeros_like(obstacles)).flatten(1)
    a = action_id.to(robot.dtype)[:, None] / 4.0 - 1.0
    return torch.cat([r, ob, a, present.to(robot.dtype)], 1)


@dataclass
class MLPConfig:
    hidden: int = 256
    layers: int = 4
    time_emb_dim: int = 32  # ConditionalDiffusion checks a denoiser has one

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class MLPDenoiser(nn.Module):
    """(B, out + COND_DIM, 1, 1), t -> (B, out, 1, 1)."""

    def __init__(self, cfg: MLPConfig, out_dim: int):
        super().__init__()
        self.cfg, self.out_dim = cfg, out_dim
        d = cfg.hidden
        self.time = nn.Sequential(nn.Linear(cfg.time_emb_dim, d), nn.SiLU(), nn.Linear(d, d))
        self.inp = nn.Linear(out_dim + COND_DIM, d)
        self.blocks = nn.ModuleList([nn.Sequential(nn.LayerNorm(d), nn.Linear(d, d), nn.SiLU(), nn.Linear(d, d))
                                     for _ in range(cfg.layers)])
        self.out = nn.Linear(d, out_dim)

    def forward(self, x: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        half = self.cfg.time_emb_dim // 2
        f = torch.exp(-math.log(10_000) * torch.arange(half, device=x.device) / half)
        e = t.float()[:, None] * f[None]
        h = self.inp(x.flatten(1)) + self.time(torch.cat([e.sin(), e.cos()], 1))
        for b in self.blocks:
            h = h + b(h)
        return self.out(h)[..., None, None]


@dataclass
class PoseDiffusionConfig:
    target: str = "obstacles"  # obstacles (f_e on poses) | robot (f_r on poses)
    mlp: MLPConfig = field(default_factory=MLPConfig)
    diffusion: DiffusionConfig = field(default_factory=DiffusionConfig)

    def __post_init__(self) -> None:
        if isinstance(self.mlp, dict):
            self.mlp = MLPConfig(**self.mlp)
        if isinstance(self.diffusion, dict):
            self.diffusion = DiffusionConfig.from_dict(self.diffusion)
        if self.target not in OUT_DIM:
            raise ValueError(f"PoseDiffusionConfig.target must be one of {sorted(OUT_DIM)}, got {self.target!r}")

    def to_dict(self) -> dict[str, Any]:
        return {"target": self.target, "mlp": self.mlp.to_dict(), "diffusion": self.diffusion.to_dict()}


class PoseDiffusionPredictor(Predictor):
    """Batches: ``state`` (B, COND_DIM) condition, ``target`` (B, out) in [-1, 1], ``mask`` (B, out)."""

    kind = "pose_diffusion"

    def __init__(self, cfg: PoseDiffusionConfig, normalizer: Normalizer):
        super().__init__(normalizer)
        self.cfg = cfg
        out = OUT_DIM[cfg.target]
        self.diffusion = ConditionalDiffusion(MLPDenoiser(cfg.mlp, out), cfg.diffusion, x_channels=out)

    def config_dict(self) -> dict[str, Any]:
        return self.cfg.to_dict()

    def compute_loss(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        # absent slots: target 0, so the masked model learns nothing from them
        x0 = (batch["target"] * batch["mask"])[..., None, None]
        return self.diffusion.loss(x0, batch["state"][..., None, None])

    @torch.no_grad()
    def sample(self, cond: torch.Tensor, sampler: str | None = None, num_inference_steps: int | None = None,
               seed: int | Sequence[int] | None = None) -> torch.Tensor:
        """(B, COND_DIM) -> (B, out) in [-1, 1]."""
        return self.diffusion.sample(cond[..., None, None], sampler, num_inference_steps, seed)[0][:, :, 0, 0]
