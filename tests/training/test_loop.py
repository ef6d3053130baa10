"""The fit loop: resume from epoch checkpoints, pruning, DDP, augmentation, schedule and EMA."""
import pytest
import torch

from diffusivegrain.predictors import CheckpointConfigError, load_checkpoint, load_predictor
from diffusivegrain.training.checkpoints import latest_checkpoint
from diffusivegrain.training.loop import TrainConfig, fit

from predictors.common import tiny_env, tiny_robot


def _cfg(**kw) -> TrainConfig:
    base = dict(epochs=3, batch_size=4, lr=1e-3, weight_decay=0.0, seed=3, keep_last=5)
    return TrainConfig(**{**base, **kw})


class _Log:
    def __init__(self):
        self.metrics, self.tags = [], {}

    def log_metrics(self, d, step):
        self.metrics.append((step, d))

    def set_tag(self, k, v):
        self.tags[k] = v


@pytest.mark.parametrize("kind", ["robot", "env"])
def test_resume_after_interruption(tmp_path, robot_ds, env_ds, kind):
    ds = robot_ds if kind == "robot" else env_ds
    make = tiny_robot if kind == "robot" else tiny_env
    torch.manual_seed(0)
    ref = make()
    h_ref = fit(ref, ds, ds, tmp_path / "ref", "h", _cfg())
    torch.manual_seed(0)
    a = make()
    fit(a, ds, ds, tmp_path / "run", "h", _cfg(), stop_after_epochs=1)  # "interrupted" after epoch 1
    assert latest_checkpoint(tmp_path / "run").name == "epoch_0001.pt"
    assert not (tmp_path / "run" / "model.pt").exists()
    torch.manual_seed(1)
    b = make()  # fresh process: different init, must be overwritten by the checkpoint
    log = _Log()
    h = fit(b, ds, ds, tmp_path / "run", "h", _cfg(), logger=log)
    assert [r["epoch"] for r in h] == [1, 2, 3] and "resumed_from" in log.tags
    assert [s for s, _ in log.metrics] == [1, 2, 3]
    for k, v in ref.state_dict().items():
        assert torch.allclose(v, b.state_dict()[k], atol=1e-6), k
    assert h[-1]["train_loss"] == pytest.approx(h_ref[-1]["train_loss"], rel=1e-5)
    assert (tmp_path / "run" / "model.pt").exists()
    final = load_predictor(tmp_path / "run" / "model.pt", map_location="cpu")
    assert load_checkpoint(tmp_path / "run" / "model.pt")["epoch"] == 3 and final.kind == kind


def test_resume_refuses_other_config_or_data(tmp_path, robot_ds):
    fit(tiny_robot(), robot_ds, None, tmp_path, "h", _cfg(epochs=2), stop_after_epochs=1)
    with pytest.raises(CheckpointConfigError, match="config.unet.base_channels"):
        fit(tiny_robot(base=16), robot_ds, None, tmp_path, "h", _cfg(epochs=2))
    with pytest.raises(CheckpointConfigError, match="dataset_hash"):
        fit(tiny_robot(), robot_ds, None, tmp_path, "other", _cfg(epochs=2))


def test_keep_last_and_loss_falls(tmp_path, robot_ds):
    h = fit(tiny_robot(base=16), robot_ds, robot_ds, tmp_path, "h", _cfg(epochs=6, keep_last=2, lr=3e-3, batch_size=2))
    assert [p.name for p in sorted(tmp_path.glob("epoch_*.pt"))] == ["epoch_0005.pt", "epoch_0006.pt"]
    assert h[-1]["val_loss"] < h[0]["val_loss"]
    assert not any(k.endswith("_per_s") for k in h[0])  # timings are logged, never stored


def test_torchrun_ddp_two_cpu_processes(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    worker = Path(__file__).with_name("ddp_worker.py")
    r = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--nproc_per_node=2", "--master_port=29517",
                        str(worker), str(tmp_path)], capture_output=True, text=True, timeout=120,
                       env={**__import__("os").environ, "OMP_NUM_THREADS": "1"})
    assert r.returncode == 0, r.stderr[-2000:]
    a, b = torch.load(tmp_path / "rank0.pt"), torch.load(tmp_path / "rank1.pt")
    assert all(torch.equal(a[k], b[k]) for k in a)  # DDP keeps replicas in sync
    assert (tmp_path / "model.pt").exists() and load_checkpoint(tmp_path / "model.pt")["epoch"] == 2


def test_hflip_mirrors_state_action_target_together():
    from diffusivegrain.training.loop import _hflip

    torch.manual_seed(0)
    x = torch.arange(2 * 5 * 4 * 6, dtype=torch.float32).reshape(2 * 5, 1, 4, 6)
    b = {"state": x, "action": x.repeat(1, 3, 1, 1) + 1, "target": -x, "action_id": torch.arange(10)}
    out = _hflip(b)
    flipped = [not torch.equal(out["state"][i], x[i]) for i in range(10)]
    assert any(flipped) and not all(flipped)
    for i, f in enumerate(flipped):
        ref = (lambda v: v.flip(-1)) if f else (lambda v: v)
        assert torch.equal(out["action"][i], ref(b["action"][i])) and torch.equal(out["target"][i], ref(b["target"][i]))
    assert torch.equal(out["action_id"], b["action_id"])


def test_fit_with_hflip_resumes_bit_identically(tmp_path, robot_ds):
    torch.manual_seed(0)
    ref = tiny_robot()
    fit(ref, robot_ds, None, tmp_path / "ref", "h", _cfg(epochs=2, hflip=True, num_threads=1))
    torch.manual_seed(0)
    a = tiny_robot()
    fit(a, robot_ds, None, tmp_path / "run", "h", _cfg(epochs=2, hflip=True, num_threads=1), stop_after_epochs=1)
    b = tiny_robot()
    fit(b, robot_ds, None, tmp_path / "run", "h", _cfg(epochs=2, hflip=True, num_threads=1))
    for k, v in ref.state_dict().items():
        assert torch.allclose(v, b.state_dict()[k], atol=1e-6), k


def test_lr_factor_warmup_then_cosine_to_floor():
    from diffusivegrain.training.loop import TrainConfig, lr_factor

    cfg = TrainConfig(lr_schedule="cosine", warmup_steps=4, lr_min_ratio=0.1)
    f = [lr_factor(cfg, k, 20) for k in range(20)]
    assert f[:4] == [0.25, 0.5, 0.75, 1.0] and f[4] == pytest.approx(1.0)
    assert all(a >= b for a, b in zip(f[4:], f[5:])) and f[-1] == pytest.approx(0.1, abs=0.02)
    assert lr_factor(TrainConfig(), 10, 20) == 1.0
    with pytest.raises(ValueError, match="lr_schedule"):
        TrainConfig(lr_schedule="step")


def test_ema_and_cosine_resume_bit_identically_and_model_is_the_average(tmp_path, robot_ds):
    kw = dict(epochs=3, lr=3e-3, lr_schedule="cosine", warmup_steps=2, ema_decay=0.9, num_threads=1)
    torch.manual_seed(0)
    ref = tiny_robot()
    h_ref = fit(ref, robot_ds, robot_ds, tmp_path / "ref", "h", _cfg(**kw))
    assert h_ref[-1]["lr"] < h_ref[0]["lr"]
    torch.manual_seed(0)
    a = tiny_robot()
    fit(a, robot_ds, robot_ds, tmp_path / "run", "h", _cfg(**kw), stop_after_epochs=1)
    raw = load_checkpoint(tmp_path / "run" / "epoch_0001.pt")
    assert set(raw["ema"]) == set(raw["model"])
    assert any(not torch.equal(raw["ema"][k], raw["model"][k]) for k in raw["model"])  # the average lags
    b = tiny_robot()
    fit(b, robot_ds, robot_ds, tmp_path / "run", "h", _cfg(**kw))
    final = load_checkpoint(tmp_path / "run" / "model.pt")["model"]
    last = load_checkpoint(tmp_path / "run" / "epoch_0003.pt")
    for k, v in ref.state_dict().items():
        assert torch.allclose(v, b.state_dict()[k], atol=1e-6), k
        assert torch.equal(final[k], last["ema"][k])  # model.pt holds the averaged weights


def test_resume_refuses_another_normaliser(tmp_path, robot_ds):
    from diffusivegrain.predictors import Normalizer

    fit(tiny_robot(), robot_ds, None, tmp_path, "h", _cfg(epochs=2), stop_after_epochs=1)
    p = tiny_robot()
    n = p.normalizer
    object.__setattr__(p, "normalizer", Normalizer(n.state_range_mm, n.delta_range_mm, delta_compand_mm=5.0))
    with pytest.raises(CheckpointConfigError, match="normalizer"):
        fit(p, robot_ds, None, tmp_path, "h", _cfg(epochs=2))
