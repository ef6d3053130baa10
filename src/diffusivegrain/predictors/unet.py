"""Configurable 2-D U-Net for f_e (with a time embedding) and f_r (without).

Shapes: ``x`` (B, in_channels, H, W), optional ``t`` (B,) integer or float timesteps ->
(B, out_channels, H, W). Any H, W work: the input is reflect-padded to a multiple of
``2 ** (len(channel_mults) - 1)`` and the output cropped back.

Layout per level i (channels ``base_channels * channel_mults[i]``): ``num_res_blocks`` residual
blocks, one skip, then a stride-2 conv (not after the last level, which is the bottleneck).
The decoder mirrors it: upsample (nearest + conv), concatenate the skip, ``num_res_blocks`` blocks.
GroupNorm rather than BatchNorm: the paper trains with batch size 1.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

_ACTS = {"relu": nn.ReLU, "silu": nn.SiLU, "gelu": nn.GELU}


@dataclass
class UNetConfig:
    in_channels: int = 4
    out_channels: int = 1
    base_channels: int = 64
    channel_mults: list[int] = field(default_factory=lambda: [1, 2, 4, 8])
    num_res_blocks: int = 2
    dropout: float = 0.1
    time_emb_dim: int | None = None  # None: no time input (f_r)
    activation: str = "relu"
    norm_groups: int = 8

    def __post_init__(self) -> None:
        self.channel_mults = [int(m) for m in self.channel_mults]
        if not self.channel_mults or min(self.channel_mults) < 1:
            raise ValueError(f"UNetConfig.channel_mults must be positive ints, got {self.channel_mults}")
        if self.activation not in _ACTS:
            raise ValueError(f"UNetConfig.activation must be one of {sorted(_ACTS)}, got {self.activation!r}")
        if self.num_res_blocks < 1 or self.base_channels < 1:
            raise ValueError("UNetConfig.num_res_blocks and base_channels must be >= 1")
        if self.time_emb_dim is not None and (self.time_emb_dim < 2 or self.time_emb_dim % 2):
            raise ValueError(f"UNetConfig.time_emb_dim must be even and >= 2, got {self.time_emb_dim}")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "UNetConfig":
        known = set(cls.__dataclass_fields__)
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"UNetConfig: unknown field(s) {sorted(unknown)}")
        return cls(**d)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _norm(ch: int, groups: int) -> nn.GroupNorm:
    return nn.GroupNorm(math.gcd(groups, ch), ch)


def sinusoidal_embedding(t: torch.Tensor, dim: int) -> torch.Tensor:
    """(B,) timesteps -> (B, dim) sin/cos features (Ho et al. 2020)."""
    half = dim // 2
    freqs = torch.exp(-math.log(10000.0) * torch.arange(half, device=t.device, dtype=torch.float32) / max(half - 1, 1))
    args = t.float()[:, None] * freqs[None]
    return torch.cat([args.sin(), args.cos()], dim=1)


class ResBlock(nn.Module):
    """norm-act-conv (+ time) norm-act-dropout-conv, with a 1x1 shortcut when channels change."""

    def __init__(self, cin: int, cout: int, act: type[nn.Module], dropout: float, groups: int, temb: int | None):
        super().__init__()
        self.block1 = nn.Sequential(_norm(cin, groups), act(), nn.Conv2d(cin, cout, 3, padding=1))
        self.temb = nn.Sequential(act(), nn.Linear(temb, cout)) if temb else None
        self.block2 = nn.Sequential(
            _norm(cout, groups), act(), nn.Dropout(dropout), nn.Conv2d(cout, cout, 3, padding=1)
        )
        self.skip = nn.Conv2d(cin, cout, 1) if cin != cout else nn.Identity()

    def forward(self, x: torch.Tensor, emb: torch.Tensor | None) -> torch.Tensor:
        h = self.block1(x)
        if self.temb is not None and emb is not None:
            h = h + self.temb(emb)[:, :, None, None]
        return self.block2(h) + self.skip(x)


class UNet(nn.Module):
    def __init__(self, cfg: UNetConfig):
        super().__init__()
        self.cfg = cfg
        act = _ACTS[cfg.activation]
        chs = [cfg.base_channels * m for m in cfg.channel_mults]
        g, p, temb = cfg.norm_groups, cfg.dropout, cfg.time_emb_dim
        if temb:  # sinusoidal(temb) -> Linear -> act -> Linear, as in DDPM
            self.time_mlp = nn.Sequential(nn.Linear(temb, temb), act(), nn.Linear(temb, temb))
        else:
            self.time_mlp = None
        self.stem = nn.Conv2d(cfg.in_channels, chs[0], 3, padding=1)

        self.down_blocks = nn.ModuleList()
        self.downsamples = nn.ModuleList()
        cin = chs[0]
        for i, ch in enumerate(chs):
            blocks = nn.ModuleList()
            for _ in range(cfg.num_res_blocks):
                blocks.append(ResBlock(cin, ch, act, p, g, temb))
                cin = ch
            self.down_blocks.append(blocks)
            if i < len(chs) - 1:
                self.downsamples.append(nn.Conv2d(ch, ch, 3, stride=2, padding=1))

        self.upsamples = nn.ModuleList()
        self.up_blocks = nn.ModuleList()
        for i in reversed(range(len(chs) - 1)):
            ch = chs[i]
            self.upsamples.append(nn.Conv2d(cin, ch, 3, padding=1))
            blocks = nn.ModuleList([ResBlock(2 * ch, ch, act, p, g, temb)])
            for _ in range(cfg.num_res_blocks - 1):
                blocks.append(ResBlock(ch, ch, act, p, g, temb))
            self.up_blocks.append(blocks)
            cin = ch
        self.head = nn.Sequential(_norm(cin, g), act(), nn.Conv2d(cin, cfg.out_channels, 3, padding=1))

    @property
    def multiple(self) -> int:
        return 2 ** (len(self.cfg.channel_mults) - 1)

    def forward(self, x: torch.Tensor, t: torch.Tensor | None = None) -> torch.Tensor:
        if x.ndim != 4 or x.shape[1] != self.cfg.in_channels:
            raise ValueError(f"UNet: expected (B, {self.cfg.in_channels}, H, W), got {tuple(x.shape)}")
        H, W = x.shape[-2:]
        m = self.multiple
        ph, pw = (-H) % m, (-W) % m
        if ph or pw:
            x = F.pad(x, (0, pw, 0, ph), mode="replicate")
        emb = None
        if self.time_mlp is not None:
            if t is None:
                raise ValueError("UNet: this network has a time embedding; pass t of shape (B,)")
            t = t.reshape(-1).expand(x.shape[0]) if t.numel() == 1 else t.reshape(-1)
            emb = self.time_mlp(sinusoidal_embedding(t, self.cfg.time_emb_dim))
        h = self.stem(x)
        skips = []
        for i, blocks in enumerate(self.down_blocks):
            for b in blocks:
                h = b(h, emb)
            if i < len(self.downsamples):
                skips.append(h)
                h = self.downsamples[i](h)
        for up, blocks in zip(self.upsamples, self.up_blocks):
            s = skips.pop()
            h = up(F.interpolate(h, size=s.shape[-2:], mode="nearest"))
            h = torch.cat([h, s], dim=1)
            for b in blocks:
                h = b(h, emb)
        out = self.head(h)
        return out[..., :H, :W]


def count_parameters(m: nn.Module) -> int:
    return sum(p.numel() for p in m.parameters())
