"""The model file: save / load round trip, mismatches named by field, stable bytes, cut-short files."""
import pytest
import torch

from diffusivegrain.predictors import (CheckpointConfigError, CheckpointError, load_checkpoint, load_predictor,
                                       save_checkpoint)
from diffusivegrain.predictors.device import detect_device

from .common import tiny_env, tiny_robot


def test_detect_device_cpu():
    assert detect_device().type in ("cpu", "cuda", "mps")
    assert detect_device("cpu") == torch.device("cpu")


@pytest.mark.parametrize("kind", ["env", "robot"])
def test_checkpoint_round_trip(tmp_path, env_ds, kind):
    p = tiny_env() if kind == "env" else tiny_robot()
    path = save_checkpoint(tmp_path / "m.pt", p, "md5:abc", epoch=4)
    assert not list(tmp_path.glob(".*tmp"))  # atomic: no temp file left
    q = load_predictor(path, expected_config=p.config_dict(), expected_kind=kind, map_location="cpu")
    ck = load_checkpoint(path)
    assert ck["dataset_hash"] == "md5:abc" and ck["epoch"] == 4 and ck["normalizer"] == p.normalizer.to_dict()
    assert q.normalizer == p.normalizer and not q.training
    for k, v in p.state_dict().items():
        assert torch.equal(v, q.state_dict()[k])
    mm = p.normalizer.state_from_norm(torch.stack([env_ds[i]["state"] for i in range(2)]))
    a = torch.stack([env_ds[i]["action"] for i in range(2)])
    kw = {"seed": 5} if kind == "env" else {}
    assert torch.allclose(p.predict(mm, a, **kw), q.predict(mm, a, **kw))
    if kind == "env":  # sampler is an inference setting and may be overridden
        f = load_predictor(path, map_location="cpu", inference={"sampler": "ddim", "num_inference_steps": 4})
        assert f.cfg.diffusion.sampler == "ddim"


def test_checkpoint_mismatch_errors(tmp_path):
    p = tiny_robot(base=8)
    path = save_checkpoint(tmp_path / "m.pt", p, "h", epoch=1)
    other = tiny_robot(base=16).config_dict()
    with pytest.raises(CheckpointConfigError, match=r"m\.pt: field 'config\.unet\.base_channels'") as e:
        load_predictor(path, expected_config=other)
    assert e.value.found == 8 and e.value.expected == 16
    with pytest.raises(CheckpointConfigError, match="'kind'"):
        load_predictor(path, expected_kind="env")
    # weights that do not fit the stored config (e.g. a hand-edited config)
    ck = load_checkpoint(path)
    ck["config"]["unet"]["base_channels"] = 16
    torch.save(ck, tmp_path / "bad.pt")
    with pytest.raises(CheckpointConfigError, match=r"bad\.pt: field 'model\..*\.shape'"):
        load_predictor(tmp_path / "bad.pt", map_location="cpu")
    (tmp_path / "trunc.pt").write_bytes(path.read_bytes()[:100])
    with pytest.raises(CheckpointError, match=r"trunc\.pt: field '<file>': truncated \(100 bytes"):
        load_checkpoint(tmp_path / "trunc.pt")
    del ck["normalizer"]
    torch.save(ck, tmp_path / "nonorm.pt")
    with pytest.raises(CheckpointError, match="'normalizer': missing"):
        load_checkpoint(tmp_path / "nonorm.pt")


def test_the_same_checkpoint_gives_the_same_bytes(tmp_path):
    """A saved file depends on its content alone (the temp file's random name stays out of the
    archive), so two clones that train the same model write identical, identically hashed files."""
    from diffusivegrain.predictors.model_file import write_torch_dict

    obj = {"model": {"w": torch.arange(6.0).reshape(2, 3)}, "epoch": 3}
    a = write_torch_dict(tmp_path / "a" / "model.pt", obj)
    b = write_torch_dict(tmp_path / "b" / "model.pt", obj)
    assert a.read_bytes() == b.read_bytes()
    assert torch.equal(torch.load(a, weights_only=True)["model"]["w"], obj["model"]["w"])


@pytest.mark.parametrize("cut, says", [(0.5, "truncated ("), (0.02, "truncated ("), (0.0, "empty (0 bytes)")])
def test_a_cut_short_model_file_reads_truncated(tmp_path, cut, says):
    """An interrupted copy: "truncated", with the file and the field, never an OSError errno."""
    from diffusivegrain.predictors.model_file import CheckpointError, read_torch_dict, write_torch_dict

    path = write_torch_dict(tmp_path / "model.pt", {"w": torch.zeros(4096)})
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * cut)])
    with pytest.raises(CheckpointError) as e:
        read_torch_dict(path, ("w",))
    assert str(e.value).startswith(f"{path}: field '<file>': {says}") and "Errno" not in str(e.value)
