"""World-model files from predictor checkpoints: dataset hash and input spec are checked."""
import json

import h5py
import numpy as np
import pytest

from diffusivegrain.datasets.action_image import ActionImageSpec
from diffusivegrain.geometry import ACTION_IDS
from diffusivegrain.predictors import CheckpointError, file_hash, save_checkpoint
from diffusivegrain.worldmodels import InputSpecError, load_world_model
from diffusivegrain.worldmodels.build import diffusivegrain_from_checkpoints, world_model_options

from .conftest import tiny_env, tiny_robot


def _h5(path, res, tag):
    with h5py.File(path, "w") as f:
        f.attrs.update({"resolution": np.array([res, res]), "mm_per_px": 600.0 / res, "tank_mm": np.array([600.0, 600.0]),
                        "action_image": json.dumps(ActionImageSpec().to_dict()), "action_ids": json.dumps(ACTION_IDS),
                        "dataset": tag})
    return path


def test_pack_checks_hash_and_spec(tmp_path):
    e_h5, r_h5 = _h5(tmp_path / "m.h5", 64, "m"), _h5(tmp_path / "r.h5", 64, "r")
    e = save_checkpoint(tmp_path / "e.pt", tiny_env(), file_hash(e_h5), 1)
    r = save_checkpoint(tmp_path / "r.pt", tiny_robot(), file_hash(r_h5), 1)
    m = diffusivegrain_from_checkpoints(e, e_h5, r, r_h5, sampler="ddim", num_inference_steps=2)
    back = load_world_model(m.save(tmp_path / "dg.pt"))
    assert back.dataset_hashes == {"env": file_hash(e_h5), "robot": file_hash(r_h5)}
    assert back.input_spec.resolution == (64, 64)
    with pytest.raises(CheckpointError, match="dataset_hash"):
        diffusivegrain_from_checkpoints(e, r_h5, r, r_h5)
    r96_h5 = _h5(tmp_path / "r96.h5", 96, "r")
    r96 = save_checkpoint(tmp_path / "r96.pt", tiny_robot(), file_hash(r96_h5), 1)
    with pytest.raises(InputSpecError, match="r96.pt.*'resolution'"):
        diffusivegrain_from_checkpoints(e, e_h5, r96, r96_h5)


def test_world_model_options_refuse_unknown_keys():
    assert world_model_options({"worldmodel": {"sampler": "ddim", "seed": None}}) == {"sampler": "ddim"}
    assert world_model_options({"worldmodel": {"sampler": "ddim", "seed": 0}}, "no_change") == {}
    with pytest.raises(ValueError, match="worldmodel.*'steps'"):
        world_model_options({"worldmodel": {"steps": 3}})


def test_the_image_sampler_option_goes_to_image_models_only():
    """Pose-Diffusion's vector models sample as they were trained and validated; the params'
    sampler is chosen for the image models (f_e, E2E)."""
    sec = {"worldmodel": {"sampler": "ddpm", "num_inference_steps": 20, "seed": 3}}
    assert world_model_options(sec, "diffusivegrain") == {"sampler": "ddpm", "num_inference_steps": 20, "seed": 3}
    assert world_model_options(sec, "pose_diffusion") == {"seed": 3}
