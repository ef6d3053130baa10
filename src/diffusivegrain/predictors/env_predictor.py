"""f_e: conditional DDPM predicting the normalised depth change from (I_t, A_t).

U-Net input: cat([x_t (1), I_t (1), A_t (3)]) = 5 channels, output the noise (1 channel).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import torch

from .base import Predictor
from .diffusion import ConditionalDiffusion, DiffusionConfig
from .normalizer import Normalizer
from .unet import UNet, UNetConfig


def paper_env_unet() -> UNetConfig:
    """Table 4 of the paper."""
    return UNetConfig(in_channels=5, out_channels=1, base_channels=64, channel_mults=[1, 2, 4, 8, 16],
                      num_res_blocks=2, dropout=0.1, time_emb_dim=32, activation="relu")


@dataclass
class EnvPredictorConfig:
    unet: UNetConfig = field(default_factory=paper_env_unet)
    diffusion: DiffusionConfig = field(default_factory=DiffusionConfig)

    def __post_init__(self) -> None:
        if isinstance(self.unet, dict):
            self.unet = UNetConfig.from_dict({"in_channels": 5, "out_channels": 1, **self.unet})
        if isinstance(self.diffusion, dict):
            self.diffusion = DiffusionConfig.from_dict(self.diffusion)
        if self.unet.in_channels != 5 or self.unet.out_channels != 1:
            raise ValueError("EnvPredictorConfig.unet: f_e needs in_channels=5, out_channels=1")
        if self.unet.time_emb_dim is None:
            raise ValueError("EnvPredictorConfig.unet.time_emb_dim: f_e is a diffusion model and needs one")

    def to_dict(self) -> dict[str, Any]:
        return {"unet": self.unet.to_dict(), "diffusion": self.diffusion.to_dict()}


class EnvPredictor(Predictor):
    kind = "env"

    def __init__(self, cfg: EnvPredictorConfig, normalizer: Normalizer):
        super().__init__(normalizer)
        self.cfg = cfg
        self.diffusion = ConditionalDiffusion(UNet(cfg.unet), cfg.diffusion, x_channels=1)

    def config_dict(self) -> dict[str, Any]:
        return self.cfg.to_dict()

    def compute_loss(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        cond = torch.cat([batch["state"], batch["action"]], dim=1)
        return self.diffusion.loss(batch["target"], cond)

    @torch.no_grad()
    def sample_delta(self, state_n: torch.Tensor, action_n: torch.Tensor, sampler: str | None = None,
                     num_inference_steps: int | None = None, seed: int | Sequence[int] | None = None,
                     return_intermediates: Sequence[int] = ()) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """Normalised change (B,1,H,W) plus the sampler's extras (initial noise, intermediates)."""
        self._check(state_n, action_n)
        return self.diffusion.sample(torch.cat([state_n, action_n], dim=1), sampler, num_inference_steps,
                                     seed, return_intermediates)

    def predict_delta_normalized(self, state_n, action_n, sampler=None, num_inference_steps=None, seed=None):
        return self.sample_delta(state_n, action_n, sampler, num_inference_steps, seed)[0]
