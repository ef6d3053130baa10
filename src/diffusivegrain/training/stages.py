"""Stage logic behind pipeline/train_env.py and pipeline/train_robot.py.

A params section (``train_env`` / ``train_robot``) looks like::

    data: processed/${size}/manipulator.h5   # from the convert stage (load_params fills in ${size})
    out_dir: models/${size}/env      # model.pt, metrics.json, samples.png, checkpoints/<run key>/
    unet: {base_channels, channel_mults, num_res_blocks, dropout, time_emb_dim, activation}
    normalizer: {delta_compand_mm}  # optional, overrides/extends the file's ranges
    diffusion: {...}                # train_env only, DiffusionConfig fields
    window_px: null                 # train_env (and train_e2e): learn the change in a window around the action
    change_weight: 0.0              # train_env (and train_e2e): pixels changing > change_mm weigh 1 + this in the loss
    change_mm: 3.0
    loss: mse                       # train_robot only
    train: {...}                    # TrainConfig fields
    eval: {n_samples, batch_size, n_figures, every, mm_per_px, sampler, num_inference_steps}
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import math
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from ..predictors.base import Predictor
from ..predictors.diffusion import make_scheduler
from ..predictors.figures import ENV_COLUMNS, ROBOT_COLUMNS, sample_figure
from ..predictors.model_file import build_predictor, read_torch_dict, write_torch_dict
from ..predictors.normalizer import Normalizer
from ..tracking import log_predictor
from ..utils.atomic import atomic_path, write_json_atomic
from .loop import TrainConfig, fit, setup_distributed
from .metrics import PosesFn, env_metrics, mean_displacement_per_action, robot_metrics

STAGES = {"env": "train_env", "robot": "train_robot"}


def predictor_config(kind: str, section: dict) -> dict:
    if kind == "env":
        return {"unet": dict(section["unet"]), "diffusion": dict(section.get("diffusion", {})),
                "window_px": section.get("window_px"), "change_weight": float(section.get("change_weight", 0.0)),
                "change_mm": float(section.get("change_mm", 3.0))}
    return {"unet": dict(section["unet"]), "loss": section.get("loss", "mse")}


def _eval_predict_kw(kind: str, ev: dict) -> dict:
    if kind != "env":
        return {}
    kw: dict[str, Any] = {"seed": int(ev.get("seed", 0))}
    if ev.get("sampler"):
        kw["sampler"] = ev["sampler"]
    if ev.get("num_inference_steps"):
        kw["num_inference_steps"] = int(ev["num_inference_steps"])
    return kw


@torch.no_grad()
def figure_rows(predictor: Predictor, ds: Dataset, n: int, predict_kw: dict) -> list[dict[str, np.ndarray]]:
    """Rows for Fig. 13 (env: with noise and an intermediate step near t = 2T/3) or Fig. 14 (robot)."""
    items = [ds[i] for i in range(min(n, len(ds)))]
    if not items:
        return []
    s = torch.stack([torch.as_tensor(it["state"]) for it in items]).to(predictor.device)
    a = torch.stack([torch.as_tensor(it["action"]) for it in items]).to(predictor.device)
    rows = [{"action": it["action"].numpy(), "input": predictor.normalizer.state_from_norm(it["state"][0]).numpy(),
             "label": it["target"][0].numpy()} for it in items]
    if predictor.kind == "env":
        dcfg = predictor.cfg.diffusion
        sampler = predict_kw.get("sampler", dcfg.sampler)
        steps = predict_kw.get("num_inference_steps", dcfg.num_inference_steps if sampler == dcfg.sampler else dcfg.num_train_timesteps)
        sched = make_scheduler(dcfg, sampler)
        sched.set_timesteps(steps)
        ts = [int(t) for t in sched.timesteps]
        t_mid = min(ts, key=lambda t: abs(t - round(dcfg.num_train_timesteps * 2 / 3)))
        delta, ex = predictor.sample_delta(s, a, sampler, steps, predict_kw.get("seed", 0), [t_mid])
        for i, r in enumerate(rows):
            r.update(noise=ex["noise"][i, 0].cpu().numpy(), intermediate=ex[f"t{t_mid}"][i, 0].cpu().numpy(),
                     output=delta[i, 0].cpu().numpy())
    else:
        delta = predictor.predict_delta_normalized(s, a)
        for i, r in enumerate(rows):
            r["output"] = delta[i, 0].cpu().numpy()
    return rows


# TrainConfig fields that change how a run is executed or logged, not what it learns
_RUN_KEY_IGNORES = ("num_workers", "checkpoint_every", "keep_last", "num_threads", "device", "amp")


def run_key(predictor: Predictor, tcfg: TrainConfig, dataset_hash: str) -> str:
    """Identity of a training run: model config, normaliser, training recipe and data.

    Epoch checkpoints live in ``out_dir/checkpoints/<run_key>/``, so an interrupted run resumes,
    while a changed param or dataset (a new size, a new recipe) starts its own run instead of
    meeting a checkpoint that no longer matches."""
    recipe = {k: v for k, v in tcfg.to_dict().items() if k not in _RUN_KEY_IGNORES}
    blob = json.dumps({"config": predictor.config_dict(), "normalizer": predictor.normalizer.to_dict(),
                       "train": recipe, "data": dataset_hash}, sort_keys=True, default=str)
    return hashlib.sha1(blob.encode()).hexdigest()[:12]


def run_stage(kind: str, section: dict, size: str, train_ds: Dataset, val_ds: Dataset | None,
              normalizer: Normalizer, dataset_hash: str, poses_fn: PosesFn | None = None,
              mm_per_px: float | None = None, track: bool = True, params_to_log: dict | None = None,
              stop_after_epochs: int | None = None, stage: str | None = None,
              input_spec: dict | None = None) -> dict[str, Any]:
    """Build, train (resuming), evaluate and log one predictor. Returns the final metrics.
    ``stage``: the DVC stage it runs for (default: ``STAGES[kind]``; E2E-Diffusion trains an env
    predictor in its own stage). ``input_spec`` (``InputSpec.to_dict()`` of the training data) is
    saved in ``out_dir/model.pt``, so a user of the file can check their data against it."""
    if kind not in STAGES:
        raise ValueError(f"kind must be one of {sorted(STAGES)}, got {kind!r}")
    stage = stage or STAGES[kind]
    out_dir = Path(section.get("out_dir", f"models/{kind}"))
    tcfg = TrainConfig.from_dict(dict(section.get("train", {})))
    ev = dict(section.get("eval", {}))
    torch.manual_seed(tcfg.seed)
    predictor = build_predictor(predictor_config(kind, section), kind, normalizer)
    key = run_key(predictor, tcfg, dataset_hash)
    run_dir = out_dir / "checkpoints" / key
    di = setup_distributed(tcfg.device)
    pkw = _eval_predict_kw(kind, ev)
    mpp = float(mm_per_px if mm_per_px is not None else ev.get("mm_per_px", 1.0))
    every = int(ev.get("every", 1))
    action_means = None
    if kind == "robot" and poses_fn is not None and di.is_main:
        action_means = mean_displacement_per_action(train_ds, poses_fn, mpp, normalizer, ev.get("n_baseline_samples", 512))

    ctx = contextlib.nullcontext(None)
    if track and di.is_main:
        from ..tracking import stage_run
        ctx = stage_run(stage, size, params=params_to_log or {stage: section},
                        tags={"predictor": kind, "dataset_hash": dataset_hash, "device": str(di.device),
                              "world_size": str(di.world_size)})
    with ctx as mlf:
        def hook(p: Predictor, epoch: int, is_last: bool) -> dict[str, float]:
            out: dict[str, float] = {}
            if val_ds is None or poses_fn is None or not (is_last or epoch % every == 0):
                return out
            t0 = time.perf_counter()
            n, bs = ev.get("n_samples", 64), int(ev.get("batch_size", 16))
            if kind == "env":
                out = env_metrics(p, val_ds, poses_fn, mpp, n, bs, pkw)
            else:
                out = robot_metrics(p, val_ds, poses_fn, mpp, action_means, n, bs)
            out["val_metrics_s"] = time.perf_counter() - t0  # logged, not stored (without_timings)
            return {k: v for k, v in out.items() if not math.isnan(v)}

        if mlf is not None:
            mlf.log_dict(predictor.config_dict(), "model/config.json")
            mlf.log_dict(normalizer.to_dict(), "model/normalizer.json")
            mlf.set_tag("run_key", key)
        history = fit(predictor, train_ds, val_ds, run_dir, dataset_hash, tcfg, logger=mlf, epoch_hook=hook,
                      stop_after_epochs=stop_after_epochs, dist_info=di)
        final = dict(history[-1]) if history else {}
        if di.is_main and history and int(final.get("epoch", 0)) == tcfg.epochs:
            if input_spec is None:
                with atomic_path(out_dir / "model.pt") as tmp:
                    shutil.copyfile(run_dir / "model.pt", tmp)
            else:
                ckpt = read_torch_dict(run_dir / "model.pt", ())
                write_torch_dict(out_dir / "model.pt", {**ckpt, "input_spec": input_spec})
            for other in (out_dir / "checkpoints").iterdir():  # runs of other recipes / data
                if other.is_dir() and other.name != key:
                    shutil.rmtree(other)
            for legacy in out_dir.glob("epoch_*.pt"):  # checkpoints of the layout before run keys
                legacy.unlink()
            n_fig = int(ev.get("n_figures", 4))
            if n_fig and val_ds is not None and len(val_ds):
                predictor.eval()
                fig = sample_figure(figure_rows(predictor, val_ds, n_fig, pkw),
                                    ENV_COLUMNS if kind == "env" else ROBOT_COLUMNS)
                with atomic_path(out_dir / "samples.png") as tmp:  # never in place: DVC may hardlink it
                    fig.savefig(tmp, dpi=100, format="png")
                if mlf is not None:
                    mlf.log_figure(fig, f"figures/{stage}_samples.png")
                import matplotlib.pyplot as plt
                plt.close(fig)
            write_json_atomic(out_dir / "metrics.json", final)
            if mlf is not None:
                example = (val_ds if val_ds is not None and len(val_ds) else train_ds)[0]
                log_predictor(mlf, predictor, normalizer.state_from_norm(torch.as_tensor(example["state"])[None]),
                              torch.as_tensor(example["action"])[None], f"f_{kind}")
                mlf.log_artifact(str(out_dir / "model.pt"), "model")
                mlf.log_artifact(str(out_dir / "metrics.json"))
    return final


def _vision_poses_fn() -> PosesFn | None:
    """The shared vision module's pose reader, once it exists (``diffusivegrain.vision``)."""
    try:
        from ..vision import poses_from_height  # type: ignore[attr-defined]
    except ImportError:
        return None
    return poses_from_height


def stage_main(kind: str, params_path: str = "params.yaml", track: bool = True, stage: str | None = None) -> dict[str, Any]:
    """Entry for pipeline/train_{env,robot,e2e}.py: params -> datasets -> run_stage.

    Reads ``section['data']`` (one HDF5 file, or a list trained on together: E2E-Diffusion) through
    ``DepthActionDataset(path, split)``; the normaliser and ``mm_per_px`` come from the files'
    attributes, which must agree.
    """
    from torch.utils.data import ConcatDataset

    from ..config import load_params
    from ..datasets import DepthActionDataset
    from ..datasets.h5io import input_spec_attrs, open_h5
    from ..predictors.model_file import files_hash

    params = load_params(params_path)
    stage = stage or STAGES[kind]
    section = params[stage]
    paths = [Path(p) for p in (section["data"] if isinstance(section["data"], list) else [section["data"]])]
    attrs = []
    for path in paths:
        with open_h5(path) as f:
            attrs.append({k: f.attrs[k] for k in f.attrs})
            if path == paths[0]:
                spec = input_spec_attrs(f)  # saved in model.pt: what the model takes
    for path, a in zip(paths[1:], attrs[1:]):
        for k in ("resolution", "mm_per_px", "tank_mm", "state_range_mm", "delta_range_mm"):
            if not np.array_equal(np.asarray(a[k]), np.asarray(attrs[0][k])):
                raise ValueError(f"{path}: attribute {k!r} = {a[k]!r} differs from {paths[0]} ({attrs[0][k]!r})")
    normalizer = Normalizer.from_dict({**attrs[0], **dict(section.get("normalizer") or {})})
    mm_per_px = float(attrs[0]["mm_per_px"]) if "mm_per_px" in attrs[0] else section.get("eval", {}).get("mm_per_px")
    poses_fn = _vision_poses_fn()
    if poses_fn is None:
        print(f"{stage}: diffusivegrain.vision.poses_from_height not found; cm metrics skipped")

    def split(name: str):
        ds = [DepthActionDataset(p, split=name, normalizer=normalizer) for p in paths]
        return ds[0] if len(ds) == 1 else ConcatDataset(ds)

    final = run_stage(kind, section, params["size"], split("train"), split("val"), normalizer, files_hash(paths),
                      poses_fn, mm_per_px, track=track, params_to_log={stage: section, "size": params["size"]},
                      stage=stage, input_spec=spec)
    from ..utils.repo import reports_dir
    write_json_atomic(reports_dir(params) / f"{stage}_metrics.json", final)  # declared in dvc.yaml
    print(json.dumps(final, indent=2, sort_keys=True))
    return final
