"""MLflow tracking: a shared pipeline run, a parent run, predictors logged as MLflow models."""

import numpy as np
import pytest
import torch

from diffusivegrain import tracking
from diffusivegrain.predictors import Normalizer, RobotPredictor, RobotPredictorConfig, UNetConfig


@pytest.fixture
def store(tmp_path, monkeypatch):
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")
    monkeypatch.setenv("DIFFUSIVEGRAIN_ROOT", str(tmp_path))
    tracking.repo_root.cache_clear()
    yield tmp_path
    tracking.repo_root.cache_clear()


def test_stages_of_one_pipeline_run_share_a_parent(store, monkeypatch):
    monkeypatch.setenv(tracking.PIPELINE_RUN_ENV, "run-A")
    monkeypatch.setattr(tracking, "process_seconds", lambda: 0.0)  # each stage "starts" at its run
    with tracking.stage_run("capture", "smoke"):
        pass
    with tracking.stage_run("convert", "smoke"):
        pass
    monkeypatch.setenv(tracking.PIPELINE_RUN_ENV, "run-B")
    with tracking.stage_run("capture", "smoke"):
        pass
    tracking.finish_pipeline_run("run-A")
    import mlflow

    runs = mlflow.search_runs(experiment_names=[tracking.EXPERIMENT])
    parents = runs[runs["tags.kind"] == "pipeline"]
    stages = runs[runs["tags.kind"] == "stage"]
    assert sorted(parents["tags.pipeline_run"]) == ["run-A", "run-B"]
    a = parents[parents["tags.pipeline_run"] == "run-A"].iloc[0]
    assert a["status"] == "FINISHED"
    a_children = stages[stages["tags.mlflow.parentRunId"] == a["run_id"]]
    assert sorted(a_children["tags.dvc.stage"]) == ["capture", "convert"]
    assert set(a_children["tags.pipeline_run"]) == {"run-A"}
    times = tracking.stage_seconds("run-A")  # the report page's stage wall times: this run's stages only
    assert [st for st, _ in times] == ["capture", "convert"] and all(0 <= t < 60 for _, t in times)


def test_a_stage_counts_from_its_process_start_and_has_one_row(store, monkeypatch):
    """A stage that logs after its work, in several runs (one per batch), is timed from its start."""
    monkeypatch.setenv(tracking.PIPELINE_RUN_ENV, "run-C")
    monkeypatch.setattr(tracking, "process_seconds", lambda: 100.0)  # started 100 s before its first run
    for batch in ("a", "b", "c"):
        with tracking.stage_run("policy", "smoke", tags={"batch": batch}):
            pass
    with tracking.stage_run("report", "smoke"):
        pass
    times = tracking.stage_seconds("run-C")
    assert [st for st, _ in times] == ["policy", "report"]
    assert 100.0 <= times[0][1] < 160.0


def test_pipeline_run_id_is_the_same_in_one_process_tree(monkeypatch):
    monkeypatch.delenv(tracking.PIPELINE_RUN_ENV, raising=False)
    assert tracking.pipeline_run_id() == tracking.pipeline_run_id()


def test_stages_under_one_dvc_process_share_its_id(tmp_path, monkeypatch):
    """Each stage is a child process of ``dvc``; the id names that process and not the wall clock."""
    import subprocess
    import sys

    monkeypatch.delenv(tracking.PIPELINE_RUN_ENV, raising=False)
    stage = "from diffusivegrain.tracking import pipeline_run_id; print(pipeline_run_id())"
    dvc = tmp_path / "dvc"
    dvc.write_text(f"import subprocess, sys, time\n"
                   f"for _ in range(2):\n"
                   f"    subprocess.run([sys.executable, '-c', {stage!r}], check=True)\n"
                   f"    time.sleep(1.1)\n")
    out = subprocess.run([sys.executable, str(dvc)], capture_output=True, text=True, check=True).stdout.split()
    assert len(out) == 2 and out[0] == out[1] and out[0].startswith("dvc-"), out


def test_predictor_logged_as_model_with_signature(store, monkeypatch):
    monkeypatch.setenv(tracking.PIPELINE_RUN_ENV, "run-D")
    torch.manual_seed(0)
    norm = Normalizer((-40.0, 120.0), (-120.0, 120.0))
    predictor = RobotPredictor(RobotPredictorConfig(UNetConfig(4, 1, 4, [1, 2], 1, 0.0, None)), norm)
    state = torch.rand(1, 1, 16, 16) * 20.0
    action = torch.rand(1, 3, 16, 16) * 2 - 1
    with tracking.stage_run("train_robot", "smoke") as mlf:
        info = tracking.log_predictor(mlf, predictor, state, action, "f_r")
    assert info.signature.inputs.to_dict()[0]["tensor-spec"]["shape"] == (-1, 4, 16, 16)
    assert info.signature.outputs.to_dict()[0]["tensor-spec"]["shape"] == (-1, 1, 16, 16)
    import mlflow.pytorch

    loaded = mlflow.pytorch.load_model(info.model_uri)
    x = torch.cat([state, action], 1)
    np.testing.assert_allclose(loaded(x).numpy(), predictor.predict(state, action).numpy(), rtol=1e-5, atol=1e-5)
    with pytest.raises(ValueError, match=r"\(B, 4, H, W\)"):
        loaded(state)
