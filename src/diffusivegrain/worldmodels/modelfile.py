"""World-model files: one atomic ``torch.save`` dict a planner or deploy script needs alone.

Layout (``FORMAT_VERSION`` 1)::

    format          "diffusivegrain-world-model"
    format_version  1
    method          registry name, e.g. "diffusivegrain"
    input_spec      InputSpec.to_dict(): resolution, mm_per_px, tank_mm, action_image, action_ids
    config          the method's own settings (model-specific, JSON-like)
    parts           {part: {kind, config, normalizer, dataset_hash, model (state_dict)}}

A method may load a file written by another if it needs the same parts (DiffusiveGRAIN with and
without EAA share one file): ``load_world_model(path, method="diffusivegrain_no_eaa")``.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from ..predictors.model_file import read_torch_dict, write_torch_dict
from .base import WorldModel
from .registry import get
from .spec import InputSpec, InputSpecError
from ..utils.errors import ProjectError

FORMAT = "diffusivegrain-world-model"
FORMAT_VERSION = 1
REQUIRED = ("format", "format_version", "method", "input_spec", "config", "parts")


class WorldModelFileError(ProjectError, ValueError):
    """A world-model file is unreadable or malformed; names the file and field."""

    hint = "restore the file (dvc checkout) or rebuild it with its stage (dvc repro)"

    def __init__(self, path: str | os.PathLike, field: str, msg: str):
        self.path, self.field = str(path), field
        super().__init__(f"{path}: field {field!r}: {msg}")


def save_world_model(path: str | os.PathLike, model: WorldModel) -> Path:
    if model.input_spec is None:
        raise ValueError(f"{model.name}: cannot save a world model without an input spec")
    payload = {"format": FORMAT, "format_version": FORMAT_VERSION, "method": model.name,
               "input_spec": model.input_spec.to_dict(), "config": model.config_dict(), "parts": model.part_dicts()}
    return write_torch_dict(path, payload)


def read_world_model_file(path: str | os.PathLike) -> dict[str, Any]:
    path = Path(path)
    d = read_torch_dict(path, REQUIRED, WorldModelFileError, "missing (not a world-model file?)")
    if d["format"] != FORMAT:
        raise WorldModelFileError(path, "format", f"{d['format']!r} != {FORMAT!r}")
    if d["format_version"] != FORMAT_VERSION:
        raise WorldModelFileError(path, "format_version", f"{d['format_version']} != {FORMAT_VERSION}")
    return d


def load_world_model(path: str | os.PathLike, method: str | None = None, input_spec: InputSpec | None = None,
                     **options: Any) -> WorldModel:
    """The world model saved at ``path``, ready to ``step``.

    ``method``: load the file as another registered method that needs the same parts.
    ``input_spec``: the spec of the data it will see (e.g. ``InputSpec.from_h5(h5)``); a model file
    trained on another spec is refused with InputSpecError naming the field.
    ``options``: inference settings of the method (e.g. sampler, num_inference_steps, seed).
    """
    d = read_world_model_file(path)
    cls = get(method or d["method"])
    missing = [p for p in cls.parts if p not in d["parts"]]
    if missing:
        raise WorldModelFileError(path, "parts", f"method {cls.name!r} needs part(s) {missing}, the file "
                                                 f"({d['method']!r}) has {sorted(d['parts'])}")
    try:
        spec = InputSpec.from_dict(d["input_spec"], str(path))
    except InputSpecError as e:
        raise WorldModelFileError(path, "input_spec", str(e)) from e
    if input_spec is not None:
        spec.check(input_spec, f"{path} (data given to it)")
    return cls.from_parts(d["parts"], d["config"], spec, str(path), **options)
