"""Train one predictor variant outside DVC and print its final validation metrics.

Used to choose the default-size recipes. Overrides are a JSON dict
merged into the resolved ``train_env`` / ``train_robot`` section of params.yaml:

    python benchmarks/train_variant.py env x0_mse '{"diffusion": {"loss": "mse"}}'
    python benchmarks/train_variant.py robot compand '{"normalizer": {"delta_compand_mm": 10}}' \\
        --data processed/default/robot_augmented.h5 --out /tmp/variants

``--also-eval`` scores the trained model again on the whole validation split with other sampler
settings (a JSON list of ``{"sampler", "num_inference_steps", "seed"}``), without retraining:

    python benchmarks/train_variant.py env w40 '{"window_px": 40}' \\
        --also-eval '[{"num_inference_steps": 1}, {"num_inference_steps": 25}]'

Nothing is tracked in MLflow; checkpoints go to ``<out>/<name>/``.
"""
from __future__ import annotations

import argparse
import copy
import json
import time
from pathlib import Path

import h5py

from diffusivegrain.config import deep_merge, load_params
from diffusivegrain.datasets import DepthActionDataset
from diffusivegrain.predictors.model_file import file_hash, load_predictor
from diffusivegrain.predictors.normalizer import Normalizer
from diffusivegrain.training.metrics import env_metrics
from diffusivegrain.training.stages import STAGES, run_stage
from diffusivegrain.vision import poses_from_height


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("kind", choices=sorted(STAGES))
    ap.add_argument("name")
    ap.add_argument("overrides", nargs="?", default="{}")
    ap.add_argument("--data", help="HDF5 file (default: the section's data)")
    ap.add_argument("--out", default="/tmp/diffusivegrain_variants")
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--also-eval", default="[]", help="JSON list of extra eval settings (env only)")
    a = ap.parse_args()
    params = load_params(a.params)
    sec = deep_merge(copy.deepcopy(params[STAGES[a.kind]]), json.loads(a.overrides))
    sec["out_dir"] = str(Path(a.out) / a.name)
    path = Path(a.data or sec["data"])
    with h5py.File(path, "r") as f:
        attrs = {k: f.attrs[k] for k in f.attrs}
    norm = Normalizer.from_dict({**attrs, **(sec.get("normalizer") or {})})
    t0 = time.perf_counter()
    val = DepthActionDataset(path, "val", normalizer=norm)
    final = run_stage(a.kind, sec, params["size"], DepthActionDataset(path, "train", normalizer=norm),
                      val, norm, file_hash(path), poses_from_height, float(attrs["mm_per_px"]), track=False)
    wall = round(time.perf_counter() - t0, 1)
    extra = []
    for kw in json.loads(a.also_eval):
        model = load_predictor(Path(sec["out_dir"]) / "model.pt").eval()
        kw = {"seed": 0, **kw}
        m = env_metrics(model, val, poses_from_height, float(attrs["mm_per_px"]), None,
                        int(sec.get("eval", {}).get("batch_size", 16)), kw)
        extra.append({"eval": kw, **m})
    print(json.dumps({"name": a.name, "wall_s": wall, "section": sec, "final": final, "also_eval": extra},
                     indent=2, sort_keys=True, default=str))


if __name__ == "__main__":
    main()
