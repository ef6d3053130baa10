"""The input spec a world model was trained on: image grid, tank, action image and action ids.

Saved inside every model file and compared against the data a model is given, so a model trained
at 96 px is never fed 400 px images, nor action images drawn with another strip.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from ..datasets.action_image import ActionImageSpec
from ..vision.grid import TankGrid
from ..utils.errors import ProjectError

_ACTION_FIELDS = ("effective_length_mm", "width_mm", "ahead_mm")


class InputSpecError(ProjectError, ValueError):
    """Data or a model file does not match a model's input spec; names the source and field."""

    hint = "give data of the model's spec, or a model trained at this size"


@dataclass(frozen=True)
class InputSpec:
    resolution: tuple[int, int]  # (H, W) px
    mm_per_px: float
    tank_mm: tuple[float, float]
    action_image: tuple[tuple[str, float], ...]  # ActionImageSpec's numeric fields
    action_ids: tuple[tuple[str, int], ...]

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], source: str = "<input spec>") -> "InputSpec":
        for k in ("resolution", "mm_per_px", "tank_mm", "action_image", "action_ids"):
            if k not in d:
                raise InputSpecError(f"{source}: input spec field {k!r} is missing (have {sorted(d)})")
        ai = dict(d["action_image"])
        missing = [k for k in _ACTION_FIELDS if k not in ai]
        if missing:
            raise InputSpecError(f"{source}: input spec field 'action_image' lacks {missing}")
        return cls(tuple(int(v) for v in d["resolution"]), float(d["mm_per_px"]),
                   tuple(float(v) for v in d["tank_mm"]),
                   tuple((k, float(ai[k])) for k in _ACTION_FIELDS),
                   tuple(sorted((str(k), int(v)) for k, v in dict(d["action_ids"]).items())))

    @classmethod
    def from_h5(cls, path: str | Path) -> "InputSpec":
        """The spec of a converted (or augmented) HDF5 file, from its attributes."""
        from ..datasets.h5io import INPUT_SPEC_ATTRS, input_spec_attrs, open_h5

        with open_h5(path) as f:
            d = input_spec_attrs(f)
            if d is None:
                missing = [k for k in INPUT_SPEC_ATTRS if k not in f.attrs]
                raise InputSpecError(f"{path}: attribute(s) {missing} missing")
        return cls.from_dict(d, str(path))

    def to_dict(self) -> dict[str, Any]:
        return {"resolution": list(self.resolution), "mm_per_px": self.mm_per_px, "tank_mm": list(self.tank_mm),
                "action_image": dict(self.action_image), "action_ids": dict(self.action_ids)}

    @property
    def grid(self) -> TankGrid:
        return TankGrid(self.resolution[1], self.tank_mm)

    @property
    def action_spec(self) -> ActionImageSpec:
        return ActionImageSpec(**dict(self.action_image))

    def check(self, other: "InputSpec", source: str) -> None:
        """Raise InputSpecError on the first field where ``other`` (from ``source``) differs."""
        for k, mine in self.to_dict().items():
            theirs = other.to_dict()[k]
            same = (math.isclose(mine, theirs, rel_tol=1e-6) if isinstance(mine, float)
                    else mine == theirs)
            if not same:
                raise InputSpecError(f"{source}: input spec field {k!r} is {theirs!r}, the model expects {mine!r}")

    def check_image(self, height_mm, mm_per_px: float | None, source: str) -> None:
        shape = tuple(height_mm.shape)
        if shape != self.resolution:
            raise InputSpecError(f"{source}: height_mm is {shape} px, the model expects {self.resolution}")
        if mm_per_px is not None and not math.isclose(mm_per_px, self.mm_per_px, rel_tol=1e-6):
            raise InputSpecError(f"{source}: mm_per_px is {mm_per_px}, the model expects {self.mm_per_px}")
