import numpy as np
import pytest
import torch

from diffusivegrain.evaluation.eaa import drawn_centroid_px, eaa_effect, eaa_figures
from diffusivegrain.worldmodels.base import SystemState
from diffusivegrain.worldmodels.scene import action_batch
from tests.worldmodels.conftest import make_spec, tiny_env, tiny_robot


def _images(n: int, res: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(1)
    return torch.rand(n, 1, res, res, generator=g) * 10.0


def test_centroid_of_a_drawn_square():
    a = -torch.ones(3, 16, 16)
    a[0, 2:6, 8:12] = 1.0
    assert np.allclose(drawn_centroid_px(a), [3.5, 9.5])
    assert drawn_centroid_px(-torch.ones(3, 16, 16)) is None


def test_shift_and_change_difference_follow_the_action_pose():
    torch.manual_seed(0)
    spec, env = make_spec(), tiny_env()
    x0 = [np.array([300.0, 300.0, np.pi / 2])] * 2
    moved = [np.array([320.0, 300.0, np.pi / 2]), np.array([300.0, 300.0, np.pi / 2 + np.radians(10)])]
    images = _images(2, spec.resolution[0])
    a0 = action_batch(spec, x0, ["FP", "FP"])
    same = eaa_figures(env, images, a0, a0, x0, x0, spec.mm_per_px)
    for r in same:
        assert r["region_shift_mm"] == 0.0 and r["heading_shift_deg"] == 0.0 and r["change_diff_mm"] == 0.0
    rows = eaa_figures(env, images, a0, action_batch(spec, moved, ["FP", "FP"]), x0, moved, spec.mm_per_px)
    assert rows[0]["region_shift_mm"] == pytest.approx(20.0, abs=1.5)
    assert rows[0]["heading_shift_deg"] == 0.0
    assert rows[1]["heading_shift_deg"] == pytest.approx(10.0)
    assert all(r["change_diff_mm"] > 0.0 for r in rows)  # the network reads the action image


def test_effect_skips_states_without_a_robot():
    torch.manual_seed(0)
    spec = make_spec()
    images = _images(3, spec.resolution[0])[:, 0].numpy()
    states = [SystemState(robot=np.array([300.0, 250.0, np.pi / 2]), obstacles=np.zeros((0, 2)), height_mm=images[0],
                          mm_per_px=spec.mm_per_px),
              SystemState(robot=None, obstacles=np.zeros((0, 2)), height_mm=images[1], mm_per_px=spec.mm_per_px),
              SystemState(robot=np.array([200.0, 300.0, 1.2]), obstacles=np.zeros((0, 2)), height_mm=images[2],
                          mm_per_px=spec.mm_per_px)]
    out = eaa_effect(tiny_env(), tiny_robot(), spec, states, ["FP", "AF", "LFE"], {"num_inference_steps": 2})
    assert out["eaa_n"] == 2.0
    assert set(out) == {"eaa_region_shift_mm_median", "eaa_heading_shift_deg_median", "eaa_change_diff_mm_median",
                        "eaa_change_mm_median", "eaa_n"}
    assert all(np.isfinite(v) for v in out.values())


def test_the_stage_reports_what_eaa_changes_on_the_test_samples(processed, tmp_path):
    from diffusivegrain.evaluation.dataset_eval import load_samples
    from diffusivegrain.evaluation.stage import eaa_line, eaa_on_samples
    from diffusivegrain.worldmodels import DiffusiveGRAIN, InputSpec
    from diffusivegrain.worldmodels.modelfile import save_world_model

    data = processed / "experiment.h5"
    torch.manual_seed(0)
    model = DiffusiveGRAIN(tiny_env(), tiny_robot(), InputSpec.from_h5(data), {"env": "md5:e", "robot": "md5:r"})
    file = save_world_model(tmp_path / "dg.pt", model)
    params = {"evaluate_dataset": {"data": str(data), "methods": {"diffusivegrain": str(file), "no_change": None}},
              "worldmodel": {"sampler": "ddim", "num_inference_steps": 2, "seed": 0, "batch_size": 8}}
    samples = load_samples(data, "test")
    out = eaa_on_samples(params, samples)
    assert out["eaa_n"] == sum(s.state.robot is not None for s in samples) > 0
    assert all(np.isfinite(v) for v in out.values())
    assert f"medians over {int(out['eaa_n'])}" in eaa_line(out)
    params["evaluate_dataset"]["methods"].pop("diffusivegrain")
    assert eaa_on_samples(params, samples) == {}
