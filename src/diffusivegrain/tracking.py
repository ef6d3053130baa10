"""MLflow tracking: one run per pipeline stage in a SQLite store at the repo root.

The store path comes from the git top level, never the cwd, so ``dvc exp run --temp`` runs land in
the same database; artifacts go to ``mlartifacts/`` beside it. Every run is tagged with the DVC
stage, the git SHA, the size and ``pipeline_run``, and is a child of that pipeline run's parent run,
so one ``dvc repro`` shows as one unit in the UI.
"""
from __future__ import annotations

import os
import socket
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

from .utils.repo import git_sha, repo_root

EXPERIMENT = "diffusivegrain"
PIPELINE_RUN_ENV = "DIFFUSIVEGRAIN_PIPELINE_RUN"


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


def _proc_stat(pid: int) -> tuple[int, int] | None:
    """(parent pid, start time in clock ticks since boot) of a Linux process, from /proc."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        fields = stat[stat.rindex(")") + 2 :].split()
        return int(fields[1]), int(fields[19])
    except (OSError, ValueError, IndexError):
        return None


def _boot_id() -> str:
    try:
        return Path("/proc/sys/kernel/random/boot_id").read_text().strip()[:8]
    except OSError:
        return "noboot"


_IMPORTED = time.monotonic()


def process_seconds() -> float:
    """Wall seconds since this process started (on the boot clock; since import where /proc is absent)."""
    info = _proc_stat(os.getpid())
    try:
        uptime = float(Path("/proc/uptime").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        info = None
    if info is None:
        return time.monotonic() - _IMPORTED
    return max(0.0, uptime - info[1] / os.sysconf("SC_CLK_TCK"))


def _is_dvc(pid: int) -> bool:
    try:
        argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return False
    return any(Path(a.decode(errors="replace")).name == "dvc" for a in argv[:3])


def pipeline_run_id() -> str:
    """The id shared by every stage of one pipeline invocation.

    ``$DIFFUSIVEGRAIN_PIPELINE_RUN`` if set; else the ``dvc`` process this stage runs under (boot,
    pid and start tick, so two ``dvc repro`` calls are two units); else this process alone. Start
    ticks count from boot, so a wall-clock step while the pipeline runs does not split it.
    """
    env = os.environ.get(PIPELINE_RUN_ENV)
    if env:
        return env
    host, boot = socket.gethostname(), _boot_id()
    pid = os.getpid()
    while pid > 1:
        info = _proc_stat(pid)
        if info is None:
            break
        if _is_dvc(pid):
            return f"dvc-{host}-{boot}-{pid}-{info[1]}"
        pid = info[0]
    own = _proc_stat(os.getpid())
    return f"standalone-{host}-{boot}-{os.getpid()}-{own[1] if own else int(_IMPORTED)}"


def _setup() -> Any:
    os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
    import mlflow

    mlflow.set_tracking_uri(tracking_uri())
    if mlflow.get_experiment_by_name(EXPERIMENT) is None:
        mlflow.create_experiment(EXPERIMENT, artifact_location=artifact_root().as_uri())
    mlflow.set_experiment(EXPERIMENT)
    return mlflow


def parent_run(mlflow: Any, run_id: str, size: str) -> str:
    """The parent run of pipeline run ``run_id`` (created by its first stage); returns its MLflow id."""
    client = mlflow.MlflowClient()
    exp = mlflow.get_experiment_by_name(EXPERIMENT)
    found = client.search_runs([exp.experiment_id], f"tags.pipeline_run = '{run_id}' and tags.kind = 'pipeline'",
                               max_results=1)
    if found:
        return found[0].info.run_id
    run = client.create_run(exp.experiment_id, run_name=f"pipeline-{size}-{run_id}",
                            tags={"kind": "pipeline", "pipeline_run": run_id, "size": size, "git.sha": git_sha()})
    return run.info.run_id


def finish_pipeline_run(run_id: str | None = None) -> None:
    """Mark the pipeline's parent run finished (the last stage, ``report``, calls this)."""
    mlflow = _setup()
    run_id = run_id or pipeline_run_id()
    client = mlflow.MlflowClient()
    exp = mlflow.get_experiment_by_name(EXPERIMENT)
    for r in client.search_runs([exp.experiment_id], f"tags.pipeline_run = '{run_id}' and tags.kind = 'pipeline'"):
        client.set_terminated(r.info.run_id, "FINISHED")


@contextmanager
def stage_run(stage: str, size: str, params: dict | None = None, tags: dict | None = None) -> Iterator[Any]:
    """Open an MLflow run for one stage and yield the ``mlflow`` module for logging."""
    mlflow = _setup()
    run_id = pipeline_run_id()
    parent = parent_run(mlflow, run_id, size)
    all_tags = {
        "dvc.stage": stage,
        "git.sha": git_sha(),
        "size": size,
        "pipeline_run": run_id,
        "kind": "stage",
        "stage.process_start_ms": str(int(time.time() * 1e3 - process_seconds() * 1e3)),
        "mlflow.parentRunId": parent,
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


def stage_seconds(run_id: str | None = None) -> list[tuple[str, float]]:
    """(stage, wall seconds) of the stages this pipeline run ran, in the order they started (from
    MLflow; stages DVC skipped as up to date have no run here).

    A stage counts from its process's start (tag ``stage.process_start_ms``) to the end of its last
    run, so a stage that logs after its work, or logs several runs (one per model or batch), has
    one row with its whole time."""
    mlflow = _setup()
    client = mlflow.MlflowClient()
    exp = mlflow.get_experiment_by_name(EXPERIMENT)
    runs = client.search_runs([exp.experiment_id],
                              f"tags.pipeline_run = '{run_id or pipeline_run_id()}' and tags.kind = 'stage'",
                              max_results=5000)
    span: dict[str, tuple[float, float, float]] = {}  # stage -> (process start, first run start, last end)
    for r in runs:
        if not r.info.end_time:
            continue
        start = float(r.data.tags.get("stage.process_start_ms", r.info.start_time))
        stage = r.data.tags.get("dvc.stage", "?")
        lo, first, hi = span.get(stage, (start, r.info.start_time, r.info.end_time))
        span[stage] = (min(lo, start), min(first, r.info.start_time), max(hi, r.info.end_time))
    order = sorted(span.items(), key=lambda kv: kv[1][1])
    return [(stage, (hi - lo) / 1e3) for stage, (lo, _, hi) in order]


def log_predictor(mlflow: Any, predictor: Any, state_mm: Any, action: Any, name: str) -> Any:
    """Log a predictor as an MLflow PyTorch model, with signature and input example.

    The logged module takes one float32 tensor (B, 4, H, W): channel 0 the height map I_t in mm,
    channels 1-3 the action image A_t in [-1, 1]; it returns I_{t+1} in mm (B, 1, H, W), as
    ``Predictor.predict`` does. ``state_mm`` (B,1,H,W) and ``action`` (B,3,H,W) are the example.
    """
    import torch
    from mlflow.models import infer_signature

    from .utils.logged_model import PredictorModule

    module = PredictorModule(predictor).eval()
    example = torch.cat([torch.as_tensor(state_mm, dtype=torch.float32),
                         torch.as_tensor(action, dtype=torch.float32)], dim=1)
    with torch.no_grad():
        out = module(example)
    signature = infer_signature(example.numpy(), out.numpy())
    return mlflow.pytorch.log_model(module, name=name, signature=signature, input_example=example.numpy(),
                                    pip_requirements=[f"torch=={torch.__version__.split('+')[0]}"],
                                    serialization_format="pickle")
