"""Every method: output shapes and the save -> load -> predict round trip, on tiny simulated data."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from diffusivegrain.evaluation import load_samples
from diffusivegrain.training.pose_stages import stage_main
from diffusivegrain.worldmodels import E2EDiffusion, InputSpec, get, load_world_model, names, read_world_model_file

from .conftest import stage_params, tiny_env


def _check(model, samples, n_obstacles):
    out = model.step([s.state for s in samples], [s.action for s in samples])
    assert len(out) == len(samples)
    for o, n in zip(out, n_obstacles):
        assert o.obstacles.shape == (n, 2) and np.isfinite(o.obstacles).all()
        assert o.robot is not None and o.robot.shape == (3,)
        if model.uses_images and o.height_mm is not None:
            assert o.height_mm.shape == model.input_spec.resolution
    return out


@pytest.mark.parametrize("stage,method", [("train_grain", "grain"), ("train_pose_diffusion", "pose_diffusion")])
def test_pose_output_methods_train_save_load_predict(processed, tmp_path, monkeypatch, stage, method):
    p = stage_params(processed, tmp_path, stage)
    p[stage]["robot"] = {**p[stage]["robot"], "train": {"epochs": p[stage]["train"]["epochs"] + 1}}  # per network
    monkeypatch.chdir(tmp_path)  # reports/<size>/ is relative to the working directory
    metrics = stage_main(stage, p, track=False)
    assert metrics["robot"]["epoch"] == metrics["obstacles"]["epoch"] + 1 == p[stage]["train"]["epochs"] + 1
    assert (tmp_path / "reports" / "smoke" / f"{stage}_metrics.json").is_file()
    assert set(metrics) == {"robot", "obstacles"} and all("val_err_cm" in m for m in metrics.values())
    for m in metrics.values():  # the moved subset: the observations whose no-change error exceeds 5 mm
        assert 0 <= m["val_n_moving"] <= m["val_n"]
        if m["val_n_moving"]:
            assert m["val_err_moving_cm_nochange"] > 0.5 and m["val_err_moving_cm_nochange"] >= m["val_err_cm_nochange"]
        else:
            assert np.isnan(m["val_err_moving_cm"])
    path = Path(p[stage]["out_dir"]) / f"{method}.pt"
    d = read_world_model_file(path)
    assert d["method"] == method and set(d["parts"]) == {"robot", "obstacles"}
    assert d["parts"]["obstacles"]["dataset_hash"] != d["parts"]["robot"]["dataset_hash"]  # manipulator vs robot data
    samples = load_samples(processed / "experiment.h5", None)
    a = load_world_model(path, input_spec=InputSpec.from_h5(processed / "experiment.h5"))
    b = load_world_model(path)
    out_a = _check(a, samples, [len(s.state.obstacles) for s in samples])
    out_b = b.step([s.state for s in samples], [s.action for s in samples])
    for x, y in zip(out_a, out_b):
        assert np.allclose(x.obstacles, y.obstacles, atol=1e-5) and np.allclose(x.robot, y.robot, atol=1e-5)


def test_e2e_diffusion_save_load_predict(processed, tmp_path):
    spec = InputSpec.from_h5(processed / "experiment.h5")
    m = E2EDiffusion(tiny_env(), spec, "md5:x", sampler="ddim", num_inference_steps=2)
    samples = load_samples(processed / "experiment.h5", None)
    out = _check(m, samples, [len(s.state.obstacles) for s in samples])
    back = load_world_model(m.save(tmp_path / "e2e.pt"), sampler="ddim", num_inference_steps=2)
    again = back.step([s.state for s in samples], [s.action for s in samples])
    assert all(np.allclose(x.height_mm, y.height_mm, atol=1e-4) for x, y in zip(out, again))


def test_every_method_is_registered():
    assert names() == sorted(["diffusivegrain", "diffusivegrain_no_eaa", "e2e_diffusion", "grain", "no_change",
                              "pose_diffusion", "simulator"])
    assert not get("pose_diffusion").uses_images and get("grain").uses_images


@pytest.mark.parametrize("stage", ["train_grain", "train_pose_diffusion"])
def test_pose_output_methods_refuse_mirrored_training(processed, tmp_path, stage):
    from diffusivegrain.training.pose_stages import train_part

    p = stage_params(processed, tmp_path, stage)
    section = {**p[stage], "train": {**p[stage]["train"], "hflip": True}}
    with pytest.raises(ValueError, match=f"{stage}.train.hflip"):
        train_part(stage, section, "obstacles", p["size"], track=False)
