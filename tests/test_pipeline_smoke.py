"""The whole DVC pipeline at the smoke size, in a copy of the repository (what `dvc repro` runs)."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_dvc_repro_smoke(tmp_path):
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    repo = tmp_path / "repo"
    for f in files:
        if (ROOT / f).is_file():
            (repo / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, repo / f)
    params = yaml.safe_load((repo / "params.yaml").read_text())
    text = (repo / "params.yaml").read_text().replace(f"\nsize: {params['size']}\n", "\nsize: smoke\n", 1)
    (repo / "params.yaml").write_text(text)
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}:{os.environ['PATH']}", "DVC_NO_ANALYTICS": "1",
           "GIT_AUTHOR_NAME": "ci", "GIT_AUTHOR_EMAIL": "ci@localhost", "GIT_COMMITTER_NAME": "ci",
           "GIT_COMMITTER_EMAIL": "ci@localhost"}
    for cmd in (["git", "init", "-q"], ["git", "add", "-A"], ["git", "commit", "-qm", "copy"]):
        subprocess.run(cmd, cwd=repo, env=env, check=True)
    p = subprocess.run(["dvc", "repro"], cwd=repo, env=env, capture_output=True, text=True, timeout=1200)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    for out in ("raw/manifest.json", "reports/fig3_pre_experiments.png", "reports/pre_experiments.json",
                "processed/manipulator.h5", "processed/robot_augmented.h5", "models/env/model.pt",
                "models/robot/model.pt", "models/worldmodels/diffusivegrain.pt", "models/grain/grain.pt",
                "models/pose_diffusion/pose_diffusion.pt", "models/e2e/e2e_diffusion.pt", "reports/smoke/table3.md",
                "reports/smoke/table3_metrics.json", "reports/smoke/fig10_error_vs_gap.png"):
        assert (repo / out).exists(), out
    import mlflow

    mlflow.set_tracking_uri(f"sqlite:///{repo / 'mlflow.db'}")
    runs = mlflow.search_runs(experiment_names=["diffusivegrain"])
    stages = set(yaml.safe_load((repo / "dvc.yaml").read_text())["stages"])
    assert set(runs["tags.dvc.stage"]) == stages  # every stage logs its run
    assert set(runs["tags.size"]) == {"smoke"}
    again = subprocess.run(["dvc", "status"], cwd=repo, env=env, capture_output=True, text=True)
    assert "up to date" in again.stdout
