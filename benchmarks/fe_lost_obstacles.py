"""Why f_e loses obstacles: each obstacle its prediction does not show, by the vision test it fails.

f_e's validation metrics count an obstacle seen in I_t and in the label but not found in the
predicted image as lost (``training.metrics.obstacle_errors``). This reads the same validation
split with the same sampler, finds those obstacles, and reads the prediction again with one
check of the vision module switched off at a time (``vision.poses.VisionConfig``):

- ``soft flanks``: found once the flank test is off (sand never rests steeper than about 42 deg,
  an obstacle's rim does; the prediction drew the bump with sand-like flanks);
- ``read as a ridge``: found once the ridge test is off (an elongated, flat core);
- ``not drawn``: found by neither; the prediction's relief at the label position is printed
  (the detector needs 11 mm).

Also the share of the lost obstacles that moved more than 5 mm in the label. The vision module is
not changed by this: it reads the real rig's images too. ::

    python benchmarks/fe_lost_obstacles.py [--model models/default/env/model.pt] \\
        [--data processed/default/manipulator.h5] [--out reports/default/fe_lost_obstacles.json]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os

import numpy as np
import torch

from diffusivegrain.config import load_params
from diffusivegrain.datasets import DepthActionDataset
from diffusivegrain.datasets.h5io import open_h5
from diffusivegrain.predictors.model_file import load_predictor
from diffusivegrain.predictors.poses import GATE_MM, MOVED_MM, track_obstacles
from diffusivegrain.training.metrics import _items, _label_mm, _predict_mm, _stack, tracked_obstacles
from diffusivegrain.training.stages import _eval_predict_kw
from diffusivegrain.utils.atomic import write_bytes_atomic
from diffusivegrain.vision import poses_from_height
from diffusivegrain.vision.grid import TankGrid
from diffusivegrain.vision.poses import VisionConfig

CHECKS_OFF = {"soft flanks": {"flank_fraction": 0.0, "flank_p90_slope": 0.0},
              "read as a ridge": {"ridge_elongation": float("inf")}}


def relief_mm(img: np.ndarray, xy: np.ndarray, tank_mm: tuple[float, float], radius_mm: float = 12.0) -> float:
    """Highest pixel within ``radius_mm`` of ``xy`` above the median of a ring 2-4 radii out."""
    x, y = TankGrid(img.shape[1], tank_mm).xy_mm()
    d = np.hypot(x - xy[0], y - xy[1])
    inner, ring = d <= radius_mm, (d >= 2 * radius_mm) & (d <= 4 * radius_mm)
    return float(img[inner].max() - np.median(img[ring])) if inner.any() and ring.any() else float("nan")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--model", default=None, help="default: the train_env section's out_dir/model.pt")
    ap.add_argument("--data", default=None, help="default: the train_env section's data")
    ap.add_argument("--out", default=None, help="also write the figures to this JSON file")
    a = ap.parse_args()
    torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", "1")))
    sec = load_params(a.params)["train_env"]
    model_path = a.model or f"{sec['out_dir']}/model.pt"
    data = a.data or sec["data"]
    model = load_predictor(model_path).eval()
    with open_h5(data) as f:
        mpp = float(f.attrs["mm_per_px"])
        tank_mm = tuple(float(v) for v in f.attrs["tank_mm"])
    items = _items(DepthActionDataset(data, split="val", normalizer=model.normalizer), None)
    s, act, t = _stack(items, "state"), _stack(items, "action"), _stack(items, "target")
    norm = model.normalizer
    label = _label_mm(norm, s, t)[:, 0].numpy()
    kw = _eval_predict_kw("env", sec.get("eval", {}))
    with torch.no_grad():
        pred = _predict_mm(model, s, act, int(sec.get("eval", {}).get("batch_size", 16)), kw)[:, 0].numpy()
    same = norm.state_from_norm(s)[:, 0].numpy()
    lost, n_scored = [], 0
    for i, (ref, lab, prd, _) in enumerate(tracked_obstacles(pred, label, same, poses_from_height, mpp)):
        for j, (r, q, p) in enumerate(zip(ref, lab, prd)):
            if q is None:
                continue
            n_scored += 1
            if p is None:
                lost.append({"item": i, "obstacle": j, "moved_mm": float(np.hypot(*(r - q))),
                             "label_xy_mm": q.tolist(), "relief_mm": relief_mm(pred[i], q, tank_mm)})
    for rec in lost:
        rec["cause"] = "not drawn"
        i, j = rec["item"], rec["obstacle"]
        for cause, off in CHECKS_OFF.items():
            cfg = dataclasses.replace(VisionConfig(), **off)
            ref = poses_from_height(same[i], mpp, cfg)["obstacles"]
            found, _ = track_obstacles(ref, poses_from_height(pred[i], mpp, cfg)["obstacles"], GATE_MM)
            near = [k for k, x in enumerate(ref) if np.hypot(*(np.asarray(x) - rec["label_xy_mm"])) < GATE_MM]
            if any(found[k] is not None and np.hypot(*(found[k] - rec["label_xy_mm"])) < 15.0 for k in near):
                rec["cause"] = cause
                break
    causes = {c: [r for r in lost if r["cause"] == c] for c in [*CHECKS_OFF, "not drawn"]}
    doc = {"model": model_path, "data": data, "sampler": kw, "obstacles_scored": n_scored, "lost": len(lost),
           "lost_share": len(lost) / max(n_scored, 1),
           "lost_moved": sum(r["moved_mm"] > MOVED_MM for r in lost),
           "by_cause": {c: {"n": len(v), "median_relief_mm": float(np.median([r["relief_mm"] for r in v])) if v else None}
                        for c, v in causes.items()},
           "obstacles": lost}
    print(f"{model_path} on the validation split of {data} ({kw}):")
    print(f"  {len(lost)} of {n_scored} obstacles lost ({100 * doc['lost_share']:.1f} %), "
          f"{doc['lost_moved']} of them moved > {MOVED_MM:g} mm in the label")
    for c, v in doc["by_cause"].items():
        rel = "-" if v["median_relief_mm"] is None else f"{v['median_relief_mm']:.1f} mm"
        print(f"  {c:<16} {v['n']:>3}   median relief at the label position {rel}")
    if a.out:
        write_bytes_atomic(a.out, json.dumps(doc, indent=1).encode())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
