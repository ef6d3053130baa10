import numpy as np
import pytest
import torch

from diffusivegrain.predictors import (DiffusionConfig, Normalizer, NormalizerError, UNet, UNetConfig,
                                       paper_env_unet, paper_robot_unet)
from diffusivegrain.predictors.unet import count_parameters

from .common import tiny_env, tiny_robot
from .synthetic import NORM


def test_normalizer_roundtrip_and_attrs():
    n = Normalizer.from_dict(NORM)  # numpy arrays as in h5py File.attrs; extra keys ignored
    x = torch.linspace(-10, 40, 11)
    assert torch.allclose(n.state_to_norm(x)[[0, -1]], torch.tensor([-1.0, 1.0]))
    assert torch.allclose(n.state_from_norm(n.state_to_norm(x)), x, atol=1e-5)
    assert torch.allclose(n.delta_from_norm(n.delta_to_norm(x)), x, atol=1e-5)
    assert Normalizer.from_dict(n.to_dict()) == n
    s = n.state_to_norm(torch.tensor([0.0]))
    assert torch.allclose(n.state_from_norm(n.next_state_norm(s, n.delta_to_norm(torch.tensor([5.0])))), torch.tensor([5.0]))
    with pytest.raises(NormalizerError, match="delta_range_mm"):
        Normalizer.from_dict({"state_range_mm": [0, 1]})
    with pytest.raises(NormalizerError, match="state_range_mm"):
        Normalizer.from_dict({"state_range_mm": [1, 0], "delta_range_mm": [-1, 1]})


@pytest.mark.parametrize("hw", [(32, 32), (33, 30)])
def test_unet_shapes(hw):
    u = UNet(UNetConfig(5, 1, 8, [1, 2, 4], 2, 0.1, 16))
    assert u(torch.randn(2, 5, *hw), torch.tensor([0, 7])).shape == (2, 1, *hw)
    r = UNet(UNetConfig(4, 1, 8, [1, 2], 1, 0.1, None))
    assert r(torch.randn(3, 4, *hw)).shape == (3, 1, *hw)
    with pytest.raises(ValueError, match="time embedding"):
        u(torch.randn(1, 5, *hw))
    with pytest.raises(ValueError, match=r"\(B, 5, H, W\)"):
        u(torch.randn(1, 4, *hw), torch.tensor([1]))


def test_paper_configs_build():
    fe, fr = paper_env_unet(), paper_robot_unet()
    assert (fe.base_channels, fe.channel_mults, fe.num_res_blocks, fe.dropout, fe.time_emb_dim, fe.activation) == (
        64, [1, 2, 4, 8, 16], 2, 0.1, 32, "relu")
    assert (fr.base_channels, fr.channel_mults, fr.num_res_blocks, fr.time_emb_dim) == (64, [1, 2, 4, 8], 2, None)
    d = DiffusionConfig()
    assert (d.num_train_timesteps, d.beta_start, d.beta_end, d.sampler) == (150, 1e-4, 0.025, "ddpm")
    assert 17e6 < count_parameters(UNet(fr)) < 18e6


def test_predictor_shapes_and_mm_interface(env_ds):
    b = {k: torch.stack([env_ds[i][k] for i in range(3)]) for k in ("state", "action", "target")}
    for p in (tiny_env(), tiny_robot()):
        loss = p.compute_loss(b)
        assert loss.ndim == 0 and torch.isfinite(loss)
        mm = p.normalizer.state_from_norm(b["state"])
        nxt = p.predict(mm, b["action"], **({"seed": 0} if p.kind == "env" else {}))
        assert nxt.shape == (3, 1, 32, 32) and nxt.dtype == torch.float32
        assert float(nxt.min()) >= -10 - 1e-4 and float(nxt.max()) <= 40 + 1e-4
        with pytest.raises(ValueError, match="action must be"):
            p.predict(mm, b["action"][:, :1])


@pytest.mark.parametrize("sampler,steps", [("ddpm", 20), ("ddpm", 5), ("ddim", 5), ("dpm", 4)])
def test_sampler_determinism(env_ds, sampler, steps):
    p = tiny_env().eval()
    s = torch.stack([env_ds[i]["state"] for i in range(4)])
    a = torch.stack([env_ds[i]["action"] for i in range(4)])
    kw = dict(sampler=sampler, num_inference_steps=steps)
    x1 = p.predict_delta_normalized(s, a, seed=123, **kw)
    x2 = p.predict_delta_normalized(s, a, seed=123, **kw)
    x3 = p.predict_delta_normalized(s, a, seed=124, **kw)
    assert torch.equal(x1, x2) and not torch.allclose(x1, x3)
    # per-sample seeds: sample i does not depend on the rest of the batch
    full = p.predict_delta_normalized(s, a, seed=[10, 11, 12, 13], **kw)
    part = p.predict_delta_normalized(s[2:3], a[2:3], seed=[12], **kw)
    assert torch.allclose(full[2:3], part, atol=1e-5)
    # chunked batched path gives the same result as one batch
    ch = p.predict_normalized(s, a, batch_size=3, seed=[10, 11, 12, 13], **kw)
    assert torch.allclose(ch, p.normalizer.next_state_norm(s, full), atol=1e-5)


def test_sample_intermediates(env_ds):
    p = tiny_env(steps=30).eval()
    s, a = env_ds[0]["state"][None], env_ds[0]["action"][None]
    x, ex = p.sample_delta(s, a, "ddpm", 30, seed=0, return_intermediates=[20])
    assert set(ex) == {"noise", "t20"} and ex["noise"].shape == x.shape
    assert float(x.abs().max()) <= 1.0


def _fixed_eval_loss(p, batch) -> float:
    with torch.random.fork_rng(), torch.no_grad():
        torch.manual_seed(99)
        p.eval()
        tot = sum(float(p.compute_loss(batch)) for _ in range(4)) / 4
        p.train()
        return tot


@pytest.mark.parametrize("kind", ["robot", "env"])
def test_tiny_overfit(env_ds, robot_ds, kind):
    ds = env_ds if kind == "env" else robot_ds
    batch = {k: torch.stack([ds[i][k] for i in range(8)]) for k in ("state", "action", "target")}
    p = tiny_env(base=16) if kind == "env" else tiny_robot(base=16)
    opt = torch.optim.AdamW(p.parameters(), lr=3e-3, weight_decay=0.0)
    before = _fixed_eval_loss(p, batch)
    for _ in range(250 if kind == "env" else 150):
        opt.zero_grad()
        p.compute_loss(batch).backward()
        opt.step()
    after = _fixed_eval_loss(p, batch)
    assert after < before / 10, (before, after)


def test_companded_normalizer_is_invertible_and_boosts_small_changes():
    lin = Normalizer((-40.0, 120.0), (-120.0, 120.0))
    com = Normalizer((-40.0, 120.0), (-120.0, 120.0), delta_compand_mm=10.0)
    x = torch.tensor([-120.0, -20.0, -5.0, 0.0, 5.0, 20.0, 120.0])
    y = com.delta_to_norm(x)
    assert torch.allclose(y[[0, 3, 6]], torch.tensor([-1.0, 0.0, 1.0]), atol=1e-6)
    assert torch.allclose(com.delta_from_norm(y), x, atol=1e-4)
    assert (y[4] / lin.delta_to_norm(x[4])) > 3  # a 5 mm change gets > 3x the range
    assert np.allclose(com.delta_from_norm(com.delta_to_norm(np.array([7.0, -3.0]))), [7.0, -3.0])
    assert Normalizer.from_dict(com.to_dict()) == com and "delta_compand_mm" not in lin.to_dict()
    with pytest.raises(NormalizerError, match="delta_compand_mm"):
        Normalizer((-40.0, 120.0), (-120.0, 120.0), delta_compand_mm=-1.0)


def test_env_window_predicts_inside_the_window_around_the_action_and_no_change_outside():
    from diffusivegrain.predictors import EnvPredictor, EnvPredictorConfig
    from diffusivegrain.predictors.env_predictor import action_windows

    u = UNetConfig(5, 1, 4, [1, 2], 1, 0.0, 16)
    m = EnvPredictor(EnvPredictorConfig(u, DiffusionConfig(num_train_timesteps=4, num_inference_steps=4), window_px=16),
                     Normalizer.from_dict({**NORM, "delta_compand_mm": 10.0}))
    act = -torch.ones(3, 3, 32, 32)
    act[0, 0, 2:6, 26:31] = 1.0     # drawn near the top-right corner: the window stops at the walls
    act[1, 2, 14:18, 10:14] = 0.0   # inside: centred on the drawn pixels
    assert action_windows(act, 16) == [(0, 16), (8, 4), (8, 8)]   # nothing drawn: the image centre
    delta = m.predict_delta_normalized(torch.zeros(3, 1, 32, 32), act, seed=[0, 0, 0])
    assert delta.shape == (3, 1, 32, 32)
    zero = m.normalizer.delta_to_norm(torch.zeros(()))
    for i, (r, c) in enumerate([(0, 16), (8, 4), (8, 8)]):
        inside = torch.zeros(32, 32, dtype=torch.bool)
        inside[r:r + 16, c:c + 16] = True
        assert torch.all(delta[i, 0][~inside] == zero)
        assert torch.any(delta[i, 0][inside] != zero)
    batch = {"state": torch.zeros(3, 1, 32, 32), "action": act, "target": torch.zeros(3, 1, 32, 32)}
    assert torch.isfinite(m.compute_loss(batch))
    with pytest.raises(ValueError, match="window_px"):
        EnvPredictorConfig(u, window_px=4)


def test_env_change_weight_counts_the_changed_pixels_more_and_zero_is_the_plain_loss():
    from diffusivegrain.predictors import EnvPredictor, EnvPredictorConfig

    u = UNetConfig(5, 1, 4, [1, 2], 1, 0.0, 16)
    norm = Normalizer.from_dict({**NORM, "delta_compand_mm": 10.0})
    d = DiffusionConfig(num_train_timesteps=4, num_inference_steps=4, prediction_type="sample")
    plain, weighted = (EnvPredictor(EnvPredictorConfig(u, d, change_weight=w, change_mm=3.0), norm) for w in (0.0, 9.0))
    weighted.load_state_dict(plain.state_dict())
    target_mm = torch.zeros(2, 1, 32, 32)
    target_mm[:, :, 10:14, 10:14] = 20.0  # an obstacle's move: 16 changed pixels of 1,024
    batch = {"state": torch.zeros(2, 1, 32, 32), "action": -torch.ones(2, 3, 32, 32),
             "target": norm.delta_to_norm(target_mm)}
    x0 = batch["target"]
    with torch.no_grad():  # the same noise and timesteps for both (the global RNG)
        torch.manual_seed(0)
        base = plain.compute_loss(batch)
        torch.manual_seed(0)
        w_loss = weighted.compute_loss(batch)
    assert torch.isfinite(base) and torch.isfinite(w_loss) and not torch.isclose(base, w_loss)
    # the weighted mean by hand, from the same draws as compute_loss makes them
    torch.manual_seed(0)
    noise = torch.randn_like(x0)
    t = torch.randint(0, 4, (2,))
    with torch.no_grad():
        out = plain.diffusion.unet(torch.cat([plain.diffusion.train_scheduler.add_noise(x0, noise, t),
                                              batch["state"], batch["action"]], 1), t)
    err = (out - x0) ** 2
    w = 1.0 + 9.0 * (target_mm.abs() > 3.0).float()
    assert torch.isclose(w_loss, (w * err).sum() / w.sum(), rtol=1e-5)
    assert torch.isclose(base, err.mean(), rtol=1e-5)
    with pytest.raises(ValueError, match="change_weight"):
        EnvPredictorConfig(u, d, change_weight=-1.0)
