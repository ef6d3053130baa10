"""Conditional DDPM on top of diffusers' schedulers (add_noise / set_timesteps / step).

The denoiser sees ``cat([x_t, cond], dim=1)``: x_t (B, C_x, H, W) is the noisy target (the
normalised depth change), cond (B, C_c, H, W) the normalised depth image and action image.
Training draws t ~ U{0..T-1} and regresses the noise (``prediction_type='epsilon'``) or x_0.

Sampling is batched and seeded. ``seed`` may be an int (one generator for the batch) or a list of
ints, one per sample: then sample i depends only on its own seed and condition, not on what else
is in the batch, which is what the planner wants when it scores many actions at once.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Sequence

import torch
import torch.nn.functional as F
from diffusers import DDIMScheduler, DDPMScheduler, DPMSolverMultistepScheduler
from torch import nn

from .unet import UNet

SAMPLERS = ("ddpm", "ddim", "dpm")


@dataclass
class DiffusionConfig:
    num_train_timesteps: int = 150
    beta_start: float = 1e-4
    beta_end: float = 0.025
    beta_schedule: str = "linear"
    prediction_type: str = "epsilon"
    clip_sample: bool = True
    loss: str = "mse"  # or "l1" (the authors' code)
    sampler: str = "ddpm"  # default sampler at inference: ddpm | ddim | dpm
    num_inference_steps: int = 150
    ddim_eta: float = 0.0

    def __post_init__(self) -> None:
        if self.sampler not in SAMPLERS:
            raise ValueError(f"DiffusionConfig.sampler must be one of {SAMPLERS}, got {self.sampler!r}")
        if self.loss not in ("mse", "l1"):
            raise ValueError(f"DiffusionConfig.loss must be 'mse' or 'l1', got {self.loss!r}")
        if not 1 <= self.num_inference_steps <= self.num_train_timesteps:
            raise ValueError("DiffusionConfig.num_inference_steps must be in [1, num_train_timesteps]")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "DiffusionConfig":
        unknown = set(d) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"DiffusionConfig: unknown field(s) {sorted(unknown)}")
        return cls(**d)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def make_scheduler(cfg: DiffusionConfig, sampler: str | None = None):
    """A fresh diffusers scheduler for ``sampler`` (defaults to cfg.sampler)."""
    sampler = sampler or cfg.sampler
    common = dict(
        num_train_timesteps=cfg.num_train_timesteps,
        beta_start=cfg.beta_start,
        beta_end=cfg.beta_end,
        beta_schedule=cfg.beta_schedule,
        prediction_type=cfg.prediction_type,
    )
    if sampler == "ddpm":
        return DDPMScheduler(**common, clip_sample=cfg.clip_sample, variance_type="fixed_small")
    if sampler == "ddim":  # 'trailing' spacing starts few-step sampling at t = T-1
        return DDIMScheduler(**common, clip_sample=cfg.clip_sample, timestep_spacing="trailing")
    if sampler == "dpm":
        return DPMSolverMultistepScheduler(**common, timestep_spacing="trailing")
    raise ValueError(f"unknown sampler {sampler!r}; expected one of {SAMPLERS}")


def _generators(seed: int | Sequence[int] | None, batch: int, device: torch.device):
    if seed is None:
        return None
    if isinstance(seed, int):
        return torch.Generator(device=device).manual_seed(seed)
    seeds = list(seed)
    if len(seeds) != batch:
        raise ValueError(f"sample: got {len(seeds)} seeds for a batch of {batch}")
    return [torch.Generator(device=device).manual_seed(int(s)) for s in seeds]


def _randn(shape, generator, device, dtype) -> torch.Tensor:
    if isinstance(generator, list):
        return torch.cat([torch.randn((1, *shape[1:]), generator=g, device=device, dtype=dtype) for g in generator])
    return torch.randn(shape, generator=generator, device=device, dtype=dtype)


class ConditionalDiffusion(nn.Module):
    """Denoiser U-Net + schedule. ``unet.cfg.in_channels`` must be ``x_channels + cond channels``."""

    def __init__(self, unet: UNet, cfg: DiffusionConfig, x_channels: int = 1):
        super().__init__()
        if unet.cfg.time_emb_dim is None:
            raise ValueError("ConditionalDiffusion: the U-Net needs a time embedding (time_emb_dim)")
        self.unet, self.cfg, self.x_channels = unet, cfg, x_channels
        self.train_scheduler = make_scheduler(cfg, "ddpm")

    def loss(self, x0: torch.Tensor, cond: torch.Tensor, weight: torch.Tensor | None = None) -> torch.Tensor:
        """x0 (B, C_x, H, W) clean target, cond (B, C_c, H, W) -> scalar loss. Uses the global RNG.
        ``weight`` (like x0): per-pixel weights, the loss their weighted mean."""
        B = x0.shape[0]
        noise = torch.randn_like(x0)
        t = torch.randint(0, self.cfg.num_train_timesteps, (B,), device=x0.device)
        x_t = self.train_scheduler.add_noise(x0, noise, t)
        pred = self.unet(torch.cat([x_t, cond], dim=1), t)
        target = noise if self.cfg.prediction_type == "epsilon" else x0
        if self.cfg.prediction_type not in ("epsilon", "sample"):
            raise ValueError(f"prediction_type {self.cfg.prediction_type!r} is not supported for training")
        if weight is None:
            return F.mse_loss(pred, target) if self.cfg.loss == "mse" else F.l1_loss(pred, target)
        err = (pred - target) ** 2 if self.cfg.loss == "mse" else (pred - target).abs()
        return (weight * err).sum() / weight.sum()

    @torch.no_grad()
    def sample(
        self,
        cond: torch.Tensor,
        sampler: str | None = None,
        num_inference_steps: int | None = None,
        seed: int | Sequence[int] | None = None,
        return_intermediates: Sequence[int] = (),
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """cond (B, C_c, H, W) -> (x0 (B, C_x, H, W), extras).

        ``extras['noise']`` is the initial x_T; ``extras[f't{k}']`` the sample after the step at
        timestep k for each k in ``return_intermediates`` that the schedule visits.
        """
        sampler = sampler or self.cfg.sampler
        steps = num_inference_steps or (
            self.cfg.num_inference_steps if sampler == self.cfg.sampler else self.cfg.num_train_timesteps
        )
        sched = make_scheduler(self.cfg, sampler)
        sched.set_timesteps(steps, device=cond.device)
        B, _, H, W = cond.shape
        gen = _generators(seed, B, cond.device)
        x = _randn((B, self.x_channels, H, W), gen, cond.device, cond.dtype)
        x = x * sched.init_noise_sigma
        extras: dict[str, torch.Tensor] = {"noise": x.clone()}
        want = set(int(k) for k in return_intermediates)
        kw = {"eta": self.cfg.ddim_eta} if sampler == "ddim" else {}
        for t in sched.timesteps:
            inp = sched.scale_model_input(x, t)
            eps = self.unet(torch.cat([inp, cond], dim=1), t.expand(B).to(cond.device))
            if sampler in ("ddpm", "ddim"):
                x = sched.step(eps, t, x, generator=gen, **kw).prev_sample
            else:
                x = sched.step(eps, t, x, generator=gen if not isinstance(gen, list) else None).prev_sample
            if int(t) in want:
                extras[f"t{int(t)}"] = x.clone()
        return x.clamp(-1.0, 1.0), extras

