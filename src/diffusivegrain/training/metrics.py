"""Validation metrics in cm / degrees, read from images by a pluggable vision callable.

``poses_fn(height_mm: np.ndarray (H, W), mm_per_px: float) -> {"obstacles": [(x, y), ...],
"robot": (x, y, phi) | None}`` with x, y in mm (tank frame) and phi in radians; the vision module
in ``diffusivegrain.vision`` provides it, tests use a blob detector.

Label image = I_t + (I_{t+1} - I_t) from the dataset's state and target; prediction = the
predictor's next state. Both go through the same ``poses_fn``.
"""
from __future__ import annotations

import math
from collections import defaultdict
from typing import Any, Callable, Iterable

import numpy as np
import torch
from torch.utils.data import Dataset

from ..geometry import apply_pose_delta, pose_delta, wrap_angle
from ..predictors.base import Predictor
from ..predictors.normalizer import Normalizer
from ..predictors.poses import GATE_MM, MOVED_MM, track_obstacles

PosesFn = Callable[[np.ndarray, float], dict[str, Any]]


def _items(ds: Dataset, n: int | None) -> list[dict]:
    k = len(ds) if n is None else min(n, len(ds))
    return [ds[i] for i in range(k)]


def _stack(items: list[dict], key: str) -> torch.Tensor:
    return torch.stack([torch.as_tensor(it[key]) for it in items])


def _label_mm(norm: Normalizer, state_n: torch.Tensor, target_n: torch.Tensor) -> torch.Tensor:
    return norm.state_from_norm(state_n) + norm.delta_from_norm(target_n)


def _predict_mm(predictor: Predictor, state_n, action_n, batch_size: int, predict_kw: dict) -> torch.Tensor:
    outs = []
    for i in range(0, state_n.shape[0], batch_size):
        kw = dict(predict_kw)
        if "seed" in kw and isinstance(kw["seed"], int):
            kw["seed"] = kw["seed"] + i
        nxt = predictor.predict_normalized(state_n[i:i + batch_size].to(predictor.device),
                                           action_n[i:i + batch_size].to(predictor.device), **kw)
        outs.append(predictor.normalizer.state_from_norm(nxt).cpu())
    return torch.cat(outs)


def tracked_obstacles(images_pred: Iterable[np.ndarray], images_label: Iterable[np.ndarray],
                      images_state: Iterable[np.ndarray], poses_fn: PosesFn, mm_per_px: float,
                      gate_mm: float = GATE_MM):
    """Per image: (obstacles of I_t, their tracks in the label, their tracks in the prediction,
    spurious detections in the prediction). Tracks are gated Hungarian matches (None: not found)."""
    for a, b, s in zip(images_pred, images_label, images_state):
        ref = poses_fn(s, mm_per_px)["obstacles"]
        lab, _ = track_obstacles(ref, poses_fn(b, mm_per_px)["obstacles"], gate_mm)
        prd, k = track_obstacles(ref, poses_fn(a, mm_per_px)["obstacles"], gate_mm)
        yield np.asarray(ref, float).reshape(-1, 2), lab, prd, k


def obstacle_errors(images_pred: Iterable[np.ndarray], images_label: Iterable[np.ndarray],
                    images_state: Iterable[np.ndarray], poses_fn: PosesFn, mm_per_px: float,
                    gate_mm: float = GATE_MM, moved_mm: float = MOVED_MM) -> dict[str, float]:
    """Obstacle-state MAE with identities, as in the paper's dataset table.

    Obstacles read from I_t are tracked (gated Hungarian) into the label image and into the
    predicted image. Scored: every obstacle found in both I_t and the label. One the prediction
    does not show is read as not moved (its I_t position) and counted in ``obstacle_lost``:
    obstacles barely above the detection threshold flicker between any two images, and a
    planner reading a prediction keeps an obstacle it cannot see where it last saw it.
    Detections in the prediction that belong to no obstacle of I_t count in ``obstacle_spurious``
    (per image). ``moving`` restricts the mean to obstacles that moved more than ``moved_mm``
    in the label.
    """
    err, err_moving, lost, spurious, n_img = [], [], 0, 0, 0
    for ref, lab, prd, k in tracked_obstacles(images_pred, images_label, images_state, poses_fn, mm_per_px, gate_mm):
        spurious += k
        n_img += 1
        for r, q, p in zip(ref, lab, prd):
            if q is None:
                continue
            if p is None:
                lost += 1
                p = r
            e = float(np.hypot(*(p - q)))
            err.append(e)
            if np.hypot(*(r - q)) > moved_mm:
                err_moving.append(e)
    nan = float("nan")
    return {"obstacle_err_cm": float(np.mean(err)) / 10.0 if err else nan,
            "obstacle_err_moving_cm": float(np.mean(err_moving)) / 10.0 if err_moving else nan,
            "obstacle_lost": lost / len(err) if err else nan,
            "obstacle_spurious": spurious / max(n_img, 1),
            "obstacle_n": float(len(err)), "obstacle_n_moving": float(len(err_moving))}


@torch.no_grad()
def env_metrics(predictor: Predictor, val_ds: Dataset, poses_fn: PosesFn, mm_per_px: float,
                n_samples: int | None = 64, batch_size: int = 16, predict_kw: dict | None = None) -> dict[str, float]:
    """f_e obstacle-state error (cm) on the first n val items, and the no-change baseline (I_t+1 = I_t)."""
    items = _items(val_ds, n_samples)
    s, a, t = _stack(items, "state"), _stack(items, "action"), _stack(items, "target")
    norm = predictor.normalizer
    label = _label_mm(norm, s, t)[:, 0].numpy()
    pred = _predict_mm(predictor, s, a, batch_size, predict_kw or {"seed": 0})[:, 0].numpy()
    same = norm.state_from_norm(s)[:, 0].numpy()
    out = {f"val_{k}": v for k, v in obstacle_errors(pred, label, same, poses_fn, mm_per_px).items()}
    base = obstacle_errors(same, label, same, poses_fn, mm_per_px)
    out.update({f"val_{k}_nochange": base[k] for k in ("obstacle_err_cm", "obstacle_err_moving_cm")})
    return out


def _robot_pose(poses_fn: PosesFn, img: np.ndarray, mm_per_px: float):
    r = poses_fn(img, mm_per_px).get("robot")
    return None if r is None else np.asarray(r, float)


def mean_displacement_per_action(train_ds: Dataset, poses_fn: PosesFn, mm_per_px: float,
                                 normalizer: Normalizer, n_samples: int | None = 512) -> dict[int, np.ndarray]:
    """Baseline fit: per action_id, the mean robot-frame pose change (mm, mm, rad) over train items."""
    acc: dict[int, list[np.ndarray]] = defaultdict(list)
    for it in _items(train_ds, n_samples):
        s = torch.as_tensor(it["state"])
        p0 = _robot_pose(poses_fn, normalizer.state_from_norm(s)[0].numpy(), mm_per_px)
        p1 = _robot_pose(poses_fn, _label_mm(normalizer, s, torch.as_tensor(it["target"]))[0].numpy(), mm_per_px)
        if p0 is not None and p1 is not None:
            acc[int(it["action_id"])].append(pose_delta(p0, p1))
    out = {}
    for k, v in acc.items():
        v = np.stack(v)
        out[k] = np.array([v[:, 0].mean(), v[:, 1].mean(), math.atan2(np.sin(v[:, 2]).mean(), np.cos(v[:, 2]).mean())])
    return out


def _pose_err(p: np.ndarray | None, q: np.ndarray) -> tuple[float, float] | None:
    if p is None:
        return None
    return float(np.hypot(*(p[:2] - q[:2]))) / 10.0, float(abs(np.degrees(wrap_angle(p[2] - q[2]))))


@torch.no_grad()
def robot_metrics(predictor: Predictor, val_ds: Dataset, poses_fn: PosesFn, mm_per_px: float,
                  action_means: dict[int, np.ndarray] | None = None, n_samples: int | None = 64,
                  batch_size: int = 16) -> dict[str, float]:
    """f_r robot position (cm) and heading (deg) errors, with no-change and mean-displacement baselines.

    Items whose label image or I_t shows no robot are skipped; a prediction with no robot counts in
    ``val_robot_missed`` and is left out of the model's and the baselines' means alike, so all
    three are averaged over the same items (``val_robot_n``).
    """
    items = _items(val_ds, n_samples)
    s, a, t = _stack(items, "state"), _stack(items, "action"), _stack(items, "target")
    norm = predictor.normalizer
    label = _label_mm(norm, s, t)[:, 0].numpy()
    pred = _predict_mm(predictor, s, a, batch_size, {})[:, 0].numpy()
    same = norm.state_from_norm(s)[:, 0].numpy()
    errs: dict[str, list[tuple[float, float]]] = {"": [], "_nochange": [], "_meandisp": []}
    missed, n = 0, 0
    for i, it in enumerate(items):
        # Model and baselines are scored on the same items: the label and I_t must show the robot
        # (else neither baseline exists), and an item whose prediction shows no robot counts as
        # missed and is left out of all three means.
        q = _robot_pose(poses_fn, label[i], mm_per_px)
        p0 = _robot_pose(poses_fn, same[i], mm_per_px)
        if q is None or p0 is None:
            continue
        n += 1
        e = _pose_err(_robot_pose(poses_fn, pred[i], mm_per_px), q)
        if e is None:
            missed += 1
            continue
        errs[""].append(e)
        errs["_nochange"].append(_pose_err(p0, q))
        if action_means is not None:
            d = action_means.get(int(it["action_id"]), np.zeros(3))
            errs["_meandisp"].append(_pose_err(apply_pose_delta(p0, d), q))
    out: dict[str, float] = {"val_robot_missed": missed / max(n, 1), "val_robot_n": float(len(errs[""]))}
    for suf, v in errs.items():
        if suf == "_meandisp" and action_means is None:
            continue
        arr = np.asarray(v, float).reshape(-1, 2)
        out[f"val_robot_pos_err_cm{suf}"] = float(arr[:, 0].mean()) if len(arr) else float("nan")
        out[f"val_robot_heading_err_deg{suf}"] = float(arr[:, 1].mean()) if len(arr) else float("nan")
    return out
