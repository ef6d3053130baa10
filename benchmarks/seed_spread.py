"""Seed spread of Table 3: retrain the default-size models with several seeds and report how much
each method's test-set errors move (outside ``dvc repro``; a few times the training budget).

    nice python benchmarks/seed_spread.py --seeds 0 1 2 --pipeline-seed 0 --out benchmarks/out/seed_spread

Each seed sets ``train.seed`` of every training stage; models go to ``<out>/seed<k>/``, the data are
the pipeline's (``processed/<size>/``). ``--pipeline-seed k`` scores the pipeline's own models (those of
``evaluate_dataset.methods``, trained with ``train.seed: k``) as seed k instead of training it again.
Prints per method the mean, min and max over seeds of the obstacle, moved-obstacle and robot MAE (cm)
on the test split, and DiffusiveGRAIN's moved-obstacle MAE over no change's on the validation split;
writes them to ``<out>/seed_spread.json``. Each seed's scores are kept in ``<out>/seed<k>.json`` as it
finishes; ``--reuse`` takes a seed's scores from there instead of training it again, so seeds can run
in separate processes and be gathered afterwards.
"""
from __future__ import annotations

import argparse
import copy
import json
from pathlib import Path

import numpy as np

from diffusivegrain.config import load_params
from diffusivegrain.evaluation.stage import evaluate_split
from diffusivegrain.training.pose_stages import stage_main as train_pose_stage
from diffusivegrain.training.stages import run_stage
from diffusivegrain.utils.atomic import write_json_atomic
from diffusivegrain.worldmodels.build import diffusivegrain_from_checkpoints, e2e_from_checkpoint

KEYS = ("obstacle_cm", "obstacle_moved_cm", "robot_cm")


def score(params: dict) -> dict:
    test, _ = evaluate_split(params, "test")
    val, _ = evaluate_split(params, "val")
    ratio = val["diffusivegrain"]["obstacle_moved_cm"] / val["no_change"]["obstacle_moved_cm"]
    return {"test": test, "val": val, "val_moved_ratio_to_no_change": ratio}


def train_seed(params: dict, seed: int, out: Path) -> dict:
    import h5py
    from torch.utils.data import ConcatDataset

    from diffusivegrain.datasets import DepthActionDataset
    from diffusivegrain.predictors.model_file import files_hash
    from diffusivegrain.predictors.normalizer import Normalizer
    from diffusivegrain.vision import poses_from_height

    p = copy.deepcopy(params)
    for st in ("train_env", "train_robot", "train_e2e", "train_grain", "train_pose_diffusion"):
        p[st]["train"]["seed"] = seed
        p[st]["out_dir"] = str(out / st)
    for st, kind in (("train_env", "env"), ("train_robot", "robot"), ("train_e2e", "env")):
        sec = p[st]
        paths = sec["data"] if isinstance(sec["data"], list) else [sec["data"]]
        with h5py.File(paths[0], "r") as f:
            attrs = {k: f.attrs[k] for k in f.attrs}
        norm = Normalizer.from_dict({**attrs, **(sec.get("normalizer") or {})})
        ds = lambda split: ConcatDataset([DepthActionDataset(x, split, normalizer=norm) for x in paths])
        run_stage(kind, sec, p["size"], ds("train"), ds("val"), norm, files_hash(paths), poses_from_height,
                  float(attrs["mm_per_px"]), track=False, stage=st)
    for st in ("train_grain", "train_pose_diffusion"):
        train_pose_stage(st, p, track=False)
    env, rob, e2e = p["train_env"], p["train_robot"], p["train_e2e"]
    diffusivegrain_from_checkpoints(Path(env["out_dir"]) / "model.pt", env["data"], Path(rob["out_dir"]) / "model.pt",
                                    rob["data"]).save(out / "diffusivegrain.pt")
    e2e_from_checkpoint(Path(e2e["out_dir"]) / "model.pt", e2e["data"]).save(out / "e2e_diffusion.pt")
    files = {"e2e_diffusion": out / "e2e_diffusion.pt", "pose_diffusion": out / "train_pose_diffusion/pose_diffusion.pt",
             "grain": out / "train_grain/grain.pt", "diffusivegrain": out / "diffusivegrain.pt",
             "diffusivegrain_no_eaa": out / "diffusivegrain.pt", "no_change": None}
    p["evaluate_dataset"]["methods"] = {k: None if v is None else str(v) for k, v in files.items()}
    return score(p)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--pipeline-seed", type=int, default=None,
                    help="score the pipeline's models as this seed instead of training it again")
    ap.add_argument("--reuse", action="store_true", help="take a seed's scores from <out>/seed<k>.json if present")
    ap.add_argument("--out", default="benchmarks/out/seed_spread")
    args = ap.parse_args()
    params = load_params(args.params)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs = {}
    for s in args.seeds:
        done = out / f"seed{s}.json"
        if args.reuse and done.exists():
            runs[s] = json.loads(done.read_text())
            continue
        runs[s] = score(params) if s == args.pipeline_seed else train_seed(params, s, out / f"seed{s}")
        write_json_atomic(done, runs[s])
    spread = {}
    for m in runs[args.seeds[0]]["test"]:
        spread[m] = {k: {"mean": float(np.mean(v)), "min": float(np.min(v)), "max": float(np.max(v))}
                     for k in KEYS for v in [[runs[s]["test"][m][k] for s in args.seeds]]}
        print(f"test {m:22s} " + "  ".join(f"{k} {d['mean']:.2f} [{d['min']:.2f}, {d['max']:.2f}]"
                                           for k, d in spread[m].items()))
    ratios = [runs[s]["val_moved_ratio_to_no_change"] for s in args.seeds]
    print("val DiffusiveGRAIN / no change, moved obstacles: " + " ".join(f"{r:.3f}" for r in ratios))
    write_json_atomic(out / "seed_spread.json", {"seeds": args.seeds, "pipeline_seed": args.pipeline_seed, "runs": runs,
                                                 "spread": spread, "val_moved_ratio_to_no_change": ratios})


if __name__ == "__main__":
    main()
