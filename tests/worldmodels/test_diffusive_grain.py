"""DiffusiveGRAIN's step: EAA, image combination, batching, and its model file."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from diffusivegrain.worldmodels import (DiffusiveGRAINNoEAA, InputSpecError, SystemState, load_world_model, observe,
                                        read_world_model_file)
from diffusivegrain.worldmodels.diffusive_grain import combine_images, eaa_pose

from .conftest import make_spec
from .scene import render

X0 = (300.0, 250.0, math.pi / 2)
X2 = (300.0, 290.0, math.pi / 2 + 0.2)
ROCKS = [(200.0, 420.0), (420.0, 380.0)]


def _state(spec, robot=X0, rocks=ROCKS) -> SystemState:
    return observe(render(spec.grid, robot, rocks), spec.mm_per_px)


def test_eaa_pose_is_the_midpoint_with_a_circular_mean():
    x1 = eaa_pose(np.array([0.0, 0.0, math.pi - 0.1]), np.array([10.0, 20.0, -math.pi + 0.1]))
    assert np.allclose(x1[:2], [5.0, 10.0])
    assert abs(abs(x1[2]) - math.pi) < 1e-9  # across the +-pi seam, not 0
    assert np.allclose(eaa_pose(np.array(X0), None), X0)


def test_eaa_moves_the_action_strip_to_x1(dg, spec, monkeypatch):
    """f_r (returning the robot drawn at x_2) -> f_e sees A_t' drawn at x_1; without EAA at x_0."""
    state = _state(spec)
    moved = torch.from_numpy(render(spec.grid, X2, ROCKS))[None, None]
    monkeypatch.setattr(dg.robot, "predict", lambda s, a, **kw: moved.expand(len(s), -1, -1, -1).clone())
    seen = {}

    def env_predict(s, a, **kw):
        seen["action"] = a.clone()
        return s.clone()

    monkeypatch.setattr(dg.env, "predict", env_predict)
    out = dg.step([state], ["FP"])[0]
    x2 = observe(moved[0, 0].numpy(), spec.mm_per_px).robot
    x1 = eaa_pose(state.robot, np.asarray(x2))
    assert np.allclose(out.extras["action_pose"], x1)
    assert x1[1] - state.robot[1] > 15.0  # half of the 40 mm the robot moved

    def strip_centre(a):
        w = (a[0].numpy() + 1).sum(0)  # action image in [-1, 1], black = -1
        ys, xs = np.nonzero(w > 0.1)
        return spec.grid.to_mm(np.average(xs, weights=w[ys, xs]), np.average(ys, weights=w[ys, xs]))

    cy = strip_centre(seen["action"])[1]
    no_eaa = DiffusiveGRAINNoEAA(dg.env, dg.robot, spec)
    no_eaa.step([state], ["FP"])
    cy0 = strip_centre(seen["action"])[1]
    assert abs((cy - cy0) - (x1[1] - state.robot[1])) < spec.mm_per_px


def test_image_combination_leaves_no_robot_at_p_t_minus_p_next(spec):
    env_img = render(spec.grid, X0, ROCKS)  # f_e keeps the robot where it was
    robot_img = render(spec.grid, X2, [])
    p_t = observe(env_img, spec.mm_per_px).extras["robot_mask"]
    p_next = observe(robot_img, spec.mm_per_px).extras["robot_mask"]
    hole = p_t & ~p_next
    assert hole.sum() > 20
    out = combine_images(env_img, robot_img, p_t, p_next)
    assert out[hole].max() < 5.0  # sand, not 70-110 mm of robot
    assert np.array_equal(out[p_next], robot_img[p_next])
    seen = observe(out, spec.mm_per_px)
    assert not (seen.extras["robot_mask"] & hole).any()
    assert np.hypot(*(np.asarray(seen.robot[:2]) - X2[:2])) < spec.mm_per_px
    assert len(seen.obstacles) == 2


def test_step_is_batched_and_deterministic(dg, spec):
    a, b = _state(spec), _state(spec, (250.0, 300.0, 1.2), ROCKS[:1])
    one = dg.step([b], ["AF"])[0]
    many = dg.step([a, b, a], ["LFE", "AF", "RP"])
    assert len(many) == 3
    assert np.allclose(one.height_mm, many[1].height_mm, atol=1e-2)  # float noise of batched convs
    for s, src in zip(many, (a, b, a)):
        assert s.height_mm.shape == spec.resolution and s.obstacles.shape == src.obstacles.shape
        assert s.robot is not None and s.robot.shape == (3,)


def test_save_load_predict_round_trip(dg, spec, tmp_path):
    s = _state(spec)
    before = dg.step([s], ["LP"])[0]
    path = dg.save(tmp_path / "dg.pt")
    d = read_world_model_file(path)
    assert d["method"] == "diffusivegrain" and d["input_spec"]["resolution"] == [64, 64]
    assert d["parts"]["env"]["dataset_hash"] == "md5:e" and "normalizer" in d["parts"]["robot"]
    back = load_world_model(path, sampler="ddim", num_inference_steps=3, seed=0)
    after = back.step([s], ["LP"])[0]
    assert np.allclose(before.height_mm, after.height_mm, atol=1e-5)
    assert load_world_model(path, method="diffusivegrain_no_eaa").name == "diffusivegrain_no_eaa"


def test_model_file_from_another_input_spec_is_refused(dg, spec, tmp_path):
    path = dg.save(tmp_path / "dg.pt")
    with pytest.raises(InputSpecError, match="resolution"):
        load_world_model(path, input_spec=make_spec(96))
    other = make_spec(96)
    state = observe(render(other.grid, X0, ROCKS), other.mm_per_px)
    with pytest.raises(InputSpecError, match=r"states\[0\].*\(96, 96\)"):
        dg.step([state], ["AF"])


def test_unknown_action_is_refused(dg, spec):
    with pytest.raises(ValueError, match="'both' is not a robot action"):
        dg.step([_state(spec)], ["both"])
