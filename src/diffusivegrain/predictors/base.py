"""Shared predictor interface: normalised-space delta -> next state, mm in / mm out.

Tensors: state (B, 1, H, W), action (B, 3, H, W), delta/next state (B, 1, H, W).
Subclasses implement ``compute_loss(batch)`` and ``predict_delta_normalized(state_n, action_n)``.
``forward(batch)`` is the training loss, so DDP can wrap the whole predictor.
"""
from __future__ import annotations

from typing import Any

import torch
from torch import nn

from .normalizer import Normalizer


class Predictor(nn.Module):
    kind: str = "base"

    def __init__(self, normalizer: Normalizer):
        super().__init__()
        self.normalizer = normalizer

    # --- to implement ---------------------------------------------------------------------
    def compute_loss(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        raise NotImplementedError

    def predict_delta_normalized(self, state_n: torch.Tensor, action_n: torch.Tensor, **kw: Any) -> torch.Tensor:
        raise NotImplementedError

    def config_dict(self) -> dict[str, Any]:
        raise NotImplementedError

    # --- shared -----------------------------------------------------------------------------
    def forward(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        return self.compute_loss(batch)

    @property
    def device(self) -> torch.device:
        return next(self.parameters()).device

    @staticmethod
    def _check(state: torch.Tensor, action: torch.Tensor) -> None:
        if state.ndim != 4 or state.shape[1] != 1:
            raise ValueError(f"state must be (B, 1, H, W), got {tuple(state.shape)}")
        if action.ndim != 4 or action.shape[1] != 3 or action.shape[0] != state.shape[0] or action.shape[-2:] != state.shape[-2:]:
            raise ValueError(f"action must be (B, 3, H, W) matching state {tuple(state.shape)}, got {tuple(action.shape)}")

    @torch.no_grad()
    def predict_normalized(self, state_n: torch.Tensor, action_n: torch.Tensor, batch_size: int | None = None, **kw: Any) -> torch.Tensor:
        """Normalised I_t (B,1,H,W) and A_t (B,3,H,W) in [-1,1] -> normalised I_{t+1} (B,1,H,W).

        The planner's batched path; ``batch_size`` splits large B into chunks (per-sample seeds,
        if given as a list in ``kw['seed']``, are split with them).
        """
        self._check(state_n, action_n)
        if batch_size is None or state_n.shape[0] <= batch_size:
            delta_n = self.predict_delta_normalized(state_n, action_n, **kw)
            return self.normalizer.next_state_norm(state_n, delta_n)
        outs = []
        seed = kw.pop("seed", None)
        for i in range(0, state_n.shape[0], batch_size):
            s = seed[i : i + batch_size] if isinstance(seed, (list, tuple)) else (None if seed is None else seed + i)
            outs.append(self.predict_normalized(state_n[i : i + batch_size], action_n[i : i + batch_size], seed=s, **kw))
        return torch.cat(outs)

    @torch.no_grad()
    def predict(self, state_mm: torch.Tensor, action: torch.Tensor, **kw: Any) -> torch.Tensor:
        """I_t in mm (B,1,H,W) and A_t in [-1,1] (B,3,H,W) -> I_{t+1} in mm (B,1,H,W)."""
        was_training = self.training
        self.eval()
        try:
            dev = self.device
            state_n = self.normalizer.state_to_norm(state_mm.to(dev, torch.float32))
            nxt = self.predict_normalized(state_n, action.to(dev, torch.float32), **kw)
            return self.normalizer.state_from_norm(nxt).to(state_mm.device)
        finally:
            self.train(was_training)
