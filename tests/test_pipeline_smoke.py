"""The whole DVC pipeline at the smoke size, in a copy of the repository (what `dvc repro` runs)."""
import subprocess

import pytest
import yaml

from smoke_clone import ROOT, smoke_clone, smoke_env


@pytest.mark.slow
@pytest.mark.timeout(1300)
def test_dvc_repro_smoke(tmp_path):
    repo = smoke_clone(tmp_path / "repo")
    env = smoke_env(repo)
    p = subprocess.run(["dvc", "repro"], cwd=repo, env=env, capture_output=True, text=True, timeout=1200)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    for out in ("raw/smoke/manifest.json", "reports/smoke/fig3_pre_experiments.png", "reports/smoke/pre_experiments.json",
                "reports/smoke/convert_report.json", "reports/smoke/README.md", "reports/smoke/summary.json",
                "processed/smoke/manipulator.h5", "processed/smoke/robot_augmented.h5", "models/smoke/env/model.pt",
                "models/smoke/robot/model.pt", "models/smoke/worldmodels/diffusivegrain.pt", "models/smoke/grain/grain.pt",
                "models/smoke/pose_diffusion/pose_diffusion.pt", "models/smoke/e2e/e2e_diffusion.pt",
                "reports/smoke/table3.md", "reports/smoke/table3_metrics.json", "reports/smoke/fig10_error_vs_gap.png"):
        assert (repo / out).exists(), out
    import json

    eaa = json.loads((repo / "reports/smoke/table3_metrics.json").read_text())["eaa"]
    assert eaa["eaa_n"] > 0 and eaa["eaa_change_mm_median"] >= 0.0  # what EAA changes, on the test samples
    assert "EAA on these samples" in (repo / "reports/smoke/table3.md").read_text()
    committed = [f for f in (ROOT / "reports/default").rglob("*") if f.is_file()]
    for f in committed:  # a smoke run never overwrites the default's reports
        rel = f.relative_to(ROOT)
        assert (repo / rel).read_bytes() == f.read_bytes(), str(rel)
    import mlflow

    mlflow.set_tracking_uri(f"sqlite:///{repo / 'mlflow.db'}")
    runs = mlflow.search_runs(experiment_names=["diffusivegrain"])
    stages = runs[runs["tags.kind"] == "stage"]
    assert set(stages["tags.dvc.stage"]) == set(yaml.safe_load((repo / "dvc.yaml").read_text())["stages"])
    assert set(runs["tags.size"]) == {"smoke"}
    parent = runs[runs["tags.kind"] == "pipeline"]
    assert len(parent) == 1 and parent.iloc[0]["status"] == "FINISHED"  # one dvc repro, one unit
    assert set(stages["tags.mlflow.parentRunId"]) == {parent.iloc[0]["run_id"]}
    convert = stages[stages["tags.dvc.stage"] == "convert"].iloc[0]["run_id"]
    samples = {a.path for a in mlflow.MlflowClient().list_artifacts(convert, "samples")}
    assert samples == {f"samples/{d}_samples.png" for d in ("manipulator", "robot", "experiment", "spacing")}  # real names
    again = subprocess.run(["dvc", "status"], cwd=repo, env=env, capture_output=True, text=True)
    assert "up to date" in again.stdout
