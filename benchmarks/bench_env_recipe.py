"""f_e training samples per second and sampling milliseconds per state: two recipes side by side.

``before`` is the default-size recipe that trained on the whole 96 px image (8 base channels,
five levels, one residual block); ``after`` is the current ``train_env`` section of params.yaml
(its size's overrides merged). Both are timed in one process, alternating, on the same
validation items of the converted file (real action images, so a window lands where it does in
training), with the eval sampler and step count each recipe is scored with::

    OMP_NUM_THREADS=1 python benchmarks/bench_env_recipe.py [--data processed/default/manipulator.h5] [--repeats 5]

Prints the median over repeats and the after / before ratios.
"""
from __future__ import annotations

import argparse
import copy
import json
import statistics
import time

import torch

from diffusivegrain.config import deep_merge, load_params
from diffusivegrain.datasets import DepthActionDataset
from diffusivegrain.datasets.h5io import open_h5
from diffusivegrain.predictors.model_file import build_predictor
from diffusivegrain.predictors.normalizer import Normalizer
from diffusivegrain.predictors.unet import count_parameters
from diffusivegrain.training.stages import _eval_predict_kw, predictor_config

BEFORE = {"normalizer": {"delta_compand_mm": 10.0}, "window_px": None,
          "unet": {"base_channels": 8, "channel_mults": [1, 2, 4, 8, 16], "num_res_blocks": 1, "dropout": 0.1,
                   "time_emb_dim": 32, "activation": "relu"},
          "diffusion": {"prediction_type": "sample", "loss": "mse"},
          "train": {"batch_size": 4}, "eval": {"sampler": "ddim", "num_inference_steps": 10, "seed": 0}}


def _batch(items: list[dict]) -> dict[str, torch.Tensor]:
    return {k: torch.stack([it[k] for it in items]) for k in ("state", "action", "target")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default="processed/default/manipulator.h5")
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--train-steps", type=int, default=10)
    ap.add_argument("--sample-batch", type=int, default=16)
    a = ap.parse_args()
    params = load_params(a.params)
    after = copy.deepcopy(params["train_env"])
    before = deep_merge(copy.deepcopy(params["train_env"]), BEFORE)
    with open_h5(a.data) as f:
        attrs = {k: f.attrs[k] for k in f.attrs}
    ds = DepthActionDataset(a.data, "val")
    need = max(a.sample_batch, 64)
    items = [ds[i % len(ds)] for i in range(need)]
    torch.manual_seed(0)
    setups = {}
    for name, sec in (("before", before), ("after", after)):
        norm = Normalizer.from_dict({**attrs, **(sec.get("normalizer") or {})})
        p = build_predictor(predictor_config("env", sec), "env", norm)
        setups[name] = (p, int(sec["train"]["batch_size"]), _eval_predict_kw("env", sec.get("eval", {})))
        print(f"{name}: {count_parameters(p) / 1e6:.3f} M parameters, window_px {sec.get('window_px')}, "
              f"train batch {setups[name][1]}, sampler {setups[name][2]}")
    res: dict[str, dict[str, list[float]]] = {n: {"train_samples_per_s": [], "sample_ms_per_state": [],
                                                  "sample_ms_per_state_batch1": []} for n in setups}
    for _ in range(a.repeats):
        for name, (p, bs, kw) in setups.items():
            opt = torch.optim.AdamW(p.parameters(), lr=1e-4)
            p.train()
            t0 = time.perf_counter()
            for k in range(a.train_steps):
                b = _batch(items[(k * bs) % (need - bs):][:bs])
                opt.zero_grad(set_to_none=True)
                p.compute_loss(b).backward()
                opt.step()
            res[name]["train_samples_per_s"].append(a.train_steps * bs / (time.perf_counter() - t0))
            p.eval()
            b = _batch(items[:a.sample_batch])
            t0 = time.perf_counter()
            p.predict_delta_normalized(b["state"], b["action"], **kw)
            res[name]["sample_ms_per_state"].append(1e3 * (time.perf_counter() - t0) / a.sample_batch)
            b = _batch(items[:1])
            t0 = time.perf_counter()
            p.predict_delta_normalized(b["state"], b["action"], **kw)
            res[name]["sample_ms_per_state_batch1"].append(1e3 * (time.perf_counter() - t0))
    out = {n: {k: round(statistics.median(v), 2) for k, v in r.items()} for n, r in res.items()}
    out["after_over_before"] = {k: round(out["after"][k] / out["before"][k], 3) for k in out["after"]}
    out["threads"] = torch.get_num_threads()
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
