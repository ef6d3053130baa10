"""World-model files from trained predictor checkpoints, and the inference options from params."""
from __future__ import annotations

from pathlib import Path
from typing import Any

from ..predictors.checkpoint import CheckpointError, file_hash, load_checkpoint, predictor_from_part
from .diffusive_grain import DiffusiveGRAIN
from .spec import InputSpec

OPTION_KEYS = ("sampler", "num_inference_steps", "seed", "batch_size", "device")


def world_model_options(params: dict) -> dict[str, Any]:
    """Inference options of the image methods from ``params['worldmodel']`` (sampler, steps, seed,
    batch size): the planner trades accuracy for speed there, without retraining."""
    sec = dict(params.get("worldmodel") or {})
    unknown = set(sec) - set(OPTION_KEYS)
    if unknown:
        raise ValueError(f"params: unknown key(s) in worldmodel: {sorted(unknown)} (known: {list(OPTION_KEYS)})")
    return {k: v for k, v in sec.items() if v is not None}


def trained_part(ckpt_path: str | Path, h5_path: str | Path, kind: str) -> tuple[dict, InputSpec]:
    """A predictor checkpoint and the HDF5 it was trained on -> (part, input spec); the checkpoint's
    dataset hash must be that file's."""
    ckpt = load_checkpoint(ckpt_path)
    if ckpt["kind"] != kind:
        raise CheckpointError(ckpt_path, "kind", f"{ckpt['kind']!r}, expected {kind!r}")
    h = file_hash(h5_path)
    if ckpt["dataset_hash"] != h:
        raise CheckpointError(ckpt_path, "dataset_hash", f"{ckpt['dataset_hash']} is not {h5_path} ({h}): "
                                                         "the model was trained on other data")
    return ckpt, InputSpec.from_h5(h5_path)


def diffusivegrain_from_checkpoints(env_ckpt, env_h5, robot_ckpt, robot_h5, **options: Any) -> DiffusiveGRAIN:
    env, spec = trained_part(env_ckpt, env_h5, "env")
    robot, spec_r = trained_part(robot_ckpt, robot_h5, "robot")
    spec.check(spec_r, f"{robot_ckpt} (f_r, trained on {robot_h5})")
    return DiffusiveGRAIN(predictor_from_part(env, env_ckpt), predictor_from_part(robot, robot_ckpt), spec,
                          {"env": env["dataset_hash"], "robot": robot["dataset_hash"]}, **options)
