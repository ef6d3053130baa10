"""A compact Vision Transformer (Dosovitskiy et al. 2021) in plain torch: no ViT library is installed
(timm, transformers: absent from the environment), and GRAIN needs only the encoder.

Patch embedding (a strided conv), learned position embeddings, a [CLS] token and ``extra`` tokens
appended by the caller (GRAIN's obstacle queries), pre-norm transformer blocks (torch's
``nn.TransformerEncoderLayer``)."""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import torch
from torch import nn


@dataclass
class ViTConfig:
    in_channels: int = 4  # depth image + RGB action image
    image_size: int = 400
    patch: int = 16
    dim: int = 768
    depth: int = 6
    heads: int = 6
    mlp_ratio: float = 4.0
    dropout: float = 0.0

    def __post_init__(self) -> None:
        if self.image_size % self.patch:
            raise ValueError(f"ViTConfig: image_size {self.image_size} is not a multiple of patch {self.patch}")
        if self.dim % self.heads:
            raise ValueError(f"ViTConfig: dim {self.dim} is not a multiple of heads {self.heads}")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "ViTConfig":
        unknown = set(d) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"ViTConfig: unknown field(s) {sorted(unknown)}")
        return cls(**d)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class ViT(nn.Module):
    def __init__(self, cfg: ViTConfig):
        super().__init__()
        self.cfg = cfg
        n = (cfg.image_size // cfg.patch) ** 2
        self.patch = nn.Conv2d(cfg.in_channels, cfg.dim, cfg.patch, cfg.patch)
        self.cls = nn.Parameter(torch.zeros(1, 1, cfg.dim))
        self.pos = nn.Parameter(torch.randn(1, n + 1, cfg.dim) * 0.02)
        layer = nn.TransformerEncoderLayer(cfg.dim, cfg.heads, int(cfg.dim * cfg.mlp_ratio), cfg.dropout,
                                           activation="gelu", batch_first=True, norm_first=True)
        self.blocks = nn.TransformerEncoder(layer, cfg.depth, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(cfg.dim)

    def forward(self, x: torch.Tensor, extra: torch.Tensor | None = None) -> torch.Tensor:
        """x (B, C, S, S) [, extra (B, K, dim)] -> tokens (B, 1 + K + patches, dim): [CLS], extras, patches."""
        if x.shape[-2:] != (self.cfg.image_size, self.cfg.image_size):
            raise ValueError(f"ViT: input {tuple(x.shape[-2:])} px, configured for {self.cfg.image_size}")
        p = self.patch(x).flatten(2).transpose(1, 2) + self.pos[:, 1:]
        toks = [self.cls.expand(len(x), -1, -1) + self.pos[:, :1]]
        if extra is not None:
            toks.append(extra)
        return self.norm(self.blocks(torch.cat(toks + [p], dim=1)))
