"""pipeline/train_*.py through stage_main, with a stand-in for the datasets module."""
import json
import sys
import types
from pathlib import Path

import h5py
import numpy as np
import yaml

from diffusivegrain.predictors import load_predictor
from diffusivegrain.training.stages import stage_main

from predictors.synthetic import NORM, SyntheticDataset

REPO = Path(__file__).resolve().parents[2]


def test_entry_points_are_thin():
    for k in ("env", "robot"):
        src = (REPO / "pipeline" / f"train_{k}.py").read_text()
        assert f'stage_main("{k}"' in src and len(src.splitlines()) < 20


def test_stage_main_smoke(tmp_path, monkeypatch):
    h5 = tmp_path / "robot.h5"
    spec = {"resolution": [32, 32], "mm_per_px": 600.0 / 32, "tank_mm": [600.0, 600.0],
            "action_image": {"effective_length_mm": 60.0, "width_mm": 10.0, "ahead_mm": 5.0},
            "action_ids": {"AF": 5, "FP": 4}}
    with h5py.File(h5, "w") as f:
        for k, v in NORM.items():
            f.attrs[k] = v
        for k, v in spec.items():  # the input spec, as convert writes it
            f.attrs[k] = json.dumps(v) if isinstance(v, dict) else v
    import diffusivegrain.datasets.h5io  # noqa: F401  the stage reads the input spec through it; the stand-in hides it
    mod = types.ModuleType("diffusivegrain.datasets")
    given = []

    def dataset(path, split="train", normalizer=None):
        given.append(normalizer)
        return SyntheticDataset(6 if split == "train" else 4, 32, "robot", seed=0 if split == "train" else 1)

    mod.DepthActionDataset = dataset
    monkeypatch.setitem(sys.modules, "diffusivegrain.datasets", mod)
    params = {
        "size": "smoke",
        "train_robot": {"data": str(h5), "out_dir": str(tmp_path / "models"),
                        "unet": {"base_channels": 8, "channel_mults": [1, 2], "num_res_blocks": 1},
                        "normalizer": {"delta_compand_mm": 5.0},
                        "train": {"epochs": 1, "batch_size": 2, "lr": 1e-3}, "eval": {"n_figures": 0}},
        "sizes": {"paper": {}, "default": {}, "smoke": {}},
    }
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params))
    monkeypatch.chdir(tmp_path)  # the stage writes reports/<size>/ relative to the working directory
    final = stage_main("robot", str(tmp_path / "params.yaml"), track=False)
    assert final["epoch"] == 1 and np.isfinite(final["train_loss"])
    assert json.loads((tmp_path / "reports" / "smoke" / "train_robot_metrics.json").read_text())["epoch"] == 1
    p = load_predictor(tmp_path / "models" / "model.pt", map_location="cpu")
    from diffusivegrain.predictors.model_file import load_checkpoint
    assert load_checkpoint(tmp_path / "models" / "model.pt")["input_spec"] == spec  # predict checks data against it
    assert p.normalizer.state_range_mm == tuple(NORM["state_range_mm"])
    # the params' normaliser reaches the datasets and travels with the model
    assert p.normalizer.delta_compand_mm == 5.0 and [n.delta_compand_mm for n in given] == [5.0, 5.0]
