"""Stages train_grain and train_pose_diffusion: two networks each (robot, obstacles), then one world-model file.

Params section (``train_grain`` / ``train_pose_diffusion``)::

    out_dir: models/${size}/grain    # <part>/model.pt, <part>/checkpoints/<run key>/, <method>.pt
    robot: {data: processed/${size}/robot_augmented.h5, train: {...}}   # train: merged over the section's
    obstacles: {data: processed/${size}/manipulator.h5}
    vit: {...}, loss: mse | l1  (GRAIN)  |  mlp: {...}, diffusion: {...}  (Pose-Diffusion)
    train: {...}                     # TrainConfig fields
    eval: {sampler, num_inference_steps, seed}   (Pose-Diffusion)

Validation metrics per part (cm, on the part's own validation split, labels from the images):
the model's error and the no-change error of the same observations, over all of them and over those
that moved more than ``MOVED_MM`` (f_e's moved-obstacle figure, on the same split).
"""
from __future__ import annotations

import contextlib
import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..config import deep_merge
from ..predictors.grain import GRAINPredictor
from ..predictors.model_file import build_predictor, files_hash
from ..predictors.normalizer import Normalizer
from ..predictors.poses import MOVE_SCALE_MM, MOVED_MM
from ..utils.atomic import atomic_path, write_json_atomic
from ..utils.repo import reports_dir
from ..worldmodels.spec import InputSpec
from .loop import TrainConfig, fit
from .pose_data import PoseDataset
from .stages import run_key

PARTS = ("robot", "obstacles")
METHODS = {"train_grain": ("grain", "grain"), "train_pose_diffusion": ("pose_diffusion", "pose_diffusion")}


def part_config(stage: str, section: dict, part: str, spec: InputSpec) -> dict[str, Any]:
    if stage == "train_grain":
        return {"head": part, "vit": {**dict(section["vit"]), "image_size": spec.resolution[0]},
                "loss": section.get("loss", "mse")}
    return {"target": part, "mlp": dict(section.get("mlp", {})), "diffusion": dict(section.get("diffusion", {}))}


@torch.no_grad()
def part_errors(model, ds: PoseDataset, part: str, ev: dict, batch_size: int = 64) -> dict[str, float]:
    """Mean position error (cm) of the part's output on ``ds`` and of no change, same observations."""
    model.eval()
    err, base = [], []
    for i in range(0, len(ds), batch_size):
        items = [ds[j] for j in range(i, min(i + batch_size, len(ds)))]
        b = {k: torch.stack([it[k] for it in items]) for k in items[0]}
        if isinstance(model, GRAINPredictor):
            out = model.head_forward(b["state"], b["action"], b["obstacles"], b["obstacle_present"])
        else:
            seeds = [int(ev.get("seed", 0))] * len(items)
            out = model.sample(b["state"], ev.get("sampler"), ev.get("num_inference_steps"), seeds)
            out = out.view(len(items), -1, 2) if part == "obstacles" else out
        if part == "robot":
            m = b["robot_valid"]
            e = (out[:, :2] - b["robot_target"][:, :2]).norm(dim=1)[m] * MOVE_SCALE_MM
            z = b["robot_target"][:, :2].norm(dim=1)[m] * MOVE_SCALE_MM
        else:
            m = b["obstacle_valid"]
            e = (out - b["obstacle_target"]).norm(dim=-1)[m] * MOVE_SCALE_MM
            z = b["obstacle_target"].norm(dim=-1)[m] * MOVE_SCALE_MM
        err += e.tolist()
        base += z.tolist()
    err, base = np.asarray(err), np.asarray(base)
    moved = base > MOVED_MM

    def cm(x: np.ndarray) -> float:
        return float(np.mean(x)) / 10 if len(x) else float("nan")

    return {"val_err_cm": cm(err), "val_err_cm_nochange": cm(base), "val_n": float(len(err)),
            "val_err_moving_cm": cm(err[moved]), "val_err_moving_cm_nochange": cm(base[moved]),
            "val_n_moving": float(moved.sum())}


def train_part(stage: str, section: dict, part: str, size: str, track: bool) -> tuple[Any, str, InputSpec, dict]:
    data = Path(section[part]["data"])
    spec = InputSpec.from_h5(data)
    normalizer = Normalizer.from_dict(_attrs(data))
    images = stage == "train_grain"
    kind = METHODS[stage][0]
    train_ds = PoseDataset(data, "train", images, normalizer, part)
    val_ds = PoseDataset(data, "val", images, normalizer, part)
    tcfg = TrainConfig.from_dict(deep_merge(dict(section.get("train") or {}), dict(section[part].get("train") or {})))
    if tcfg.hflip:  # the loop mirrors image tensors; these targets are positions, which it would leave as they are
        raise ValueError(f"params: {stage}.train.hflip: not supported (mirroring the images would not mirror "
                         "the pose targets)")
    torch.manual_seed(tcfg.seed)
    model = build_predictor(part_config(stage, section, part, spec), kind, normalizer)
    dhash = files_hash([data])
    out_dir = Path(section["out_dir"]) / part
    key = run_key(model, tcfg, dhash)
    ev = dict(section.get("eval", {}))
    ctx = contextlib.nullcontext(None)
    if track:
        from ..tracking import stage_run
        ctx = stage_run(stage, size, params={stage: section}, tags={"part": part, "dataset_hash": dhash, "run_key": key})
    with ctx as mlf:
        history = fit(model, train_ds, val_ds, out_dir / "checkpoints" / key, dhash, tcfg, logger=mlf)
        with atomic_path(out_dir / "model.pt") as tmp:
            shutil.copyfile(out_dir / "checkpoints" / key / "model.pt", tmp)
        metrics = {**history[-1], **part_errors(model, val_ds, part, ev)}
        if mlf is not None:
            mlf.log_metrics({k: v for k, v in metrics.items() if k != "epoch" and v == v})
            mlf.log_artifact(str(out_dir / "model.pt"), "model")
    return model, dhash, spec, metrics


def _attrs(path: Path) -> dict:
    from ..datasets.h5io import open_h5

    with open_h5(path) as f:
        return {k: f.attrs[k] for k in ("state_range_mm", "delta_range_mm")}


def stage_main(stage: str, params: dict, track: bool = True) -> dict[str, Any]:
    from ..worldmodels import get

    section = params[stage]
    models, hashes, specs, metrics = {}, {}, {}, {}
    for part in PARTS:
        models[part], hashes[part], specs[part], metrics[part] = train_part(stage, section, part, params["size"], track)
        print(f"{stage} {part}: " + json.dumps({k: round(v, 4) for k, v in metrics[part].items()}))
    specs["robot"].check(specs["obstacles"], f"{section['obstacles']['data']} (obstacle model's data)")
    method = get(METHODS[stage][1])(models["robot"], models["obstacles"], specs["robot"], hashes)
    method.save(Path(section["out_dir"]) / f"{method.name}.pt")
    write_json_atomic(reports_dir(params) / f"{stage}_metrics.json", metrics)
    return metrics
