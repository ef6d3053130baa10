"""A copy of the repository's tracked files, as a fresh git repo at the smoke size (for pipeline tests)."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def smoke_env(repo: Path) -> dict:
    """The environment of a pipeline run in ``repo``: its own ``src/``, its own MLflow store."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("DIFFUSIVEGRAIN_ROOT", "MLFLOW_TRACKING_URI", "DIFFUSIVEGRAIN_PIPELINE_RUN")}
    return {**env, "PATH": f"{Path(sys.executable).parent}:{os.environ['PATH']}", "PYTHONPATH": str(repo / "src"),
            "DVC_NO_ANALYTICS": "1", "OMP_NUM_THREADS": "1", "GIT_AUTHOR_NAME": "ci",
            "GIT_AUTHOR_EMAIL": "ci@localhost", "GIT_COMMITTER_NAME": "ci", "GIT_COMMITTER_EMAIL": "ci@localhost"}


def smoke_clone(repo: Path) -> Path:
    """Copy ``git ls-files`` into ``repo``, select ``size: smoke``, commit; returns ``repo``."""
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    for f in files:
        if (ROOT / f).is_file():
            (repo / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, repo / f)
    params = yaml.safe_load((repo / "params.yaml").read_text())
    text = (repo / "params.yaml").read_text().replace(f"\nsize: {params['size']}\n", "\nsize: smoke\n", 1)
    (repo / "params.yaml").write_text(text)
    env = smoke_env(repo)
    for cmd in (["git", "init", "-q"], ["git", "add", "-A"], ["git", "commit", "-qm", "copy"]):
        subprocess.run(cmd, cwd=repo, env=env, check=True)
    return repo


def add_test_size(repo: Path, name: str, like: str = "smoke") -> None:
    """Add size ``name`` to the clone's ``params_sizes.yaml``, with the settings of ``like``, and commit.

    A test size lives in the clone alone: same settings, its own folders (raw/<name>/, models/<name>/,
    ...), so every stage runs again for it, as for a new size.
    """
    path = repo / "params_sizes.yaml"
    doc = yaml.safe_load(path.read_text())
    doc["sizes"][name] = doc["sizes"][like]
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    env = smoke_env(repo)
    for cmd in (["git", "add", "params_sizes.yaml"], ["git", "commit", "-qm", f"test size {name}"]):
        subprocess.run(cmd, cwd=repo, env=env, check=True)
