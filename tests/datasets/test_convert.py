"""Round trip, splits by trial, determinism, parallel = serial."""
from __future__ import annotations

import hashlib
import json

import cv2
import h5py
import numpy as np
import torch

from diffusivegrain.geometry import ACTION_IDS
from diffusivegrain.datasets import ConvertConfig, DepthActionDataset, convert_dataset, normalizer_params
from diffusivegrain.datasets.convert import split_trials
from diffusivegrain.raw import RawTrial
from diffusivegrain.vision import TankGrid, height_map

from .conftest import RES


def test_round_trip(converted, raw_root):
    out, res = converted
    path = out / "robot.h5"
    ds = DepthActionDataset(path, split=None)
    assert len(ds) == res["robot"].n_samples == 6
    with h5py.File(path, "r") as f:
        assert int(f.attrs["schema_version"]) == 2
        tid = f["trials/trial_id"][int(f["samples/trial"][0])].decode()
        raw_idx = int(f["frames/raw_index"][int(f["samples/state_frame"][0])])
        sha = f["frames/sha256"][int(f["samples/state_frame"][0])].decode()
    trial = RawTrial(raw_root / "robot" / tid)
    assert sha == trial.frames[raw_idx]["sha256"] == hashlib.sha256(trial.read_frame_bytes(raw_idx)).hexdigest()
    # the stored state is the rectified frame, area-averaged from the vision grid
    hb = height_map(trial.frame(raw_idx), trial.calibration, TankGrid(200))
    expect = cv2.resize(hb, (RES, RES), interpolation=cv2.INTER_AREA)
    item = ds[0]
    np.testing.assert_allclose(item["state_mm"][0].numpy(), expect, atol=0.0501)  # stored in 0.1 mm steps
    lo, hi = normalizer_params(path)["state_range_mm"]
    np.testing.assert_allclose(item["state"][0].numpy(), np.clip((expect - lo) * 2 / (hi - lo) - 1, -1, 1), atol=1e-3)
    for k, shape in (("state", (1, RES, RES)), ("action", (3, RES, RES)), ("target", (1, RES, RES))):
        assert item[k].dtype == torch.float32 and tuple(item[k].shape) == shape
        assert item[k].min() >= -1 and item[k].max() <= 1
    d = normalizer_params(path)["delta_range_mm"][1]
    delta = (item["next_state_mm"] - item["state_mm"]).numpy()
    np.testing.assert_allclose(item["target"].numpy(), np.clip(delta / d, -1, 1), atol=1e-5)
    assert item["action_id"].dtype == torch.int64 and int(item["action_id"]) == ACTION_IDS["AF"]
    a = item["action"]
    assert (a == -1).float().mean() > 0.8  # black background
    assert (a[0] > -1).any() and (a[2] > -1).any()  # red and blue present
    assert item["robot_mask"].any()  # p_t of the robot


def test_manipulator_file(converted):
    out, _ = converted
    ds = DepthActionDataset(out / "manipulator.h5", split=None)
    ids = {int(ds[i]["action_id"]) for i in range(len(ds))}
    assert ids <= {6, 7, 8}
    with h5py.File(out / "manipulator.h5", "r") as f:
        assert np.isfinite(f["samples/action_pose"][()]).all()
        assert (f["frames/n_obstacles"][()] >= 1).mean() > 0.5  # one trial hides its only rock under a leg
        attrs = json.loads(f.attrs["units"])
        assert "height" in attrs


def test_split_by_trial(converted):
    out, res = converted
    for name in ("manipulator", "robot"):
        with h5py.File(out / f"{name}.h5", "r") as f:
            trial = f["samples/trial"][()]
            seen = {}
            allidx = []
            for s in ("train", "val", "test"):
                idx = f[f"splits/{s}"][()]
                allidx += list(idx)
                for t in set(trial[idx].tolist()):
                    assert seen.setdefault(t, s) == s, f"trial {t} in two splits"
                assert len(idx) > 0
            assert sorted(allidx) == list(range(len(trial)))
            assert [x.decode() for x in f["trials/split"][()]] == [seen[t] for t in range(len(f["trials/split"]))]
    with h5py.File(out / "experiment.h5", "r") as f:
        assert len(f["splits/test"]) == f["samples/trial"].shape[0]


def test_split_trials_deterministic():
    ids = [f"t{i:03d}" for i in range(50)]
    a = split_trials(ids, [0.8, 0.1, 0.1], 0, "robot")
    assert a == split_trials(list(reversed(ids)), [0.8, 0.1, 0.1], 0, "robot")
    assert sum(v == "val" for v in a.values()) == 5 and sum(v == "test" for v in a.values()) == 5
    assert a != split_trials(ids, [0.8, 0.1, 0.1], 1, "robot")


def test_deterministic_bytes_serial_and_parallel(raw_root, cfg, tmp_path, converted):
    out, _ = converted
    p2 = ConvertConfig(**{**cfg.__dict__, "workers": 2})
    convert_dataset(raw_root, tmp_path / "m.h5", "manipulator", p2)
    assert (tmp_path / "m.h5").read_bytes() == (out / "manipulator.h5").read_bytes()
    assert not list(tmp_path.glob(".*.tmp"))


def test_stored_masks_and_heights_are_the_pose_readers_at_a_width_not_a_multiple_of_8(raw_root, cfg, tmp_path):
    """Workers pass the robot mask bit-packed and the heights as int16 steps: at 44 px (rows of 5.5
    bytes) the file holds exactly the vision grid's mask, nearest-resampled, and its heights."""
    from diffusivegrain.datasets.h5io import encode_heights
    from diffusivegrain.vision import detect

    c = ConvertConfig(**{**cfg.__dict__, "resolution": 44})
    convert_dataset(raw_root, tmp_path / "r.h5", "robot", c)
    with h5py.File(tmp_path / "r.h5", "r") as f:
        tid = f["trials/trial_id"][int(f["frames/trial"][0])].decode()
        rows = np.flatnonzero(f["frames/trial"][()] == int(f["frames/trial"][0]))
        trial = RawTrial(raw_root / "robot" / tid)
        vis = TankGrid(c.vision_px)
        for r in rows:
            hb = height_map(trial.frame(int(f["frames/raw_index"][r])), trial.calibration, vis)
            mask = cv2.resize(detect(hb, vis).robot_mask.astype(np.uint8), (44, 44), interpolation=cv2.INTER_NEAREST)
            assert mask.any()
            np.testing.assert_array_equal(f["frames/robot_mask"][r], mask)
            np.testing.assert_array_equal(f["frames/height"][r],
                                          encode_heights(cv2.resize(hb, (44, 44), interpolation=cv2.INTER_AREA)))


def test_consecutive_pairs(raw_root, cfg, tmp_path):
    c = ConvertConfig(**{**cfg.__dict__, "pairs": "consecutive"})
    r = convert_dataset(raw_root, tmp_path / "r.h5", "experiment", c)
    assert r.n_samples >= 2  # frames_per_action = 1: one pair per action


def test_dataloader_fork_and_spawn(converted):
    out, _ = converted
    ds = DepthActionDataset(out / "robot.h5", split="train")
    ds[0]  # parent opens its handle: workers must not inherit or pickle it
    for ctx in ("fork", "spawn"):
        dl = torch.utils.data.DataLoader(ds, batch_size=2, num_workers=1, multiprocessing_context=ctx)
        n = sum(b["state"].shape[0] for b in dl)
        assert n == len(ds)


def test_each_image_dataset_gets_its_own_compression_and_a_checksum(tmp_path):
    """Heights are written as given (none), masks and actions with deflate; every image chunk carries a
    Fletcher-32 checksum, so damage reads as an error even where nothing is compressed."""
    from diffusivegrain.datasets.h5io import H5Writer, read_heights

    w = H5Writer(tmp_path / "x.h5", (16, 16), "gzip1", compression_of={"frames/height": None})
    mm = np.linspace(-30.0, 110.0, 2 * 16 * 16, dtype=np.float32).reshape(2, 16, 16)
    w.add_frames({"height_mm": mm, "robot_mask": np.zeros((2, 16, 16), np.uint8), "trial": np.zeros(2, np.int32)})
    w.close(commit=True)
    with h5py.File(tmp_path / "x.h5", "r") as f:
        assert f["frames/height"].compression is None and f["frames/height"].fletcher32
        assert f["frames/robot_mask"].compression == "gzip" and f["frames/robot_mask"].fletcher32
        np.testing.assert_allclose(read_heights(f, slice(0, 2)), mm, atol=0.0501)
