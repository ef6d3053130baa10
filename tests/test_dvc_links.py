"""DVC's link cache: outputs that resume in place (raw/, checkpoints) never write through a link into the cache.

The project's .dvc/config makes DVC hardlink outputs to the cache (one copy on disk). Every writer
replaces files by rename (a new inode), so resuming capture or training outside ``dvc repro`` leaves
the cache intact; an in-place write would not, which the last check shows.
"""
import configparser
import hashlib
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml

from smoke_clone import ROOT, smoke_env

RESUME = textwrap.dedent("""\
    import sys
    from pathlib import Path
    from diffusivegrain.capture import build_plan, run_capture
    from diffusivegrain.config import load_params
    from diffusivegrain.training.checkpoints import epoch_path, prune_checkpoints
    from diffusivegrain.rig.factory import rig_from_params
    from diffusivegrain.utils.atomic import write_bytes_atomic, write_json_atomic

    step = int(sys.argv[1])
    params = load_params("params.yaml")
    plan = {"pre_robot": build_plan(params["capture"], params["policy"])["pre_robot"][: 2 + step]}
    with rig_from_params(params) as rig:
        run_capture(rig, plan, "raw", "smoke", progress=False)
    run = Path("models/checkpoints/run")
    write_bytes_atomic(epoch_path(run, step + 1), b"epoch %d" % (step + 1))
    prune_checkpoints(run, keep_last=1)
    write_json_atomic("models/metrics.json", {"epoch": step + 1})
""")


def corrupt_cache_files(repo: Path) -> list[str]:
    """Cache files whose content no longer matches their md5 name."""
    bad = []
    for f in (repo / ".dvc/cache/files/md5").glob("*/*"):
        if not f.name.endswith(".dir") and hashlib.md5(f.read_bytes()).hexdigest() != f.parent.name + f.name:
            bad.append(str(f.relative_to(repo)))
    return bad


def test_project_config_links_the_cache():
    cfg = configparser.ConfigParser()
    cfg.read(ROOT / ".dvc/config")
    types = [t.strip() for t in cfg['cache']["type"].split(",")]
    assert types == ["hardlink", "copy"]


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_resuming_outside_dvc_never_writes_into_the_cache(tmp_path):
    repo = tmp_path / "repo"
    repo.mkdir()
    env = {**smoke_env(ROOT), "DIFFUSIVEGRAIN_ROOT": str(repo)}
    params = (ROOT / "params.yaml").read_text()
    params = params.replace(f"\nsize: {yaml.safe_load(params)['size']}\n", "\nsize: smoke\n", 1)
    (repo / "params.yaml").write_text(params)
    for name in ("params_stages.yaml", "params_sizes.yaml"):
        shutil.copy(ROOT / name, repo / name)
    (repo / "resume.py").write_text(RESUME)
    (repo / "dvc.yaml").write_text(yaml.safe_dump({"stages": {"resume": {
        "cmd": f"{sys.executable} resume.py 0", "deps": ["resume.py"],
        "outs": [{"raw": {"persist": True}}, {"models": {"persist": True}}]}}}))
    for cmd in (["git", "init", "-q"], ["dvc", "init", "-q"], ["cp", str(ROOT / ".dvc/config"), ".dvc/config"],
                ["dvc", "repro", "-q"]):
        subprocess.run(cmd, cwd=repo, env=env, check=True, capture_output=True)
    linked = [repo / "raw/manifest.json", repo / "models/metrics.json", repo / "models/checkpoints/run/epoch_0001.pt"]
    linked += sorted((repo / "raw").glob("pre_robot/*/frames/*.png"))[:1]
    assert all(p.stat().st_nlink == 2 for p in linked), [(str(p), p.stat().st_nlink) for p in linked]
    trials_before = sorted(p.name for p in (repo / "raw/pre_robot").iterdir())

    # a user resumes capture and training in place, outside dvc repro: new trials, checkpoints, metrics
    subprocess.run([sys.executable, "resume.py", "1"], cwd=repo, env=env, check=True, capture_output=True)
    assert len(list((repo / "raw/pre_robot").iterdir())) == len(trials_before) + 1
    assert (repo / "models/metrics.json").read_text().strip().endswith("}")
    assert not (repo / "models/checkpoints/run/epoch_0001.pt").exists()
    assert corrupt_cache_files(repo) == []

    # the check can fail: an in-place write to a linked file changes the cache
    frame = linked[-1]
    os.chmod(frame, 0o644)
    with open(frame, "r+b") as f:
        f.write(b"\0\0\0\0")
    assert len(corrupt_cache_files(repo)) == 1
