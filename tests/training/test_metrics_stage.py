import numpy as np
import pytest
import torch

from diffusivegrain.predictors.figures import ENV_COLUMNS, sample_figure
from diffusivegrain.training.metrics import env_metrics, mean_displacement_per_action, obstacle_errors, robot_metrics
from diffusivegrain.training.stages import figure_rows, run_stage

from predictors.common import tiny_env, tiny_robot
from predictors.synthetic import MM_PER_PX, SyntheticDataset, blob_poses


class Oracle(torch.nn.Module):
    """Returns each item's label change: 0 error by construction."""

    kind = "robot"

    def __init__(self, base, ds):
        super().__init__()
        self.base, self.lookup = base, {d["state"].numpy().tobytes() + d["action"].numpy().tobytes(): d["target"] for d in ds}

    def __getattr__(self, k):
        if k in ("base", "lookup", "_modules", "_parameters", "_buffers"):
            return super().__getattr__(k)
        return getattr(self.base, k)

    def predict_normalized(self, s, a, **_):
        t = torch.stack([self.lookup[si.numpy().tobytes() + ai.numpy().tobytes()] for si, ai in zip(s, a)])
        return self.base.normalizer.next_state_norm(s, t)


def test_obstacle_errors_read_lost_obstacles_where_they_were_and_count_spurious():
    ref = {"s": [(0.0, 0.0), (100.0, 0.0)], "label": [(0.0, 30.0), (100.0, 0.0)],
           "pred": [(0.0, 20.0), (400.0, 400.0)]}
    fn = lambda img, _mpp: {"obstacles": ref[img]}
    m = obstacle_errors(["pred"], ["label"], ["s"], fn, 1.0, gate_mm=50.0, moved_mm=5.0)
    # obstacle 0 predicted 10 mm off; obstacle 1 lost (read at its I_t place: 0 mm); one spurious
    assert m["obstacle_err_cm"] == pytest.approx((10 + 0) / 2 / 10)
    assert m["obstacle_err_moving_cm"] == pytest.approx(1.0) and m["obstacle_n_moving"] == 1
    assert m["obstacle_lost"] == 0.5 and m["obstacle_spurious"] == 1.0


def test_env_metrics_oracle_and_nochange(env_ds):
    m = env_metrics(Oracle(tiny_env(), env_ds), env_ds, blob_poses, MM_PER_PX, n_samples=8, batch_size=3)
    assert m["val_obstacle_err_cm"] == pytest.approx(0.0, abs=1e-6)
    # each sample moves one obstacle 3 px = 15 mm; no-change mean error is > 0
    assert m["val_obstacle_err_cm_nochange"] > 0.2


def test_robot_metrics_and_baselines(robot_ds):
    base = tiny_robot()
    means = mean_displacement_per_action(robot_ds, blob_poses, MM_PER_PX, base.normalizer)
    assert set(means) <= set(range(6)) and all(v.shape == (3,) for v in means.values())
    m = robot_metrics(Oracle(base, robot_ds), robot_ds, blob_poses, MM_PER_PX, means, n_samples=8)
    assert m["val_robot_pos_err_cm"] == pytest.approx(0.0, abs=1e-6)
    assert m["val_robot_pos_err_cm_nochange"] > 0.5
    assert m["val_robot_pos_err_cm_meandisp"] < m["val_robot_pos_err_cm_nochange"]
    assert "val_robot_heading_err_deg_meandisp" in m
    assert m["val_robot_n"] > 0 and m["val_robot_missed"] == 0.0


class _NoRobot(Oracle):
    """Every prediction is the flat sand: no robot in any predicted image."""

    def predict_normalized(self, s, a, **_):
        return torch.full_like(s, float(self.base.normalizer.state_to_norm(0.0)))


def test_robot_metrics_scores_model_and_baselines_on_the_same_items(robot_ds):
    base = tiny_robot()
    means = mean_displacement_per_action(robot_ds, blob_poses, MM_PER_PX, base.normalizer)
    m = robot_metrics(_NoRobot(base, robot_ds), robot_ds, blob_poses, MM_PER_PX, means, n_samples=8)
    # a model that never shows the robot gets no free baseline comparison: all means are over no items
    assert m["val_robot_missed"] == 1.0 and m["val_robot_n"] == 0.0
    assert np.isnan(m["val_robot_pos_err_cm"]) and np.isnan(m["val_robot_pos_err_cm_nochange"])


def test_figures(env_ds, tmp_path):
    p = tiny_env().eval()
    rows = figure_rows(p, env_ds, 2, {"seed": 0})
    assert set(rows[0]) == set(ENV_COLUMNS) and rows[0]["noise"].shape == (32, 32)
    fig = sample_figure(rows)
    fig.savefig(tmp_path / "f.png")
    assert (tmp_path / "f.png").stat().st_size > 1000


def test_run_stage_with_mlflow(tmp_path, monkeypatch, robot_ds):
    import diffusivegrain.tracking as tracking

    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")
    monkeypatch.setattr(tracking, "artifact_root", lambda: tmp_path / "artifacts")
    section = {
        "out_dir": str(tmp_path / "models" / "robot"),
        "unet": {"base_channels": 8, "channel_mults": [1, 2], "num_res_blocks": 1, "dropout": 0.0},
        "train": {"epochs": 2, "batch_size": 4, "lr": 1e-3, "weight_decay": 1e-4},
        "eval": {"n_samples": 8, "n_figures": 2},
    }
    val = SyntheticDataset(6, 32, "robot", seed=9)
    final = run_stage("robot", section, "smoke", robot_ds, val, robot_ds.norm, "md5:x", blob_poses, MM_PER_PX)
    assert {"train_loss", "val_loss", "val_robot_pos_err_cm", "val_robot_pos_err_cm_meandisp"} <= set(final)
    import mlflow

    runs = mlflow.search_runs(experiment_names=["diffusivegrain"], filter_string="tags.kind = 'stage'")
    assert len(runs) == 1 and runs["tags.dvc.stage"][0] == "train_robot"
    run_id = runs["run_id"][0]
    hist = mlflow.tracking.MlflowClient().get_metric_history(run_id, "val_loss")
    assert [m.step for m in hist] == [1, 2]
    arts = {a.path for a in mlflow.tracking.MlflowClient().list_artifacts(run_id, "model")}
    assert "model/model.pt" in arts and "model/config.json" in arts
    assert (tmp_path / "models" / "robot" / "samples.png").exists()


def test_run_stage_resumes_its_own_run_and_a_new_recipe_starts_fresh(tmp_path, robot_ds):
    section = {
        "out_dir": str(tmp_path / "m"),
        "unet": {"base_channels": 4, "channel_mults": [1, 2], "num_res_blocks": 1, "dropout": 0.0},
        "train": {"epochs": 2, "batch_size": 4, "lr": 1e-3},
        "eval": {"n_figures": 0},
    }
    run_stage("robot", section, "smoke", robot_ds, None, robot_ds.norm, "md5:x", track=False, stop_after_epochs=1)
    (first,) = (tmp_path / "m" / "checkpoints").iterdir()
    assert [p.name for p in first.iterdir()] == ["epoch_0001.pt"] and not (tmp_path / "m" / "model.pt").exists()
    final = run_stage("robot", section, "smoke", robot_ds, None, robot_ds.norm, "md5:x", track=False)
    assert final["epoch"] == 2 and (first / "epoch_0002.pt").exists()  # resumed in the same run
    assert (tmp_path / "m" / "model.pt").exists()
    other = {**section, "train": {**section["train"], "lr": 5e-4}}  # a new recipe: no stale-checkpoint error
    assert run_stage("robot", other, "smoke", robot_ds, None, robot_ds.norm, "md5:x", track=False)["epoch"] == 2
    (second,) = (tmp_path / "m" / "checkpoints").iterdir()
    assert second.name != first.name  # the finished run of the old recipe is cleared
