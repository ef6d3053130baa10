"""Two from-scratch smoke runs in two clones give identical dvc.lock hashes for every data and model output."""
import json
import subprocess
from pathlib import Path

import pytest
import yaml

from smoke_clone import smoke_clone, smoke_env

HASHED = ("raw", "processed/", "models/")


def output_hashes(repo: Path) -> dict[str, str]:
    """{output path: md5} from dvc.lock, for the data and model outputs."""
    lock = yaml.safe_load((repo / "dvc.lock").read_text())
    return {o["path"]: o["md5"] for st in lock["stages"].values() for o in st.get("outs", [])
            if o["path"].startswith(HASHED)}


def dir_listing(repo: Path, md5: str) -> dict[str, str]:
    """{relpath: md5} of a directory output, from the DVC cache's .dir file."""
    if not md5.endswith(".dir"):
        return {}
    f = repo / ".dvc/cache/files/md5" / md5[:2] / md5[2:]
    return {e["relpath"]: e["md5"] for e in json.loads(f.read_text())} if f.is_file() else {}


def differences(a: Path, b: Path) -> list[str]:
    ha, hb = output_hashes(a), output_hashes(b)
    out = []
    for path in sorted(set(ha) | set(hb)):
        if ha.get(path) != hb.get(path):
            la, lb = dir_listing(a, ha.get(path, "")), dir_listing(b, hb.get(path, ""))
            files = sorted(k for k in set(la) | set(lb) if la.get(k) != lb.get(k))
            out.append(f"{path}: {len(files)} file(s) differ, e.g. {files[:4]}" if files else path)
    return out


@pytest.mark.slow
@pytest.mark.timeout(1500)
def test_two_clones_give_identical_output_hashes(tmp_path):
    repos = [smoke_clone(tmp_path / name) for name in ("a", "b")]
    procs = [subprocess.Popen(["dvc", "repro"], cwd=r, env=smoke_env(r), stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True) for r in repos]
    try:
        logs = [p.communicate(timeout=1400)[0] for p in procs]
    finally:
        for p in procs:
            p.kill()
    for r, p, log in zip(repos, procs, logs):
        assert p.returncode == 0, f"{r}: dvc repro failed\n{log[-3000:]}"
    assert set(output_hashes(repos[0])) >= {"raw/smoke", "processed/smoke/manipulator.h5", "models/smoke/env",
                                            "models/smoke/robot"}
    diff = differences(*repos)
    assert not diff, "outputs that differ between the clones:\n" + "\n".join(diff)
