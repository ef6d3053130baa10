"""Epoch checkpoints of a training run: where they live, which is the latest, pruning, and the
check that a run may resume from one.

A run folder holds ``epoch_0007.pt`` (periodic, for resume) and ``model.pt`` (final), both in the
model-file layout of :mod:`diffusivegrain.predictors.model_file`.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

from ..predictors.base import Predictor
from ..predictors.model_file import CheckpointConfigError, check_config

_EPOCH_RE = re.compile(r"^epoch_(\d+)\.pt$")


def check_resume(ck: dict, predictor: Predictor, dataset_hash: str, path: str | os.PathLike) -> None:
    """Raise CheckpointConfigError unless the checkpoint ``ck`` (read from ``path``) was trained
    with ``predictor``'s config, kind and normaliser on the data of ``dataset_hash``."""
    check_config(ck, predictor.config_dict(), path)
    if ck["kind"] != predictor.kind:
        raise CheckpointConfigError(path, "kind", ck["kind"], predictor.kind)
    if ck["dataset_hash"] != dataset_hash:
        raise CheckpointConfigError(path, "dataset_hash", ck["dataset_hash"], dataset_hash)
    if ck["normalizer"] != predictor.normalizer.to_dict():
        raise CheckpointConfigError(path, "normalizer", ck["normalizer"], predictor.normalizer.to_dict())


def epoch_path(run_dir: str | os.PathLike, epoch: int) -> Path:
    return Path(run_dir) / f"epoch_{epoch:04d}.pt"


def list_checkpoints(run_dir: str | os.PathLike) -> list[tuple[int, Path]]:
    d = Path(run_dir)
    if not d.is_dir():
        return []
    found = [(int(m.group(1)), p) for p in d.iterdir() if (m := _EPOCH_RE.match(p.name))]
    return sorted(found)


def latest_checkpoint(run_dir: str | os.PathLike) -> Path | None:
    cks = list_checkpoints(run_dir)
    return cks[-1][1] if cks else None


def prune_checkpoints(run_dir: str | os.PathLike, keep_last: int) -> None:
    for _, p in list_checkpoints(run_dir)[:-keep_last] if keep_last > 0 else []:
        p.unlink(missing_ok=True)
