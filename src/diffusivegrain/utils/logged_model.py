"""The one-tensor module MLflow logs for a predictor (``tracking.log_predictor``)."""
from __future__ import annotations

import torch
from torch import nn


class PredictorModule(nn.Module):
    """(B, 4, H, W): I_t in mm, then A_t in [-1, 1] (3 channels) -> I_{t+1} in mm (B, 1, H, W)."""

    def __init__(self, predictor: nn.Module):
        super().__init__()
        self.predictor = predictor

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.ndim != 4 or x.shape[1] != 4:
            raise ValueError(f"expected (B, 4, H, W): height map in mm + 3 action channels, got {tuple(x.shape)}")
        return self.predictor.predict(x[:, :1], x[:, 1:])
