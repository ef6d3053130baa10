"""World-model files from trained predictor checkpoints, and the inference options from params."""
from __future__ import annotations

from pathlib import Path
from typing import Any

from ..predictors.model_file import CheckpointError, files_hash, load_checkpoint, predictor_from_part
from .diffusive_grain import DiffusiveGRAIN
from .e2e_diffusion import E2EDiffusion
from .registry import get
from .spec import InputSpec

OPTION_KEYS = ("sampler", "num_inference_steps", "seed", "batch_size", "device")


def world_model_options(params: dict, method: str | None = None) -> dict[str, Any]:
    """Inference options from ``params['worldmodel']`` (sampler, steps, seed, batch size, device): the
    planner trades accuracy for speed there, without retraining. With ``method``: only the options
    that method takes (a pose model has no sampler)."""
    sec = dict(params.get("worldmodel") or {})
    unknown = set(sec) - set(OPTION_KEYS)
    if unknown:
        raise ValueError(f"params: unknown key(s) in worldmodel: {sorted(unknown)} (known: {list(OPTION_KEYS)})")
    keys = OPTION_KEYS if method is None else get(method).option_keys
    return {k: v for k, v in sec.items() if v is not None and k in keys}


def trained_part(ckpt_path: str | Path, h5_paths, kind: str) -> tuple[dict, InputSpec]:
    """A predictor checkpoint and the HDF5 file(s) it was trained on -> (part, input spec); the
    checkpoint's dataset hash must be those files', and their specs must agree."""
    paths = [h5_paths] if isinstance(h5_paths, (str, Path)) else list(h5_paths)
    ckpt = load_checkpoint(ckpt_path)
    if ckpt["kind"] != kind:
        raise CheckpointError(ckpt_path, "kind", f"{ckpt['kind']!r}, expected {kind!r}")
    h = files_hash(paths)
    if ckpt["dataset_hash"] != h:
        raise CheckpointError(ckpt_path, "dataset_hash", f"{ckpt['dataset_hash']} is not that of "
                                                         f"{', '.join(map(str, paths))} ({h}): the model was trained on other data")
    spec = InputSpec.from_h5(paths[0])
    for p in paths[1:]:
        spec.check(InputSpec.from_h5(p), str(p))
    return ckpt, spec


def diffusivegrain_from_checkpoints(env_ckpt, env_h5, robot_ckpt, robot_h5, **options: Any) -> DiffusiveGRAIN:
    env, spec = trained_part(env_ckpt, env_h5, "env")
    robot, spec_r = trained_part(robot_ckpt, robot_h5, "robot")
    spec.check(spec_r, f"{robot_ckpt} (f_r, trained on {robot_h5})")
    return DiffusiveGRAIN(predictor_from_part(env, env_ckpt), predictor_from_part(robot, robot_ckpt), spec,
                          {"env": env["dataset_hash"], "robot": robot["dataset_hash"]}, **options)


def e2e_from_checkpoint(ckpt, h5_paths, **options: Any) -> E2EDiffusion:
    part, spec = trained_part(ckpt, h5_paths, "env")
    return E2EDiffusion(predictor_from_part(part, ckpt), spec, part["dataset_hash"], **options)
