"""Model files: weights, config, normaliser and dataset hash in one atomic ``torch.save`` file.

Layout of a checkpoint dict (``FORMAT_VERSION`` 1)::

    kind            a key of ``KINDS``: "env" | "robot" | "grain" | "pose_diffusion"
    config          predictor config (nested dict, see EnvPredictorConfig / RobotPredictorConfig)
    normalizer      Normalizer.to_dict()
    dataset_hash    hash of the training HDF5 file
    epoch           completed epochs
    model           state_dict
    optimizer, scaler, train_config, history   (training state, optional)

A trained predictor's ``model.pt`` and the training loop's epoch checkpoints (``epoch_0007.pt``,
for resume; named, listed and pruned in :mod:`diffusivegrain.training.checkpoints`) share this
layout. Reading one needs nothing from ``training``.
"""
from __future__ import annotations

import hashlib
import os
import zipfile
from pathlib import Path
from typing import Any

import torch

from ..utils.atomic import atomic_path
from .base import Predictor
from .device import detect_device
from .env_predictor import EnvPredictor, EnvPredictorConfig
from .grain import GRAINConfig, GRAINPredictor
from .normalizer import Normalizer
from .pose_diffusion import PoseDiffusionConfig, PoseDiffusionPredictor
from .robot_predictor import RobotPredictor, RobotPredictorConfig
from ..utils.errors import ProjectError

# Every trainable network by checkpoint ``kind``: (model class, config class). A new model is its
# own file plus one entry here.
KINDS: dict[str, tuple[type[Predictor], type]] = {
    "env": (EnvPredictor, EnvPredictorConfig),
    "robot": (RobotPredictor, RobotPredictorConfig),
    "grain": (GRAINPredictor, GRAINConfig),
    "pose_diffusion": (PoseDiffusionPredictor, PoseDiffusionConfig),
}

FORMAT_VERSION = 1
REQUIRED = ("format_version", "kind", "config", "normalizer", "dataset_hash", "epoch", "model")
# Settings that only affect sampling; a checkpoint may be used with other values.
INFERENCE_FIELDS = frozenset({"diffusion.sampler", "diffusion.num_inference_steps", "diffusion.ddim_eta"})


class CheckpointError(ProjectError, ValueError):
    """A checkpoint file is unreadable or malformed; names the file and field."""

    hint = "restore the file (dvc checkout) or retrain it with its stage (dvc repro)"

    def __init__(self, path: str | os.PathLike, field: str, msg: str):
        self.path, self.field = str(path), field
        super().__init__(f"{path}: field {field!r}: {msg}")


class CheckpointConfigError(CheckpointError):
    """The checkpoint does not match the config it is loaded against."""

    def __init__(self, path, field: str, found: Any, expected: Any):
        self.found, self.expected = found, expected
        super().__init__(path, field, f"checkpoint has {found!r}, config expects {expected!r}")


def flatten(d: dict, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = list(v) if isinstance(v, tuple) else v
    return out


def file_hash(path: str | os.PathLike, algo: str = "md5", chunk: int = 1 << 22) -> str:
    """Hash of a file's bytes (md5, as DVC uses), e.g. of the training HDF5."""
    h = hashlib.new(algo)
    with open(path, "rb") as f:
        while b := f.read(chunk):
            h.update(b)
    return f"{algo}:{h.hexdigest()}"


def files_hash(paths) -> str:
    """``file_hash`` of one file; of several (trained on together), the md5 of their hashes in order."""
    paths = [paths] if isinstance(paths, (str, os.PathLike)) else list(paths)
    if len(paths) == 1:
        return file_hash(paths[0])
    return "md5:" + hashlib.md5("|".join(file_hash(p) for p in paths).encode()).hexdigest()


def check_config(ckpt: dict, expected: dict, path: str | os.PathLike = "<checkpoint>",
                 ignore: frozenset[str] = INFERENCE_FIELDS) -> None:
    """Raise CheckpointConfigError on the first field where ``ckpt['config']`` differs from ``expected``."""
    found, want = flatten(ckpt["config"]), flatten(expected)
    for key in sorted(set(found) | set(want)):
        if key in ignore:
            continue
        if found.get(key, "<missing>") != want.get(key, "<missing>"):
            raise CheckpointConfigError(path, f"config.{key}", found.get(key, "<missing>"), want.get(key, "<missing>"))


def save_checkpoint(path: str | os.PathLike, predictor: Predictor, dataset_hash: str, epoch: int,
                    **training_state: Any) -> Path:
    """Write atomically (temp file, fsync, os.replace). ``training_state``: optimizer, scaler, ..."""
    model = predictor.module if hasattr(predictor, "module") else predictor  # unwrap DDP
    ckpt = {
        "format_version": FORMAT_VERSION,
        "kind": model.kind,
        "config": model.config_dict(),
        "normalizer": model.normalizer.to_dict(),
        "dataset_hash": dataset_hash,
        "epoch": int(epoch),
        "model": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        **training_state,
    }
    return write_torch_dict(path, ckpt)


def write_torch_dict(path: str | os.PathLike, obj: dict) -> Path:
    """``torch.save`` atomically (temp file, then rename). Saved through a file object, so the
    archive's internal folder is torch's fixed "archive", not the random temp name: the same
    content gives the same bytes."""
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        torch.save(obj, f)
    return path


def read_torch_dict(path: str | os.PathLike, required, error=None, missing: str = "missing",
                    map_location: str | torch.device = "cpu") -> dict:
    """A torch file holding a dict with the ``required`` keys; ``error(path, field, msg)`` (default
    :class:`CheckpointError`) names the file and field of anything wrong."""
    error = error or CheckpointError
    path = Path(path)
    if not path.is_file():
        raise error(path, "<file>", "not found")
    try:
        d = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as e:  # truncated / not a torch file
        raise error(path, "<file>", _unreadable(path, e)) from None
    if not isinstance(d, dict):
        raise error(path, "<root>", f"expected a dict, got {type(d).__name__}")
    for k in required:
        if k not in d:
            raise error(path, k, missing)
    return d


def _unreadable(path: Path, e: Exception) -> str:
    """Why torch could not read ``path``: a zip archive (torch's format) cut short reads
    "truncated", anything else "not a torch file"."""
    size = path.stat().st_size
    with open(path, "rb") as f:
        head = f.read(4)
    if head == b"PK\x03\x04" and not zipfile.is_zipfile(path):
        return f"truncated ({size} bytes; the archive's end is missing: an interrupted copy or write)"
    if size == 0:
        return "empty (0 bytes)"
    if head[:2] != b"PK":
        return f"not a torch model file ({size} bytes, starts with {head!r})"
    return f"unreadable ({type(e).__name__}: {' '.join(str(e).split())})"


def load_checkpoint(path: str | os.PathLike, map_location: str | torch.device = "cpu") -> dict:
    ckpt = read_torch_dict(path, REQUIRED, map_location=map_location)
    if ckpt["format_version"] != FORMAT_VERSION:
        raise CheckpointError(path, "format_version", f"{ckpt['format_version']} != {FORMAT_VERSION}")
    if ckpt["kind"] not in KINDS:
        raise CheckpointError(path, "kind", f"unknown kind {ckpt['kind']!r} (known: {sorted(KINDS)})")
    return ckpt


def build_predictor(config: dict, kind: str, normalizer: Normalizer) -> Predictor:
    if kind not in KINDS:
        raise ValueError(f"unknown predictor kind {kind!r} (known: {sorted(KINDS)})")
    model_cls, cfg_cls = KINDS[kind]
    return model_cls(cfg_cls(**config), normalizer)


def load_state_into(model: Predictor, state: dict, path: str | os.PathLike) -> None:
    """load_state_dict, with shape / key mismatches reported as CheckpointConfigError."""
    own = model.state_dict()
    for k in sorted(set(own) | set(state)):
        if k not in state or k not in own:
            raise CheckpointConfigError(path, f"model.{k}", "present" if k in state else "<missing>",
                                        "present" if k in own else "<missing>")
        if tuple(state[k].shape) != tuple(own[k].shape):
            raise CheckpointConfigError(path, f"model.{k}.shape", tuple(state[k].shape), tuple(own[k].shape))
    model.load_state_dict(state)


def load_predictor(path: str | os.PathLike, expected_config: dict | None = None, expected_kind: str | None = None,
                   map_location: str | torch.device | None = None, inference: dict | None = None) -> Predictor:
    """A ready predictor in eval mode with ``predict(state_mm, action)``.

    ``expected_config``: raise CheckpointConfigError if the checkpoint disagrees with it.
    ``inference``: override sampling settings, e.g. ``{"sampler": "ddim", "num_inference_steps": 10}``.
    ``map_location`` defaults to the detected device.
    """
    if map_location is None:
        map_location = detect_device()
    ckpt = load_checkpoint(path, "cpu")
    if expected_kind is not None and ckpt["kind"] != expected_kind:
        raise CheckpointConfigError(path, "kind", ckpt["kind"], expected_kind)
    if expected_config is not None:
        check_config(ckpt, expected_config, path)
    return predictor_from_part(ckpt, path, inference).to(map_location).eval()


PART_FIELDS = ("kind", "config", "normalizer", "dataset_hash", "model")


def predictor_part(predictor: Predictor, dataset_hash: str) -> dict[str, Any]:
    """What a world-model file keeps of a predictor: kind, config, normaliser, dataset hash, weights."""
    model = predictor.module if hasattr(predictor, "module") else predictor
    return {"kind": model.kind, "config": model.config_dict(), "normalizer": model.normalizer.to_dict(),
            "dataset_hash": dataset_hash, "model": {k: v.detach().cpu() for k, v in model.state_dict().items()}}


def predictor_from_part(part: dict, path: str | os.PathLike, inference: dict | None = None) -> Predictor:
    """A predictor (eval mode, CPU) from a checkpoint dict or a world-model file's part."""
    for k in PART_FIELDS:
        if k not in part:
            raise CheckpointError(path, k, "missing")
    if part["kind"] not in KINDS:
        raise CheckpointError(path, "kind", f"unknown kind {part['kind']!r} (known: {sorted(KINDS)})")
    config = part["config"]
    if inference:
        if "diffusion" not in config:
            raise ValueError(f"{path}: inference overrides only apply to diffusion predictors, not {part['kind']!r}")
        config = {**config, "diffusion": {**config["diffusion"], **inference}}
    try:
        normalizer = Normalizer.from_dict(part["normalizer"])
        model = build_predictor(config, part["kind"], normalizer)
    except (TypeError, ValueError) as e:
        raise CheckpointError(path, "config", str(e)) from e
    load_state_into(model, part["model"], path)
    return model.eval()
