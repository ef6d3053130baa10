"""f_r: plain U-Net regressing the robot's normalised state-change image from (I_t, A_t).

U-Net input: cat([I_t (1), A_t (3)]) = 4 channels, output the change (1 channel), tanh-bounded.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import torch
import torch.nn.functional as F

from .base import Predictor
from .normalizer import Normalizer
from .unet import UNet, UNetConfig


def paper_robot_unet() -> UNetConfig:
    """Table 5 of the paper."""
    return UNetConfig(in_channels=4, out_channels=1, base_channels=64, channel_mults=[1, 2, 4, 8],
                      num_res_blocks=2, dropout=0.1, time_emb_dim=None, activation="relu")


@dataclass
class RobotPredictorConfig:
    unet: UNetConfig = field(default_factory=paper_robot_unet)
    loss: str = "mse"  # the authors' RoboUNet uses MSE

    def __post_init__(self) -> None:
        if isinstance(self.unet, dict):
            self.unet = UNetConfig.from_dict({"in_channels": 4, "out_channels": 1, "time_emb_dim": None, **self.unet})
        if self.unet.in_channels != 4 or self.unet.out_channels != 1 or self.unet.time_emb_dim is not None:
            raise ValueError("RobotPredictorConfig.unet: f_r needs in_channels=4, out_channels=1, no time embedding")
        if self.loss not in ("mse", "l1"):
            raise ValueError(f"RobotPredictorConfig.loss must be 'mse' or 'l1', got {self.loss!r}")

    def to_dict(self) -> dict[str, Any]:
        return {"unet": self.unet.to_dict(), "loss": self.loss}


class RobotPredictor(Predictor):
    kind = "robot"

    def __init__(self, cfg: RobotPredictorConfig, normalizer: Normalizer):
        super().__init__(normalizer)
        self.cfg = cfg
        self.unet = UNet(cfg.unet)

    def config_dict(self) -> dict[str, Any]:
        return self.cfg.to_dict()

    def delta(self, state_n: torch.Tensor, action_n: torch.Tensor) -> torch.Tensor:
        """(B,1,H,W), (B,3,H,W) -> normalised change (B,1,H,W) in (-1, 1)."""
        return torch.tanh(self.unet(torch.cat([state_n, action_n], dim=1)))

    def compute_loss(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        pred = self.delta(batch["state"], batch["action"])
        fn = F.mse_loss if self.cfg.loss == "mse" else F.l1_loss
        return fn(pred, batch["target"])

    def predict_delta_normalized(self, state_n, action_n, **_: Any):
        return self.delta(state_n, action_n)
