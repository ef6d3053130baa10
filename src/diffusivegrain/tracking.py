"""MLflow tracking: one run per pipeline stage in a SQLite store at the repo root.

The store path comes from the git top level, never the cwd, so ``dvc exp run --temp`` runs land in
the same database. Every run is tagged with the DVC stage, the git SHA and the size.
"""
from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

from .utils.repo import git_sha, repo_root

EXPERIMENT = "diffusivegrain"


def tracking_uri() -> str:
    uri = os.environ.get("MLFLOW_TRACKING_URI")
    return uri if uri else f"sqlite:///{repo_root() / 'mlflow.db'}"


def artifact_root() -> Path:
    return repo_root() / "mlartifacts"


def _flatten(d: dict, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


@contextmanager
def stage_run(stage: str, size: str, params: dict | None = None, tags: dict | None = None) -> Iterator[Any]:
    """Open an MLflow run for one stage and yield the ``mlflow`` module for logging."""
    os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
    import mlflow

    mlflow.set_tracking_uri(tracking_uri())
    if mlflow.get_experiment_by_name(EXPERIMENT) is None:
        mlflow.create_experiment(EXPERIMENT, artifact_location=artifact_root().as_uri())
    mlflow.set_experiment(EXPERIMENT)
    all_tags = {
        "dvc.stage": stage,
        "git.sha": git_sha(),
        "size": size,
        "dvc.exp_name": os.environ.get("DVC_EXP_NAME", ""),
        **(tags or {}),
    }
    with mlflow.start_run(run_name=f"{stage}-{size}", tags=all_tags):
        if params:
            flat = {k: str(v)[:500] for k, v in _flatten(params).items()}
            items = list(flat.items())
            for i in range(0, len(items), 100):
                mlflow.log_params(dict(items[i : i + 100]))
        yield mlflow
