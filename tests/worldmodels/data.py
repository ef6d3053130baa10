"""Tiny converted data for the world-model and evaluation tests: simulated, captured once per session.

3 manipulator, 3 robot and 2 experiment trials (the experiment protocol's near_legs layout: obstacles near the front
legs) of 2 actions and 5 spacing trials (gaps 0 and 8 cm, fore-aft and lateral, one lone), converted at 32 px (2 x 2 ViT patches of 16 px), augmented robot data."""
from __future__ import annotations

from pathlib import Path

from diffusivegrain.capture import build_plan, run_capture
from diffusivegrain.datasets import ConvertConfig, convert_dataset
from diffusivegrain.sim import SimConfig, SimRig

PLAN = {
    "seed": 0, "slope_deg": 20.0,
    "protocols": {
        "manipulator": {"both_legs_per_orientation": 1, "single_leg_per_orientation": 0, "steps": 2},
        "robot": {"af_per_orientation": 1, "other_per_orientation": 0, "steps": 2},
        "experiment": {"trials": 2, "steps": 2, "layout": "near_legs"},
        "pre_spacing": {"repeats": 1, "lone_trials": 1, "gaps_cm": [0, 8], "radius_mm": 25.0, "leg_offset_mm": 50.0,
                        "directions": ["fore_aft", "lateral"]},
    },
}
RES = 32


def build(root: Path) -> Path:
    from diffusivegrain.datasets.augment import AugmentConfig, augment_file

    raw = root / "raw"
    with SimRig(SimConfig()) as rig:
        run_capture(rig, build_plan(PLAN), raw, "test", progress=False)
    cfg = ConvertConfig(resolution=RES, workers=1, splits={"manipulator": [1, 1, 1], "robot": [1, 1, 1],
                                                           "experiment": [0, 1, 1], "spacing": [0, 0, 1]})
    out = root / "processed"
    for d in ("manipulator", "robot", "experiment", "spacing"):
        convert_dataset(raw, out / f"{d}.h5", d, cfg)
    augment_file(out / "robot.h5", out / "robot_augmented.h5", AugmentConfig())
    return out
