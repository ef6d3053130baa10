"""DataLoader samples/s from an HDF5 file against the predictors' training step rate (same size).

    .venv/bin/python benchmarks/bench_dataloader.py --h5 processed/default/robot_augmented.h5 [--batch 8] [--quick]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))
from bench_predictors import DEFAULT_ENV, DEFAULT_ROBOT, NORM, train_rate  # noqa: E402

from diffusivegrain.datasets import DepthActionDataset  # noqa: E402
from diffusivegrain.predictors import (DiffusionConfig, EnvPredictor, EnvPredictorConfig, RobotPredictor,  # noqa: E402
                                       RobotPredictorConfig)


def loader_rate(path: str, batch: int, workers: int, n_batches: int, ctx: str | None) -> float:
    ds = DepthActionDataset(path, split=None)
    dl = torch.utils.data.DataLoader(ds, batch_size=batch, shuffle=True, num_workers=workers,
                                     multiprocessing_context=ctx if workers else None, persistent_workers=False,
                                     generator=torch.Generator().manual_seed(0))
    it = iter(dl)
    next(it)  # worker start-up excluded
    t0 = time.perf_counter()
    n = 0
    for _ in range(n_batches):
        try:
            b = next(it)
        except StopIteration:
            it = iter(dl)
            b = next(it)
        n += b["state"].shape[0]
    return n / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--h5", default="processed/default/robot_augmented.h5")
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    nb = 10 if a.quick else 40
    ds = DepthActionDataset(a.h5, split=None)
    res = ds[0]["state"].shape[-1]
    torch.set_num_threads(2)
    for w, ctx in ((0, None), (1, "fork"), (2, "fork")):
        r = loader_rate(a.h5, a.batch, w, nb, ctx)
        print(f"DataLoader {res}x{res} batch {a.batch}, workers {w}: {r:.0f} samples/s")
    robot = RobotPredictor(RobotPredictorConfig(unet=DEFAULT_ROBOT), NORM)
    env = EnvPredictor(EnvPredictorConfig(unet=DEFAULT_ENV, diffusion=DiffusionConfig()), NORM)
    for name, p in (("f_r", robot), ("f_e", env)):
        r = train_rate(p, res, a.batch, 2 if a.quick else 5)
        print(f"training {name} default size at {res}x{res}, batch {a.batch}: {r:.1f} samples/s")


if __name__ == "__main__":
    main()
