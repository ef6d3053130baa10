"""Augmentation adds 1-5 obstacles away from the robot and its legs and keeps every label."""
from __future__ import annotations

import shutil

import h5py
import numpy as np
import pytest

from diffusivegrain.datasets import DepthActionDataset
from diffusivegrain.datasets.augment import AugmentConfig, augment_file
from diffusivegrain.datasets.figures import augmentation_figure


def test_augment_keeps_labels(converted, tmp_path):
    out, _ = converted
    src, dst = out / "robot.h5", tmp_path / "robot_augmented.h5"
    s = augment_file(src, dst, AugmentConfig())
    assert s["n_samples"] == 6 and 1 <= s["obstacles_min"] <= s["obstacles_max"] <= 5
    a, b = DepthActionDataset(src, split=None), DepthActionDataset(dst, split=None)
    assert len(a) == len(b)
    changed = 0
    for i in range(len(a)):
        x, y = a[i], b[i]
        np.testing.assert_allclose(y["next_state_mm"] - y["state_mm"], x["next_state_mm"] - x["state_mm"], atol=1e-3)
        np.testing.assert_allclose(y["target"], x["target"], atol=1e-5)
        assert (y["action"] == x["action"]).all() and y["action_id"] == x["action_id"]
        assert (y["robot_mask"] == x["robot_mask"]).all()
        diff = (y["state_mm"] - x["state_mm"]).numpy()[0]
        assert diff.min() >= -1e-4  # only raised
        assert not (np.abs(diff) > 0.5)[x["robot_mask"][0].numpy()].any()  # robot untouched
        changed += int(diff.max() > 5.0)
    assert changed == len(a)
    with h5py.File(src) as f, h5py.File(dst) as g:
        for k in ("train", "val", "test"):
            assert (f[f"splits/{k}"][()] == g[f"splits/{k}"][()]).all()
        n = g["samples/n_obstacles"][()]
        assert ((n >= 1) & (n <= 5)).all()
    # deterministic
    augment_file(src, tmp_path / "again.h5", AugmentConfig())
    assert (tmp_path / "again.h5").read_bytes() == dst.read_bytes()
    fig = augmentation_figure(src, dst, tmp_path / "fig.png", n=2)
    assert fig.stat().st_size > 1000


def test_augmented_file_references_its_source(converted, tmp_path):
    out, _ = converted
    src = tmp_path / "robot.h5"
    shutil.copy(out / "robot.h5", src)
    dst = tmp_path / "aug" / "robot_augmented.h5"
    augment_file(src, dst, AugmentConfig())
    assert dst.stat().st_size < 0.5 * src.stat().st_size  # stamps and references, no copy of the frames
    with h5py.File(dst) as g:
        assert "frames" not in g and (g["samples/source_sample"][()] == np.arange(6)).all()
    with h5py.File(src, "r+") as f:  # the source is converted again from other trials
        f["trials/sha256"][0] = b"0" * 64
    with pytest.raises(ValueError, match=r"robot\.h5 has changed since augmentation; rerun augment"):
        DepthActionDataset(dst, split=None)
    src.unlink()
    with pytest.raises(OSError, match="cannot be opened"):
        DepthActionDataset(dst, split=None)
