"""Sizes side by side: after a run at smoke and one at a second tiny size, switching back to smoke
runs no stage and brings back smoke's data, models and reports as they were; so does switching to
the second size again."""
import hashlib
import subprocess
from pathlib import Path

import pytest
import yaml

from smoke_clone import add_test_size, smoke_clone, smoke_env

TWIN = "smoke_twin"  # test-only size: smoke's settings under another name (tests/smoke_clone.add_test_size)
FOLDERS = ("raw", "processed", "models", "rollouts", "reports")


def exp_run(repo: Path, size: str) -> str:
    p = subprocess.run(["dvc", "exp", "run", "-S", f"size={size}"], cwd=repo, env=smoke_env(repo),
                       capture_output=True, text=True, timeout=1500)
    log = p.stdout + p.stderr
    assert p.returncode == 0, f"dvc exp run -S size={size} failed\n{log[-3000:]}"
    return log


def contents(repo: Path, size: str) -> dict[str, str]:
    """{path: md5} of every file in the size's folders."""
    return {str(f.relative_to(repo)): hashlib.md5(f.read_bytes()).hexdigest()
            for d in FOLDERS for f in sorted((repo / d / size).rglob("*")) if f.is_file()}


def assert_nothing_ran(log: str, size: str, stages: list[str]) -> None:
    assert "Running stage" not in log, log[-3000:]
    assert all(f"Stage '{s}@{size}' didn't change, skipping" in log for s in stages), log[-3000:]


@pytest.mark.slow
@pytest.mark.timeout(3600)
def test_switching_back_to_a_size_runs_no_stage(tmp_path):
    repo = smoke_clone(tmp_path / "repo")
    add_test_size(repo, TWIN)
    stages = list(yaml.safe_load((repo / "dvc.yaml").read_text())["stages"])

    first = exp_run(repo, "smoke")
    assert all(f"Running stage '{s}@smoke'" in first for s in stages), first[-3000:]
    smoke = contents(repo, "smoke")
    assert any(p.startswith("models/smoke/") for p in smoke) and "raw/smoke/manifest.json" in smoke

    other = exp_run(repo, TWIN)
    assert all(f"Running stage '{s}@{TWIN}'" in other for s in stages), other[-3000:]
    twin = contents(repo, TWIN)
    assert (repo / "reports/smoke/summary.json").is_file()  # the committed reports stay in place

    assert_nothing_ran(exp_run(repo, "smoke"), "smoke", stages)
    assert contents(repo, "smoke") == smoke  # checked out from the DVC cache, nothing rewritten
    status = subprocess.run(["dvc", "status"], cwd=repo, env=smoke_env(repo), capture_output=True, text=True)
    assert "Data and pipelines are up to date" in status.stdout, status.stdout

    assert_nothing_ran(exp_run(repo, TWIN), TWIN, stages)  # and the other way: the twin's outputs were kept
    assert contents(repo, TWIN) == twin
