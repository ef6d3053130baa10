"""The typed params loader: every size loads, bad values name their key path, sizes live apart."""
from __future__ import annotations

import copy
import hashlib
from pathlib import Path

import pytest
import yaml

from diffusivegrain.config import ParamsError, load_params

ROOT = Path(__file__).resolve().parents[1]
FILES = ("params.yaml", "params_stages.yaml", "params_sizes.yaml")


def _write(tmp_path: Path, stages: dict, size: str = "default", sizes: dict | None = None) -> Path:
    (tmp_path / "params.yaml").write_text(f"size: {size}\n")
    (tmp_path / "params_stages.yaml").write_text(yaml.safe_dump(stages))
    if sizes is None:  # sizes that override nothing: the stage sections are what is checked
        sizes = {"sizes": {"paper": {}, "default": {}, "smoke": {}}}
    (tmp_path / "params_sizes.yaml").write_text(yaml.safe_dump(sizes))
    return tmp_path / "params.yaml"


@pytest.fixture
def stages():
    return yaml.safe_load((ROOT / "params_stages.yaml").read_text())


@pytest.mark.parametrize("size", ["paper", "default", "smoke"])
def test_every_size_loads(size):
    p = load_params(ROOT / "params.yaml", size=size)
    assert p["size"] == size and {"sim", "capture", "convert", "train_env"} <= set(p)


def test_the_selector_file_holds_the_size_alone():
    raw = yaml.safe_load((ROOT / "params.yaml").read_text())
    assert raw == {"size": raw["size"]}


def test_sizes_override_the_stage_sections():
    assert load_params(ROOT / "params.yaml", size="smoke")["convert"]["resolution"] == 32
    assert load_params(ROOT / "params.yaml", size="paper")["convert"]["resolution"] == 400


def _paths(node, prefix=""):
    """(key path, value) of every string in the params."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, f"{prefix}.{k}" if prefix else k)
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, f"{prefix}[{i}]")
    elif isinstance(node, str):
        yield prefix, node


@pytest.mark.parametrize("size", ["paper", "default", "smoke"])
def test_every_data_path_lies_in_the_sizes_folder(size):
    p = load_params(ROOT / "params.yaml", size=size)
    written = dict(_paths(yaml.safe_load((ROOT / "params_stages.yaml").read_text())))
    loaded = dict(_paths(p))
    sized = {k for k, v in written.items() if "${size}" in v}
    assert {"capture.raw_dir", "convert.out_dir", "train_env.out_dir", "evaluate_dataset.methods.grain",
            "policy.rollouts_dir", "deploy.out_dir", "train_e2e.data[1]"} <= sized
    for key in sized:
        assert loaded[key] == written[key].replace("${size}", size) and f"/{size}" in loaded[key], key
    assert not any("${" in v for v in loaded.values())
    roots = ("raw/", "processed/", "models/", "rollouts/", "deploy_runs/", "reports/")
    assert all(k in sized for k, v in written.items() if v.startswith(roots)), "a data path without ${size}"


def _set(d: dict, path: str, value):
    keys = path.split(".")
    for k in keys[:-1]:
        d = d[k]
    d[keys[-1]] = value


@pytest.mark.parametrize("key, value, message", [
    ("capture.protocols.pre_spacing.gaps_cm", [0, -2, 4], "capture.protocols.pre_spacing.gaps_cm[1]: must be greater than or equal to 0, got -2"),
    ("capture.slope_deg", 30.0, "capture.slope_deg: 30.0 must not exceed sim.sand.max_slope_deg (24.0)"),
    ("capture.slope_deg", 40.0, "capture.slope_deg: must be less than or equal to 35"),
    ("convert.resolution", 0, "convert.resolution: must be greater than or equal to 8, got 0"),
    ("convert.resolution", -32, "convert.resolution: must be greater than or equal to 8, got -32"),
    ("convert.resolution", "32", "convert.resolution: must be a valid integer, got '32'"),
    ("convert.pairs", "every", "convert.pairs: must be 'action' or 'consecutive', got 'every'"),
    ("convert.splits.robot", [0.8, -0.1, 0.3], "convert.splits.robot[1]: must be greater than or equal to 0"),
    ("convert.splits.robot", [0, 0, 0], "convert.splits.robot: the fractions must not all be 0"),
    ("convert.state_range_mm", [120.0, -40.0], "convert.state_range_mm: must be [low, high] with low < high"),
    ("convert.bogus", 1, "convert.bogus: unknown key"),
    # LZF gives different bytes for the same data in different processes: not a choice
    ("convert.compression", "lzf", "convert.compression: must match"),
    ("augment.compression", "lzf", "augment.compression: must match"),
    ("sim.sand.angle_max_stability_deg", float("nan"), "sim.sand.angle_max_stability_deg: must be a finite number"),
    ("sim.sand.angle_of_repose_deg", 31.0, "sim.sand.angle_of_repose_deg: must not exceed sand.angle_max_stability_deg"),
    ("sim.frames_per_action", 0, "sim.frames_per_action: must be greater than or equal to 1"),
    ("sim.leg.colour", "red", "sim.leg.colour: unknown key"),
    ("capture.workers", 0, "capture.workers"),
    ("capture.protocols.pre_spacing.directions", ["diagonal"], "capture.protocols.pre_spacing.directions[0]: must be"),
    ("augment.n_min", 4, "augment.n_min: must not exceed n_max (3)"),
    ("train_env.train.lr_schedule", "step", "train_env.train.lr_schedule: must be 'constant' or 'cosine'"),
    ("train_robot.unet.channel_mults", [1, 0], "train_robot.unet.channel_mults[1]: must be greater than or equal to 1"),
    ("policy.geometry.start_x_mm", [370.0, 230.0], "policy.geometry.start_x_mm: the first value must not exceed"),
    ("policy.geometry.manipulation.above_line_mm", [0.0, 150.0],
     "policy.geometry.manipulation.above_line_mm: the lowest centre, 0.0 + the smallest radius 20.0 mm above the "
     "line, must exceed line_tolerance_mm (20.0)"),
    ("policy.geometry.manipulation.above_line_mm", [25.0, 70.0],
     "policy.geometry.manipulation.above_line_mm: the band [25.0, 70.0] is narrower than the largest obstacle (50.0 mm"),
    ("policy.geometry.loco_manipulation.target_ahead_mm", [0.0, 70.0],
     "policy.geometry.loco_manipulation: target_ahead_mm [0.0, 70.0] and target_side_mm [0.0, 30.0] put the nearest "
     "target 0.0 mm from the start"),
    ("policy.target_half_mm.loco_manipulation", 45.0,
     "target_half_mm.loco_manipulation 45.0): the robot may start inside its target square"),
    ("policy.references", ["oracle"], "policy.references[0]: must be 'simulator' or 'random'"),
])
def test_bad_values_name_the_key_path(tmp_path, stages, key, value, message):
    if key.startswith("augment"):
        stages["augment"]["n_max"] = 3
    _set(stages, key, value)
    with pytest.raises(ParamsError) as e:
        load_params(_write(tmp_path, stages))
    assert message in str(e.value), str(e.value)


def test_real_rig_captures_with_one_worker(tmp_path, stages):
    stages["rig"]["type"] = "real"
    stages["capture"]["workers"] = 2
    with pytest.raises(ParamsError, match="capture.workers: 2 needs rig.type sim"):
        load_params(_write(tmp_path, stages))
    stages["capture"]["slope_deg"] = 30.0  # the sand's limit is the simulator's; a real rig may tilt further
    stages["capture"]["workers"] = 1
    assert load_params(_write(tmp_path, stages))["capture"]["slope_deg"] == 30.0


def test_a_protocols_own_slope_is_checked_under_its_key(tmp_path, stages):
    stages["capture"]["protocols"]["robot"]["slope_deg"] = 29.5
    with pytest.raises(ParamsError, match=r"capture\.protocols\.robot\.slope_deg: 29\.5 must not exceed"):
        load_params(_write(tmp_path, stages))


def test_a_size_override_is_checked_after_the_merge(tmp_path, stages):
    sizes = yaml.safe_load((ROOT / "params_sizes.yaml").read_text())
    sizes["sizes"]["smoke"]["convert"]["resolution"] = -32
    with pytest.raises(ParamsError, match=r"size smoke\): convert\.resolution: must be greater"):
        load_params(_write(tmp_path, stages, "smoke", sizes))
    assert load_params(tmp_path / "params.yaml", size="default")["convert"]["resolution"] == 96


def test_a_bad_size_lists_the_valid_sizes(tmp_path, stages):
    with pytest.raises(ParamsError) as e:
        load_params(_write(tmp_path, stages, "bogus"))
    assert "size 'bogus' is not one of ['default', 'paper', 'smoke']" in str(e.value)
    assert "dvc exp run -S size=default" in str(e.value)


def test_a_key_in_two_files_is_refused(tmp_path, stages):
    p = _write(tmp_path, stages)
    (tmp_path / "params.yaml").write_text("size: default\nconvert: {resolution: 32}\n")
    with pytest.raises(ParamsError, match="'convert' is also set in"):
        load_params(p)


def test_a_single_file_still_works(tmp_path):
    p = tmp_path / "mine.yaml"
    p.write_text(yaml.safe_dump({"size": "a", "sizes": {"a": {"convert": {"resolution": 16}}},
                                 "convert": {"resolution": 32}}))
    assert load_params(p)["convert"]["resolution"] == 16


def test_a_bad_resolution_stops_convert_before_anything_is_written(tmp_path, stages, monkeypatch):
    """pipeline/convert.py exits non-zero at load and leaves no file (no .tmp, no mlflow.db)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("pconvert", ROOT / "pipeline" / "convert.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    stages["convert"].update(resolution=0, out_dir=str(tmp_path / "processed"))
    p = _write(tmp_path, stages)
    monkeypatch.chdir(tmp_path)
    before = sorted(x.relative_to(tmp_path) for x in tmp_path.rglob("*"))
    with pytest.raises(ParamsError, match="convert.resolution"):
        mod.main(["--params", str(p)])
    assert sorted(x.relative_to(tmp_path) for x in tmp_path.rglob("*")) == before


@pytest.mark.parametrize("path, value, message", [
    (("manipulator", "gantry", "baud"), "fast", "rig.real.manipulator.gantry.baud: expected an integer, got 'fast'"),
    (("robot", "legs", "LF", "servo_id"), "x", "rig.real.robot.legs.LF.servo_id: expected an integer, got 'x'"),
    (("bogus",), 1, "rig.real: unknown key(s) ['bogus']"),
])
def test_the_real_rig_section_is_checked_at_load(tmp_path, stages, path, value, message):
    """rig.real is typed by the drivers' own configs, checked with the rest at load, not at connect."""
    d = stages["rig"]["real"]
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value
    with pytest.raises(ParamsError) as e:
        load_params(_write(tmp_path, stages))
    assert message in str(e.value)


def test_a_bad_value_that_the_size_override_replaces_is_still_named(tmp_path, stages):
    """The sections are checked as written, before the size overrides: an invalid list that
    sizes.smoke replaces is reported, with its key path, although smoke never uses it."""
    stages["capture"]["protocols"]["pre_spacing"]["gaps_cm"] = [0, -2, "four"]
    smoke = {"capture": {"protocols": {"pre_spacing": {"gaps_cm": [0, 2]}}}}
    path = _write(tmp_path, stages, size="smoke", sizes={"sizes": {"paper": {}, "default": {}, "smoke": smoke}})
    with pytest.raises(ParamsError) as e:
        load_params(path)
    msg = str(e.value)
    assert "before the size overrides" in msg and "capture.protocols.pre_spacing.gaps_cm[1]" in msg, msg

