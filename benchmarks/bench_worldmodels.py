"""Benchmark every world model: prediction time per state at batch 1 and batch 256, and training
samples/s of each trained network, on this machine's CPU.

    OMP_NUM_THREADS=1 python benchmarks/bench_worldmodels.py            # after the default dvc repro
    python benchmarks/bench_worldmodels.py --batch 1 64 --repeats 3

States are real experiment-set samples (``evaluate_dataset.data``), repeated to the batch size; models
are the pipeline's world-model files (``evaluate_dataset.methods``) with the ``worldmodel`` inference
options. Training samples/s are timed on a few steps of each network at its params config, on
batches drawn from its own training data. Prints a table and JSON; the median of ``--repeats``.
"""
from __future__ import annotations

import argparse
import json
import statistics
import time

import torch

from diffusivegrain.config import load_params
from diffusivegrain.evaluation import load_samples
from diffusivegrain.evaluation.table3 import LABELS
from diffusivegrain.evaluation.stage import build_method
from diffusivegrain.worldmodels import InputSpec


def time_step(model, samples, batch: int, repeats: int) -> float:
    states = [samples[i % len(samples)].state for i in range(batch)]
    actions = [samples[i % len(samples)].action for i in range(batch)]
    model.step(states[:1], actions[:1])  # warm-up
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        model.step(states, actions)
        ts.append((time.perf_counter() - t0) / batch)
    return statistics.median(ts)


def training_rates(params: dict, steps: int = 5) -> dict[str, float]:
    """Samples/s of one optimiser step of each trained network at its params config."""
    from torch.utils.data import DataLoader

    from diffusivegrain.datasets import DepthActionDataset
    from diffusivegrain.predictors.model_file import build_predictor
    from diffusivegrain.predictors.normalizer import Normalizer
    from diffusivegrain.training.pose_data import PoseDataset
    from diffusivegrain.training.pose_stages import part_config
    from diffusivegrain.training.stages import predictor_config

    out = {}
    jobs = []
    for stage, kind in (("train_env", "env"), ("train_robot", "robot"), ("train_e2e", "env")):
        sec = params[stage]
        data = sec["data"][0] if isinstance(sec["data"], list) else sec["data"]
        norm = Normalizer.from_dict({**dict(InputSpec.from_h5(data).to_dict()), **_ranges(data), **(sec.get("normalizer") or {})})
        jobs.append((stage, build_predictor(predictor_config(kind, sec), kind, norm),
                     DepthActionDataset(data, "train", normalizer=norm), sec["train"]["batch_size"]))
    for stage, kind in (("train_grain", "grain"), ("train_pose_diffusion", "pose_diffusion")):
        sec = params[stage]
        for part in ("robot", "obstacles"):
            data = sec[part]["data"]
            norm = Normalizer.from_dict(_ranges(data))
            model = build_predictor(part_config(stage, sec, part, InputSpec.from_h5(data)), kind, norm)
            jobs.append((f"{stage}.{part}", model, PoseDataset(data, "train", stage == "train_grain", norm, part),
                         sec["train"]["batch_size"]))
    for name, model, ds, bs in jobs:
        opt = torch.optim.AdamW(model.parameters(), 1e-4)
        batches = list(DataLoader(ds, batch_size=bs, shuffle=True, generator=torch.Generator().manual_seed(0)))[:steps + 1]
        model.train()
        ts = []
        for i, b in enumerate(batches):
            t0 = time.perf_counter()
            loss = model(b)
            opt.zero_grad()
            loss.backward()
            opt.step()
            if i:  # the first step warms up
                ts.append(len(b["state"]) / (time.perf_counter() - t0))
        out[name] = statistics.median(ts)
    return out


def _ranges(path) -> dict:
    import h5py
    with h5py.File(path, "r") as f:
        return {k: f.attrs[k] for k in ("state_range_mm", "delta_range_mm")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--batch", type=int, nargs="+", default=[1, 256])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-training", action="store_true")
    args = ap.parse_args()
    params = load_params(args.params)
    sec = params["evaluate_dataset"]
    spec = InputSpec.from_h5(sec["data"])
    samples = load_samples(sec["data"], "val")
    res: dict[str, dict] = {"threads": torch.get_num_threads(), "predict_s_per_state": {}}
    for name, file in sec["methods"].items():
        model = build_method(name, file, spec, params)
        res["predict_s_per_state"][name] = {b: time_step(model, samples, b, args.repeats) for b in args.batch}
        print(f"{LABELS.get(name, name):28s} " + "  ".join(
            f"batch {b}: {1e3 * t:8.2f} ms/state" for b, t in res["predict_s_per_state"][name].items()), flush=True)
    if not args.no_training:
        res["train_samples_per_s"] = training_rates(params)
        for k, v in res["train_samples_per_s"].items():
            print(f"train {k:28s} {v:8.1f} samples/s", flush=True)
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
