"""convert reads several raw folders side by side (the simulated capture and real-rig sessions)."""
from __future__ import annotations

import json
import shutil

import h5py
import numpy as np
import pytest

from diffusivegrain.datasets import ConvertError, convert_dataset


def _keep(root, protocol, ids):
    m = json.loads((root / "manifest.json").read_text())
    m["protocols"] = {protocol: ids}
    (root / "manifest.json").write_text(json.dumps(m))


def test_two_folders_give_the_trials_of_both(raw_root, converted, cfg, tmp_path):
    ids = json.loads((raw_root / "manifest.json").read_text())["protocols"]["robot"]
    sim, real = tmp_path / "raw", tmp_path / "raw_real" / "session"
    for root, part in ((sim, ids[:1]), (real, ids[1:])):
        shutil.copytree(raw_root, root)
        _keep(root, "robot", part)
        for t in (root / "robot").iterdir():
            if t.name not in part:
                shutil.rmtree(t)
    r = convert_dataset([sim, real], tmp_path / "robot.h5", "robot", cfg)
    assert r.n_trials == len(ids)
    with h5py.File(tmp_path / "robot.h5") as a, h5py.File(converted[0] / "robot.h5") as b:
        assert sorted(a["trials/trial_id"][()]) == sorted(b["trials/trial_id"][()])
        assert np.array_equal(np.sort(a["frames/sha256"][()]), np.sort(b["frames/sha256"][()]))


def test_a_trial_in_two_folders_is_refused(raw_root, cfg, tmp_path):
    shutil.copytree(raw_root, tmp_path / "a")
    shutil.copytree(raw_root, tmp_path / "b")
    with pytest.raises(ConvertError, match=r"trial robot-.*: in both .*a/robot/.* and .*b/robot/.*another capture\.seed"):
        convert_dataset([tmp_path / "a", tmp_path / "b"], tmp_path / "robot.h5", "robot", cfg)
    assert not (tmp_path / "robot.h5").exists()
