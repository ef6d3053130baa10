"""Locate the project's root from anywhere, including ``dvc exp run --temp`` workspaces."""
from __future__ import annotations

import os
import subprocess
from functools import lru_cache
from pathlib import Path


@lru_cache(maxsize=None)
def repo_root() -> Path:
    """The main checkout's top level.

    ``dvc exp run --temp`` runs stages in ``<repo>/.dvc/tmp/exps/<tmp>/``, a separate clone; results
    that must outlive it (the MLflow store) belong to the enclosing checkout.
    """
    env = os.environ.get("DIFFUSIVEGRAIN_ROOT")
    if env:
        return Path(env).resolve()
    try:
        top = subprocess.run(
            ["git", "rev-parse", "--show-toplevel"], capture_output=True, text=True, check=True
        ).stdout.strip()
        root = Path(top)
    except (subprocess.CalledProcessError, FileNotFoundError):
        root = Path.cwd()
    parts = root.resolve().parts
    if ".dvc" in parts:
        i = parts.index(".dvc")
        if parts[i + 1 : i + 3] == ("tmp", "exps"):
            root = Path(*parts[:i])
    return root.resolve()


def git_sha() -> str:
    try:
        return subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
    except (subprocess.CalledProcessError, FileNotFoundError):
        return "unknown"


SIZE_PLACEHOLDER = "${size}"


def size_path(params: dict, path: str | os.PathLike) -> Path:
    """``path`` with ``${size}`` replaced by the params' size, as dvc.yaml writes its outputs:
    ``models/${size}/env`` -> ``models/default/env``. Each size keeps its raw trials, processed
    data, models, rollouts and reports in its own folder, beside the other sizes'."""
    return Path(str(path).replace(SIZE_PLACEHOLDER, str(params["size"])))


def reports_dir(params: dict) -> Path:
    """Where a stage writes its reports: ``reports/<size>/``, so one size never overwrites another's."""
    return size_path(params, "reports/${size}")
