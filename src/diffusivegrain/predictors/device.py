"""The device a predictor runs on: loading a model file (``model_file.load_predictor``) and
training (``training.loop``) pick it the same way."""
from __future__ import annotations

import os

import torch


def detect_device(prefer: str | None = None) -> torch.device:
    """``prefer`` ('cpu', 'cuda', 'cuda:1', 'mps') if given and available, else CUDA > MPS > CPU."""
    if prefer:
        dev = torch.device(prefer)
        if dev.type == "cuda" and not torch.cuda.is_available():
            raise RuntimeError(f"device {prefer!r} requested but CUDA is not available")
        return dev
    if torch.cuda.is_available():
        return torch.device("cuda", int(os.environ.get("LOCAL_RANK", 0)))
    if getattr(torch.backends, "mps", None) is not None and torch.backends.mps.is_available():
        return torch.device("mps")
    return torch.device("cpu")
