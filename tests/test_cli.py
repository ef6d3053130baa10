"""The diffusivegrain console script: every subcommand reaches its backend; errors are one clear line."""
import json
import shutil
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest
import torch

from diffusivegrain import cli
from diffusivegrain.config import PARAM_FILES, load_params
from diffusivegrain.predictors import Normalizer, RobotPredictor, RobotPredictorConfig, UNetConfig, save_checkpoint
from diffusivegrain.utils.repo import repo_root

ROOT = Path(__file__).resolve().parents[1]


def test_console_script_is_declared_and_lists_commands():
    assert 'diffusivegrain = "diffusivegrain.cli:main"' in (ROOT / "pyproject.toml").read_text()
    p = subprocess.run([sys.executable, "-m", "diffusivegrain.cli", "--help"], capture_output=True, text=True)
    assert p.returncode == 0
    for command in ("check", "capture", "predict", "deploy", "report"):
        assert f"  {command} " in p.stdout


def test_unknown_command_lists_the_valid_ones(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["bogus"])
    assert e.value.code == 2
    assert "(choose from 'check', 'capture', 'predict', 'deploy', 'report')" in capsys.readouterr().err


def test_check_runs_the_rig_health_table_against_emulators(capsys):
    assert cli.main(["check", "--emulate"]) == 0
    out = capsys.readouterr().out
    assert "gantry" in out and "[VER:1.1h" in out and "all devices OK" in out


def test_deploy_dispatches_to_its_module(monkeypatch):
    seen = []
    monkeypatch.setitem(sys.modules, "diffusivegrain.deploy",
                        types.SimpleNamespace(main=lambda argv: seen.append(argv) or 0))
    assert cli.main(["deploy", "--task", "manipulation"]) == 0
    assert seen == [["--task", "manipulation"]]


def test_deploy_without_its_module_fails_clearly(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "diffusivegrain.deploy", None)  # not importable
    assert cli.main(["deploy"]) == 2
    assert capsys.readouterr().err.strip() == ("diffusivegrain deploy: error: module diffusivegrain.deploy is "
                                               "not installed in this checkout (its stage is not built yet)")


def test_report_runs_the_report_stage(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for name in PARAM_FILES:
        shutil.copy(ROOT / name, tmp_path / name)
    assert cli.main(["report", "--no-track"]) == 0
    size = next(p.name for p in (tmp_path / "reports").iterdir())
    text = (tmp_path / "reports" / size / "README.md").read_text()
    assert f"unknown (raw/{size}/manifest.json not produced)" in text  # nothing captured: shown, not crashed
    assert json.loads((tmp_path / "reports" / size / "summary.json").read_text())["fr_pos_cm"] is None


@pytest.mark.parametrize("stage, missing, producer", [
    ("preexperiments", "raw/${size}/manifest.json", "capture"),
    ("convert", "raw/${size}/manifest.json", "capture"),
    ("augment", "processed/${size}/robot.h5", "convert"),
])
def test_a_stage_without_its_input_fails_in_one_line(tmp_path, monkeypatch, capsys, stage, missing, producer):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("DIFFUSIVEGRAIN_ROOT", str(tmp_path))  # where an MLflow store would be created
    repo_root.cache_clear()
    for name in PARAM_FILES:
        shutil.copy(ROOT / name, tmp_path / name)
    try:
        assert cli._run_script(stage, []) == 1
    finally:
        repo_root.cache_clear()
    missing = missing.replace("${size}", load_params(tmp_path / "params.yaml")["size"])
    assert capsys.readouterr().err.strip() == f"{stage}: error: {missing} not found (run `dvc repro {producer}` first)"
    assert not (tmp_path / "mlflow.db").exists()


@pytest.fixture
def robot_model(tmp_path):
    torch.manual_seed(0)
    norm = Normalizer((-40.0, 120.0), (-120.0, 120.0))
    predictor = RobotPredictor(RobotPredictorConfig(UNetConfig(4, 1, 4, [1, 2], 1, 0.0, None)), norm)
    return save_checkpoint(tmp_path / "model.pt", predictor, "dataset-md5", 1)


def test_predict_writes_next_height_poses_and_figure(tmp_path, robot_model, capsys):
    height = np.zeros((32, 32), np.float32)
    np.save(tmp_path / "state.npy", height)
    out = tmp_path / "out" / "pred"
    assert cli.main(["predict", "--model", str(robot_model), "--height", str(tmp_path / "state.npy"),
                     "--action", "AF", "--pose", "300,300,1.5708", "--out", str(out)]) == 0
    nxt = np.load(out.with_suffix(".npy"))
    assert nxt.shape == (32, 32) and nxt.dtype == np.float32 and np.isfinite(nxt).all()
    poses = json.loads(out.with_suffix(".json").read_text())
    assert poses["mm_per_px"] == 600.0 / 32 and set(poses) == {"model", "mm_per_px", "robot", "obstacles"}
    assert out.with_suffix(".png").read_bytes()[:4] == b"\x89PNG"
    assert "predict: " in capsys.readouterr().out


def test_predict_refuses_bad_input_naming_it(tmp_path, robot_model, capsys):
    np.save(tmp_path / "state.npy", np.zeros((32, 32), np.float32))
    assert cli.main(["predict", "--model", str(robot_model), "--height", str(tmp_path / "state.npy"),
                     "--action", "JUMP", "--pose", "1,2,3"]) == 2
    assert "--action must be one of LFE, RFE, LP, RP, FP, AF, both, left, right, got 'JUMP'" in capsys.readouterr().err
    np.save(tmp_path / "cube.npy", np.zeros((2, 32, 32), np.float32))
    assert cli.main(["predict", "--model", str(robot_model), "--height", str(tmp_path / "cube.npy"),
                     "--action", "AF", "--pose", "1,2,3"]) == 2
    assert f"{tmp_path / 'cube.npy'}: expected an (H, W) height map, got (2, 32, 32)" in capsys.readouterr().err
    assert cli.main(["predict", "--model", str(robot_model), "--height", str(tmp_path / "state.npy"),
                     "--action", "AF"]) == 2
    assert "no robot seen in the height map; give --pose" in capsys.readouterr().err


def test_predict_from_a_processed_sample_shows_the_recorded_next_frame(tmp_path, robot_model):
    import h5py

    rng = np.random.default_rng(0)
    with h5py.File(tmp_path / "experiment.h5", "w") as f:
        f["frames/height"] = rng.integers(0, 50, (3, 32, 32)).astype(np.int16)
        f["samples/state_frame"] = np.array([0, 1])
        f["samples/next_frame"] = np.array([1, 2])
        f["samples/action"] = rng.integers(0, 255, (2, 3, 32, 32), dtype=np.uint8)
    out = tmp_path / "pred"
    assert cli.main(["predict", "--model", str(robot_model), "--h5", str(tmp_path / "experiment.h5"),
                     "--sample", "1", "--out", str(out)]) == 0
    assert np.load(out.with_suffix(".npy")).shape == (32, 32)
    assert cli.main(["predict", "--model", str(robot_model), "--h5", str(tmp_path / "experiment.h5"),
                     "--sample", "2", "--out", str(out)]) == 2


@pytest.fixture
def robot_model_32px(tmp_path):
    """A predictor file that carries its input spec (32 px), as training writes it."""
    from diffusivegrain.datasets.action_image import ActionImageSpec
    from diffusivegrain.geometry import ACTION_IDS

    torch.manual_seed(0)
    norm = Normalizer((-40.0, 120.0), (-120.0, 120.0))
    predictor = RobotPredictor(RobotPredictorConfig(UNetConfig(4, 1, 4, [1, 2], 1, 0.0, None)), norm)
    spec = {"resolution": [32, 32], "mm_per_px": 600.0 / 32, "tank_mm": [600.0, 600.0],
            "action_image": ActionImageSpec().to_dict(), "action_ids": dict(ACTION_IDS)}
    return save_checkpoint(tmp_path / "model32.pt", predictor, "dataset-md5", 1, input_spec=spec)


@pytest.mark.parametrize("height, message", [
    (np.zeros((96, 96), np.float32), "height map is 96x96 px, the model was trained on 32x32 px"),
    (np.full((32, 32), np.nan, np.float32), "1024 of 1024 heights are NaN or infinite"),
    (np.where(np.arange(32 * 32).reshape(32, 32) % 7 == 0, 0.11, 0.0).astype(np.float32), "metres? expected mm"),
    (np.full((32, 32), 5e4, np.float32), "far outside the model's range -40..120 mm"),
])
def test_predict_checks_the_height_map_before_it_runs(tmp_path, robot_model_32px, capsys, height, message):
    """Wrong size, NaN, another unit: named as such, even without --pose (never "no robot seen")."""
    np.save(tmp_path / "state.npy", height)
    assert cli.main(["predict", "--model", str(robot_model_32px), "--height", str(tmp_path / "state.npy"),
                     "--action", "AF", "--out", str(tmp_path / "pred")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"diffusivegrain predict: error: {tmp_path / 'state.npy'}: ") and message in err, err
    assert len(err.splitlines()) == 1 and not (tmp_path / "pred.npy").exists()


def test_predict_refuses_a_malformed_pose(tmp_path, robot_model_32px, capsys):
    np.save(tmp_path / "state.npy", np.zeros((32, 32), np.float32))
    assert cli.main(["predict", "--model", str(robot_model_32px), "--height", str(tmp_path / "state.npy"),
                     "--action", "AF", "--pose", "300,nan"]) == 2
    assert "--pose '300,nan': expected x_mm,y_mm,phi_rad" in capsys.readouterr().err


def test_a_truncated_model_file_reads_truncated_in_one_line(tmp_path, robot_model, capsys):
    robot_model.write_bytes(robot_model.read_bytes()[:2000])
    np.save(tmp_path / "state.npy", np.zeros((32, 32), np.float32))
    assert cli.main(["predict", "--model", str(robot_model), "--height", str(tmp_path / "state.npy"),
                     "--action", "AF", "--pose", "1,2,3"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"diffusivegrain predict: error: {robot_model}: ") and "truncated (2000 bytes" in err
    assert "Errno" not in err and len(err.splitlines()) == 1


def test_deploy_on_a_real_rig_with_nothing_attached_is_one_line(tmp_path, monkeypatch, capsys):
    """A device error from the rig reaches the user as one line naming the device, not a traceback."""
    from diffusivegrain.rig.errors import DevicePortError

    def no_camera(argv):
        raise DevicePortError("RealSense camera", "serial 123", "no device connected")

    monkeypatch.setitem(sys.modules, "diffusivegrain.deploy", types.SimpleNamespace(main=no_camera))
    assert cli.main(["deploy", "--rig", "real"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("diffusivegrain deploy: error: RealSense camera on serial 123: no device connected (")
    assert "rig.check" in err and len(err.splitlines()) == 1


def test_the_readme_stage_section_names_the_shared_flags():
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Pipeline (`dvc.yaml`)"):text.index("### Where each figure and table is")]
    for flag in ("--params", "--debug", "DIFFUSIVEGRAIN_DEBUG", "--skip-bad"):
        assert flag in section, flag
