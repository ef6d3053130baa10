"""GRAIN's heads: the loss option (MSE or L1 on the scaled change) and its checks."""
import pytest
import torch

from diffusivegrain.predictors import Normalizer
from diffusivegrain.predictors.grain import GRAINConfig, GRAINPredictor


def _model(loss: str) -> GRAINPredictor:
    torch.manual_seed(0)
    cfg = GRAINConfig(head="robot", vit={"image_size": 16, "patch": 8, "dim": 16, "depth": 1, "heads": 2}, loss=loss)
    return GRAINPredictor(cfg, Normalizer(state_range_mm=(-50.0, 50.0), delta_range_mm=(-20.0, 20.0)))


def test_grain_loss_is_the_masked_mean_of_the_chosen_penalty():
    g = torch.Generator().manual_seed(1)
    batch = {"state": torch.rand(3, 1, 16, 16, generator=g) * 2 - 1, "action": torch.rand(3, 3, 16, 16, generator=g) * 2 - 1,
             "robot_target": torch.randn(3, 3, generator=g), "robot_valid": torch.tensor([True, False, True])}
    for loss, penalty in (("mse", lambda e: e ** 2), ("l1", lambda e: e.abs())):
        m = _model(loss)
        with torch.no_grad():
            err = m.head_forward(batch["state"], batch["action"]) - batch["robot_target"]
            want = penalty(err[[0, 2]]).mean()
            assert torch.allclose(m.compute_loss(batch), want, atol=1e-6)
    assert _model("l1").config_dict()["loss"] == "l1"


def test_grain_rejects_an_unknown_loss():
    with pytest.raises(ValueError, match="GRAINConfig.loss"):
        GRAINConfig(loss="huber")
