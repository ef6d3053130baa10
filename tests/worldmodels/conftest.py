import numpy as np
import pytest

from diffusivegrain.datasets.action_image import ActionImageSpec
from diffusivegrain.geometry import ACTION_IDS
from diffusivegrain.predictors import (DiffusionConfig, EnvPredictor, EnvPredictorConfig, Normalizer, RobotPredictor,
                                       RobotPredictorConfig, UNetConfig)
from diffusivegrain.worldmodels import InputSpec

RES = 64
NORM = {"state_range_mm": [-40.0, 120.0], "delta_range_mm": [-120.0, 120.0]}


def make_spec(res: int = RES) -> InputSpec:
    return InputSpec.from_dict({"resolution": [res, res], "mm_per_px": 600.0 / res, "tank_mm": [600.0, 600.0],
                                "action_image": ActionImageSpec().to_dict(), "action_ids": ACTION_IDS})


def tiny_env() -> EnvPredictor:
    u = UNetConfig(5, 1, 4, [1, 2], 1, 0.0, 8)
    d = DiffusionConfig(num_train_timesteps=10, num_inference_steps=10, prediction_type="sample")
    return EnvPredictor(EnvPredictorConfig(u, d), Normalizer.from_dict(NORM))


def tiny_robot() -> RobotPredictor:
    return RobotPredictor(RobotPredictorConfig(UNetConfig(4, 1, 4, [1, 2], 1, 0.0, None)), Normalizer.from_dict(NORM))


@pytest.fixture
def spec():
    return make_spec()


@pytest.fixture
def dg(spec):
    import torch

    from diffusivegrain.worldmodels import DiffusiveGRAIN

    torch.manual_seed(0)
    return DiffusiveGRAIN(tiny_env(), tiny_robot(), spec, {"env": "md5:e", "robot": "md5:r"},
                          sampler="ddim", num_inference_steps=3, seed=0, batch_size=8)


@pytest.fixture(scope="session")
def processed(tmp_path_factory):
    from .data import build

    return build(tmp_path_factory.mktemp("wm"))


def stage_params(processed, tmp_path, stage: str) -> dict:
    """The smoke size's params for ``stage``, pointed at the tiny data and a temp model folder."""
    from pathlib import Path

    from diffusivegrain.config import deep_merge, read_raw_params

    raw = read_raw_params(Path(__file__).parents[2] / "params.yaml")
    p = deep_merge({k: v for k, v in raw.items() if k not in ("size", "sizes")}, raw["sizes"]["smoke"])
    p["size"] = "smoke"
    sec = p[stage]
    for part in ("robot", "obstacles"):
        if part in sec:
            sec[part]["data"] = str(processed / Path(sec[part]["data"]).name)
    sec["out_dir"] = str(tmp_path / Path(sec["out_dir"]).name)
    return p
