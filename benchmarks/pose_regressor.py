"""Pose-only reference for f_e: how much of an obstacle's move the poses alone predict.

A gradient-boosted regressor (scikit-learn's HistGradientBoostingRegressor, one per tank axis)
maps, for each obstacle read from I_t, its offset from each active leg hub, the action (leg
group, heading, slope), its nearest neighbour's offset and its own position to its move (label
position minus I_t position). It is trained on the train split of a converted file and scored on
the validation split exactly as ``training.metrics.obstacle_errors`` scores f_e: obstacles read
from I_t and tracked into the label image (I_t plus the normalised change, as f_e's metrics read
it); ``moving`` = the label is more than 5 mm from I_t. Prints the moved-obstacle and all-obstacle
errors against no change, for each loss::

    python benchmarks/pose_regressor.py [--data processed/default/manipulator.h5]
"""
from __future__ import annotations

import argparse
import json
import math

import numpy as np
import torch

from diffusivegrain.config import load_params
from diffusivegrain.datasets import DepthActionDataset
from diffusivegrain.datasets.h5io import open_h5
from diffusivegrain.geometry import ACTION_NAMES, leg_hubs
from diffusivegrain.predictors.normalizer import Normalizer
from diffusivegrain.predictors.poses import GATE_MM, MOVED_MM, track_obstacles
from diffusivegrain.vision import poses_from_height


def obstacle_rows(path: str, split: str, normalizer: Normalizer) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per obstacle found in I_t and the label: (features, I_t position, label position), mm."""
    ds = DepthActionDataset(path, split, normalizer=normalizer)
    with open_h5(path) as f:
        mpp = float(f.attrs["mm_per_px"])
        kind = "robot" if str(f.attrs["kind"]) == "robot" else "manipulator"
        pose_all = f["samples/action_pose"][()]
        slope_all = f["samples/slope_deg"][()]
    feats, refs, labs = [], [], []
    for i in range(len(ds)):
        it = ds[i]
        s = normalizer.state_from_norm(it["state"])[0].numpy()
        lab_img = s + normalizer.delta_from_norm(it["target"])[0].numpy()
        ref = np.asarray(poses_from_height(s, mpp)["obstacles"], float).reshape(-1, 2)
        lab, _ = track_obstacles(ref, poses_from_height(lab_img, mpp)["obstacles"], GATE_MM)
        n = int(it["index"])
        pose, action = pose_all[n].astype(float), ACTION_NAMES[int(it["action_id"])]
        hubs = leg_hubs(kind, pose, action)
        hubs = (hubs + hubs)[:2]  # one-leg actions: the same hub twice
        for k, (r, q) in enumerate(zip(ref, lab)):
            if q is None:
                continue
            others = np.delete(ref, k, axis=0)
            if len(others):
                nn = others[np.argmin(np.hypot(*(others - r).T))] - r
            else:
                nn = np.array([np.nan, np.nan])
            f_ = [*(r - hubs[0]), *(r - hubs[1]), math.cos(pose[2]), math.sin(pose[2]), float(slope_all[n]),
                  float(it["action_id"]), *nn, float(np.hypot(*nn)), len(ref), *r]
            feats.append(f_)
            refs.append(r)
            labs.append(q)
    return np.asarray(feats, float), np.asarray(refs, float), np.asarray(labs, float)


def scores(pred: np.ndarray, ref: np.ndarray, lab: np.ndarray) -> dict[str, float]:
    err = np.hypot(*(pred - lab).T)
    moved = np.hypot(*(ref - lab).T) > MOVED_MM
    return {"err_cm": float(err.mean()) / 10, "err_moving_cm": float(err[moved].mean()) / 10,
            "n": int(len(err)), "n_moving": int(moved.sum())}


def main() -> None:
    from sklearn.ensemble import HistGradientBoostingRegressor

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default="processed/default/manipulator.h5")
    ap.add_argument("--params", default="params.yaml")
    a = ap.parse_args()
    sec = load_params(a.params)["train_env"]
    with open_h5(a.data) as f:
        attrs = {k: f.attrs[k] for k in f.attrs}
    norm = Normalizer.from_dict({**attrs, **(sec.get("normalizer") or {})})
    xtr, rtr, ltr = obstacle_rows(a.data, "train", norm)
    xva, rva, lva = obstacle_rows(a.data, "val", norm)
    out = {"data": a.data, "train_obstacles": len(xtr), "nochange": scores(rva, rva, lva)}
    for loss in ("squared_error", "absolute_error"):
        pred = rva.copy()
        for ax in range(2):
            m = HistGradientBoostingRegressor(loss=loss, max_iter=300, learning_rate=0.05, max_leaf_nodes=15,
                                              min_samples_leaf=10, random_state=0)
            m.fit(xtr, ltr[:, ax] - rtr[:, ax])
            pred[:, ax] += m.predict(xva)
        s = scores(pred, rva, lva)
        s["moving_ratio_to_nochange"] = s["err_moving_cm"] / out["nochange"]["err_moving_cm"]
        out[loss] = s
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    torch.set_num_threads(1)
    main()
