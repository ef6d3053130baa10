"""f_e's error on its own validation split with each world-model sampler: the choice of
``worldmodel.sampler`` / ``worldmodel.num_inference_steps`` is made here, on validation data only.

    python benchmarks/sampler_choice.py [--model models/default/env/model.pt] [--data processed/default/manipulator.h5]
                                        [--samplers ddim:10,ddpm:10,ddpm:20,ddpm:50] [--seed 0]

Obstacles read from I_t are tracked (the gated matching of the training metrics) into the label
and into the prediction. Printed per sampler: the share of moved obstacles (> 5 mm in the label)
the prediction shows, the median predicted move, the mean error on moved and on unmoved
obstacles (an obstacle the prediction does not show is read as not moved), beside no change, and
the sampling time.
"""
from __future__ import annotations

import argparse
import time

import h5py
import numpy as np

from diffusivegrain.datasets import DepthActionDataset
from diffusivegrain.predictors.model_file import load_predictor
from diffusivegrain.predictors.poses import GATE_MM, MOVED_MM, track_obstacles
from diffusivegrain.training.metrics import _label_mm, _predict_mm, _stack
from diffusivegrain.vision import poses_from_height


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default="models/default/env/model.pt")
    ap.add_argument("--data", default="processed/default/manipulator.h5")
    ap.add_argument("--samplers", default="ddim:10,ddpm:10,ddpm:20,ddpm:50")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--batch-size", type=int, default=16)
    args = ap.parse_args()
    model = load_predictor(args.model)
    with h5py.File(args.data) as f:
        mm_px = float(f.attrs["mm_per_px"])
    ds = DepthActionDataset(args.data, "val", normalizer=model.normalizer)
    items = [ds[i] for i in range(len(ds))]
    state, action, target = _stack(items, "state"), _stack(items, "action"), _stack(items, "target")
    label = _label_mm(model.normalizer, state, target)[:, 0].numpy()
    before = model.normalizer.state_from_norm(state)[:, 0].numpy()
    refs = [np.asarray(poses_from_height(before[i], mm_px)["obstacles"], float).reshape(-1, 2) for i in range(len(items))]
    labels = [track_obstacles(refs[i], poses_from_height(label[i], mm_px)["obstacles"], GATE_MM)[0]
              for i in range(len(items))]
    print(f"{args.model} on {args.data} validation split: {len(items)} samples, seed {args.seed}")
    print(f"{'sampler':>8} {'steps':>5} {'found':>6} {'median move':>11} {'moved err':>9} {'no change':>9} "
          f"{'unmoved err':>11} {'no change':>9} {'s':>6}")
    for spec in args.samplers.split(","):
        sampler, steps = spec.split(":")
        t0 = time.perf_counter()
        pred = _predict_mm(model, state, action, args.batch_size,
                           {"seed": args.seed, "sampler": sampler, "num_inference_steps": int(steps)})[:, 0].numpy()
        seconds = time.perf_counter() - t0
        moved, unmoved = [], []  # (found, predicted move, error, true move)
        for i in range(len(items)):
            got, _ = track_obstacles(refs[i], poses_from_height(pred[i], mm_px)["obstacles"], GATE_MM)
            for r, q, p in zip(refs[i], labels[i], got):
                if q is None:
                    continue
                true = q - r
                move = (p - r) if p is not None else np.zeros(2)
                row = (p is not None, np.hypot(*move), np.hypot(*(move - true)), np.hypot(*true))
                (moved if row[3] > MOVED_MM else unmoved).append(row)
        m, u = np.array(moved), np.array(unmoved)
        print(f"{sampler:>8} {steps:>5} {m[:, 0].mean():6.0%} {np.median(m[:, 1]):8.1f} mm {m[:, 2].mean():6.1f} mm "
              f"{m[:, 3].mean():6.1f} mm {u[:, 2].mean():8.2f} mm {u[:, 3].mean():6.2f} mm {seconds:6.1f}")
    print(f"moved obstacles: {len(m)}, unmoved: {len(u)}")


if __name__ == "__main__":
    main()
