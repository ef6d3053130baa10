"""Default-size f_e / f_r fit on the synthetic stand-in data (tests/predictors/synthetic.py).

A proxy until the issue-4 HDF5 exists: trains with the default-size params at 96x96 and prints the
cm metrics against the no-change and mean-displacement baselines, plus wall time.

    .venv/bin/python benchmarks/synthetic_default_fit.py --n-train 1200 --env-epochs 8 --robot-epochs 6
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from predictors.synthetic import MM_PER_PX, SyntheticDataset, blob_poses  # noqa: E402

from diffusivegrain.training.stages import run_stage  # noqa: E402

ENV = {"unet": {"base_channels": 8, "channel_mults": [1, 2, 4, 8, 16], "num_res_blocks": 1, "dropout": 0.1,
                "time_emb_dim": 32, "activation": "relu"},
       "diffusion": {"num_train_timesteps": 150, "beta_start": 1e-4, "beta_end": 0.025, "sampler": "ddpm",
                     "num_inference_steps": 150},
       "train": {"batch_size": 16, "lr": 5e-4, "weight_decay": 1e-5},
       "eval": {"n_samples": 64, "batch_size": 32, "sampler": "ddim", "num_inference_steps": 10, "every": 1000,
                "n_figures": 4}}
ROBOT = {"unet": {"base_channels": 8, "channel_mults": [1, 2, 4, 8], "num_res_blocks": 2, "dropout": 0.1},
         "train": {"batch_size": 16, "lr": 1e-3, "weight_decay": 1e-4},
         "eval": {"n_samples": 64, "batch_size": 32, "every": 1000, "n_figures": 4}}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--res", type=int, default=96)
    ap.add_argument("--n-train", type=int, default=1200)
    ap.add_argument("--n-val", type=int, default=64)
    ap.add_argument("--env-epochs", type=int, default=8)
    ap.add_argument("--robot-epochs", type=int, default=6)
    ap.add_argument("--only", choices=["env", "robot"], default=None)
    ap.add_argument("--out", default=None)
    ap.add_argument("--env-prediction-type", choices=["epsilon", "sample"], default="epsilon")
    a = ap.parse_args()
    out = Path(a.out or tempfile.mkdtemp(prefix="synthfit_"))
    for kind, sec, ep in (("env", ENV, a.env_epochs), ("robot", ROBOT, a.robot_epochs)):
        if a.only and kind != a.only:
            continue
        t0 = time.perf_counter()
        tr = SyntheticDataset(a.n_train, a.res, kind, seed=0)
        va = SyntheticDataset(a.n_val, a.res, kind, seed=1)
        sec = {**sec, "out_dir": str(out / kind), "train": {**sec["train"], "epochs": ep}}
        if kind == "env":
            sec["diffusion"] = {**sec["diffusion"], "prediction_type": a.env_prediction_type}
        final = run_stage(kind, sec, "default", tr, va, tr.norm, "synthetic", blob_poses, MM_PER_PX, track=False)
        final["wall_s"] = round(time.perf_counter() - t0, 1)
        print(kind, json.dumps(final, sort_keys=True), flush=True)
    print("outputs in", out)


if __name__ == "__main__":
    main()
