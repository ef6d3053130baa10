"""f_e: conditional DDPM predicting the normalised depth change from (I_t, A_t).

U-Net input: cat([x_t (1), I_t (1), A_t (3)]) = 5 channels, output the noise (1 channel).

``window_px``: f_e learns and predicts the change in a square window of that many pixels, centred
on the action image's drawn pixels (moved inside the image at the walls); outside the window the
change is zero. A convolutional U-Net does not need the whole tank to predict a change that is
local, and the window's share of the loss is the part of the image that changes. None: whole image.

``change_weight``: a pixel whose change exceeds ``change_mm`` weighs ``1 + change_weight`` in the
loss (0: every pixel alike). An action changes few pixels, a moved obstacle fewer still.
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
    window_px: int | None = None
    change_weight: float = 0.0
    change_mm: float = 3.0

    def __post_init__(self) -> None:
        if self.window_px is not None and int(self.window_px) < 8:
            raise ValueError(f"EnvPredictorConfig.window_px must be >= 8 or None, got {self.window_px}")
        if self.change_weight < 0 or self.change_mm <= 0:
            raise ValueError(f"EnvPredictorConfig: change_weight must be >= 0 and change_mm > 0, got "
                             f"{self.change_weight} and {self.change_mm}")
        if isinstance(self.unet, dict):
            self.unet = UNetConfig.from_dict({"in_channels": 5, "out_channels": 1, **self.unet})
        if isinstance(self.diffusion, dict):
            self.diffusion = DiffusionConfig.from_dict(self.diffusion)
        if self.unet.in_channels != 5 or self.unet.out_channels != 1:
            raise ValueError("EnvPredictorConfig.unet: f_e needs in_channels=5, out_channels=1")
        if self.unet.time_emb_dim is None:
            raise ValueError("EnvPredictorConfig.unet.time_emb_dim: f_e is a diffusion model and needs one")

    def to_dict(self) -> dict[str, Any]:
        return {"unet": self.unet.to_dict(), "diffusion": self.diffusion.to_dict(), "window_px": self.window_px,
                "change_weight": self.change_weight, "change_mm": self.change_mm}


def action_windows(action_n: torch.Tensor, size: int) -> list[tuple[int, int]]:
    """Top-left (row, col) of a ``size``-pixel window per sample, centred on the drawn pixels of the
    action image (B, 3, H, W) in [-1, 1] (image centre when nothing is drawn), kept inside the image."""
    B, _, H, W = action_n.shape
    drawn = (action_n > -1.0).any(dim=1)
    out = []
    for i in range(B):
        rows, cols = torch.nonzero(drawn[i], as_tuple=True)
        rc, cc = (rows.float().mean().item() + 0.5, cols.float().mean().item() + 0.5) if len(rows) else (H / 2, W / 2)
        r0 = int(min(max(round(rc - size / 2), 0), H - size))
        c0 = int(min(max(round(cc - size / 2), 0), W - size))
        out.append((r0, c0))
    return out


def crop_windows(x: torch.Tensor, corners: Sequence[tuple[int, int]], size: int) -> torch.Tensor:
    return torch.stack([x[i, :, r:r + size, c:c + size] for i, (r, c) in enumerate(corners)])


def paste_windows(out: torch.Tensor, windows: torch.Tensor, corners: Sequence[tuple[int, int]]) -> torch.Tensor:
    """Inverse of ``crop_windows``: write each window back into ``out`` (in place) at its corner."""
    size = windows.shape[-1]
    for i, (r, c) in enumerate(corners):
        out[i, :, r:r + size, c:c + size] = windows[i]
    return out


class EnvPredictor(Predictor):
    kind = "env"

    def __init__(self, cfg: EnvPredictorConfig, normalizer: Normalizer):
        super().__init__(normalizer)
        self.cfg = cfg
        self.diffusion = ConditionalDiffusion(UNet(cfg.unet), cfg.diffusion, x_channels=1)

    def config_dict(self) -> dict[str, Any]:
        return self.cfg.to_dict()

    def _window(self, action_n: torch.Tensor) -> int | None:
        w = self.cfg.window_px
        return None if w is None or w >= min(action_n.shape[-2:]) else int(w)

    def compute_loss(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        cond, target = torch.cat([batch["state"], batch["action"]], dim=1), batch["target"]
        w = self._window(batch["action"])
        if w is not None:
            corners = action_windows(batch["action"], w)
            cond, target = crop_windows(cond, corners, w), crop_windows(target, corners, w)
        weight = None
        if self.cfg.change_weight > 0:
            changed = self.normalizer.delta_from_norm(target).abs() > self.cfg.change_mm
            weight = 1.0 + self.cfg.change_weight * changed.to(target.dtype)
        return self.diffusion.loss(target, cond, weight)

    @torch.no_grad()
    def sample_delta(self, state_n: torch.Tensor, action_n: torch.Tensor, sampler: str | None = None,
                     num_inference_steps: int | None = None, seed: int | Sequence[int] | None = None,
                     return_intermediates: Sequence[int] = ()) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """Normalised change (B,1,H,W) plus the sampler's extras (initial noise, intermediates; with a
        window these are the window's, not pasted)."""
        self._check(state_n, action_n)
        cond = torch.cat([state_n, action_n], dim=1)
        w = self._window(action_n)
        if w is None:
            return self.diffusion.sample(cond, sampler, num_inference_steps, seed, return_intermediates)
        corners = action_windows(action_n, w)
        win, extras = self.diffusion.sample(crop_windows(cond, corners, w), sampler, num_inference_steps, seed,
                                            return_intermediates)
        zero = float(self.normalizer.delta_to_norm(torch.zeros(())))
        return paste_windows(torch.full_like(state_n, zero), win, corners), extras

    def predict_delta_normalized(self, state_n, action_n, sampler=None, num_inference_steps=None, seed=None):
        return self.sample_delta(state_n, action_n, sampler, num_inference_steps, seed)[0]
