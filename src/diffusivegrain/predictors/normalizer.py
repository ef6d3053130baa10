"""Fixed affine maps between millimetres and the network's [-1, 1] space.

Two ranges, both stored as HDF5 file attributes by the dataset converter and saved inside every
checkpoint (diffusion_policy style: the normaliser travels with the model):

- ``state_range_mm = (lo, hi)``: height maps I_t, ``lo -> -1``, ``hi -> +1``;
- ``delta_range_mm = (-d, d)``: changes I_{t+1} - I_t, ``-d -> -1``, ``+d -> +1``.

Optional ``delta_compand_mm = s``: changes are companded, ``y = sign(x) log(1 + |x|/s) / log(1 + d/s)``
(invertible, still ``+-d -> +-1``), so a 5 mm sand change or a 20 mm obstacle move is not drowned
by the 120 mm of the manipulator bar appearing. The authors amplify small changes for the same
reason (x5 below 20 % of the range); this is a smooth, invertible version of that.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
import torch
from ..utils.errors import ProjectError


class NormalizerError(ProjectError, ValueError):
    """A normaliser dict is malformed; the message names the field."""

    hint = "rerun the stage that wrote the file (convert, or the model's training stage)"


def _pair(d: Mapping[str, Any], key: str) -> tuple[float, float]:
    if key not in d:
        raise NormalizerError(f"normaliser: field {key!r} is missing (have {sorted(d)})")
    v = np.asarray(d[key], dtype=np.float64).reshape(-1)
    if v.shape != (2,) or not np.all(np.isfinite(v)) or not v[1] > v[0]:
        raise NormalizerError(f"normaliser: field {key!r} must be (lo, hi) with lo < hi, got {d[key]!r}")
    return float(v[0]), float(v[1])


def _xp(x):
    return torch if torch.is_tensor(x) else np


@dataclass(frozen=True)
class Normalizer:
    state_range_mm: tuple[float, float]
    delta_range_mm: tuple[float, float]
    delta_compand_mm: float | None = None

    def __post_init__(self) -> None:
        if self.delta_compand_mm is not None:
            if not (np.isfinite(self.delta_compand_mm) and self.delta_compand_mm > 0):
                raise NormalizerError(f"normaliser: field 'delta_compand_mm' must be > 0, got {self.delta_compand_mm!r}")
            lo, hi = self.delta_range_mm
            if not np.isclose(lo, -hi):
                raise NormalizerError(f"normaliser: 'delta_compand_mm' needs a symmetric delta_range_mm, got {self.delta_range_mm}")

    # --- construction / serialisation -------------------------------------------------------
    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Normalizer":
        """From a checkpoint dict or HDF5 ``File.attrs`` (extra keys are ignored)."""
        c = d.get("delta_compand_mm")
        c = None if c is None or (np.ndim(c) == 0 and not np.isfinite(float(c))) else float(c)
        return cls(_pair(d, "state_range_mm"), _pair(d, "delta_range_mm"), c)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"state_range_mm": list(self.state_range_mm), "delta_range_mm": list(self.delta_range_mm)}
        if self.delta_compand_mm is not None:
            out["delta_compand_mm"] = float(self.delta_compand_mm)
        return out

    # --- maps (work on torch tensors and numpy arrays of any shape) ---------------------------
    @staticmethod
    def _to(x, lo: float, hi: float):
        return (x - lo) * (2.0 / (hi - lo)) - 1.0

    @staticmethod
    def _from(x, lo: float, hi: float):
        return (x + 1.0) * ((hi - lo) / 2.0) + lo

    def state_to_norm(self, mm):
        return self._to(mm, *self.state_range_mm)

    def state_from_norm(self, x):
        return self._from(x, *self.state_range_mm)

    def delta_to_norm(self, mm):
        if self.delta_compand_mm is None:
            return self._to(mm, *self.delta_range_mm)
        xp, c, d = _xp(mm), self.delta_compand_mm, self.delta_range_mm[1]
        return xp.sign(mm) * xp.log1p(xp.abs(mm) / c) / float(np.log1p(d / c))

    def delta_from_norm(self, x):
        if self.delta_compand_mm is None:
            return self._from(x, *self.delta_range_mm)
        xp, c, d = _xp(x), self.delta_compand_mm, self.delta_range_mm[1]
        return xp.sign(x) * c * xp.expm1(xp.abs(x) * float(np.log1p(d / c)))

    def next_state_norm(self, state_n: torch.Tensor, delta_n: torch.Tensor, clip: bool = True) -> torch.Tensor:
        """Normalised I_t and normalised change -> normalised I_{t+1} (clipped to [-1, 1])."""
        out = self.state_to_norm(self.state_from_norm(state_n) + self.delta_from_norm(delta_n))
        return out.clamp(-1.0, 1.0) if clip else out
