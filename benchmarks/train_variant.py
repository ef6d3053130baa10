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

``e2e`` trains E2E-Diffusion (``train_e2e``: f_e's network on every file of its ``data`` list, or of
``--data``, scored on their validation splits together).

``grain`` and ``pose_diffusion`` train one part (``--part robot|obstacles``) of those baselines
with overrides merged into ``train_grain`` / ``train_pose_diffusion``, and print the part's
validation errors (all observations and those that moved more than 5 mm, beside no change):

    python benchmarks/train_variant.py grain lr3e-4 '{"train": {"lr": 3.0e-4}}' --part obstacles \
        --data processed/default/manipulator.h5

``--score MODEL`` skips training and scores an existing env / E2E model file with the ``--also-eval``
settings on the validation split of ``--data`` (or the section's data):

    python benchmarks/train_variant.py e2e base --score models/default/e2e/model.pt \
        --also-eval '[{"sampler": "ddpm", "num_inference_steps": 20}]'

Nothing is tracked in MLflow; checkpoints go to ``<out>/<name>/``.
"""
from __future__ import annotations

import argparse
import copy
import json
import time
from pathlib import Path

import h5py
from torch.utils.data import ConcatDataset

from diffusivegrain.config import deep_merge, load_params
from diffusivegrain.datasets import DepthActionDataset
from diffusivegrain.predictors.model_file import files_hash, load_predictor
from diffusivegrain.predictors.normalizer import Normalizer
from diffusivegrain.training.metrics import env_metrics
from diffusivegrain.training.pose_stages import METHODS, PARTS, train_part
from diffusivegrain.training.stages import STAGES, run_stage
from diffusivegrain.vision import poses_from_height


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    pose_kinds = {METHODS[st][0]: st for st in METHODS}
    image_kinds = {**STAGES, "e2e": "train_e2e"}
    ap.add_argument("kind", choices=sorted(image_kinds) + sorted(pose_kinds))
    ap.add_argument("name")
    ap.add_argument("overrides", nargs="?", default="{}")
    ap.add_argument("--data", nargs="+", help="HDF5 file(s) (default: the section's data)")
    ap.add_argument("--out", default="/tmp/diffusivegrain_variants")
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--also-eval", default="[]", help="JSON list of extra eval settings (env only)")
    ap.add_argument("--part", choices=PARTS, help="grain / pose_diffusion: which network to train")
    ap.add_argument("--score", help="env / e2e: score this model file with --also-eval instead of training")
    a = ap.parse_args()
    params = load_params(a.params)
    if a.kind in pose_kinds:
        if a.part is None:
            ap.error(f"{a.kind} needs --part ({' or '.join(PARTS)})")
        stage = pose_kinds[a.kind]
        sec = deep_merge(copy.deepcopy(params[stage]), json.loads(a.overrides))
        sec["out_dir"] = str(Path(a.out) / a.name)
        if a.data:
            sec[a.part] = {**sec[a.part], "data": a.data[0]}
        t0 = time.perf_counter()
        metrics = train_part(stage, sec, a.part, params["size"], track=False)[3]
        print(json.dumps({"name": a.name, "part": a.part, "wall_s": round(time.perf_counter() - t0, 1),
                          "section": sec, "final": metrics}, indent=2, sort_keys=True, default=str))
        return
    stage = image_kinds[a.kind]
    sec = deep_merge(copy.deepcopy(params[stage]), json.loads(a.overrides))
    sec["out_dir"] = str(Path(a.out) / a.name)
    data = sec["data"] if isinstance(sec["data"], list) else [sec["data"]]
    paths = [Path(p) for p in (a.data or data)]
    with h5py.File(paths[0], "r") as f:
        attrs = {k: f.attrs[k] for k in f.attrs}
    norm = Normalizer.from_dict({**attrs, **(sec.get("normalizer") or {})})
    if a.score:  # the model's own scaling
        norm = load_predictor(a.score).normalizer

    def split(name: str):
        ds = [DepthActionDataset(p, name, normalizer=norm) for p in paths]
        return ds[0] if len(ds) == 1 else ConcatDataset(ds)

    t0 = time.perf_counter()
    val = split("val")
    if a.score:
        sec["out_dir"] = str(Path(a.score).parent)
        final = None
    else:
        final = run_stage("robot" if a.kind == "robot" else "env", sec, params["size"], split("train"), val, norm,
                          files_hash(paths), poses_from_height, float(attrs["mm_per_px"]), track=False, stage=stage)
    wall = round(time.perf_counter() - t0, 1)
    extra = []
    for kw in json.loads(a.also_eval):
        model = load_predictor(a.score or Path(sec["out_dir"]) / "model.pt").eval()
        kw = {"seed": 0, **kw}
        m = env_metrics(model, val, poses_from_height, float(attrs["mm_per_px"]), None,
                        int(sec.get("eval", {}).get("batch_size", 16)), kw)
        extra.append({"eval": kw, **m})
    print(json.dumps({"name": a.name, "wall_s": wall, "section": sec, "final": final, "also_eval": extra},
                     indent=2, sort_keys=True, default=str))


if __name__ == "__main__":
    main()
