"""Tiny simulated raw data for the datasets and vision tests (captured once per session)."""
from __future__ import annotations

from pathlib import Path

from diffusivegrain.capture import build_plan, run_capture
from diffusivegrain.config import load_params
from diffusivegrain.sim import SimConfig, SimRig

PLAN = {
    "seed": 0, "slope_deg": 20.0,
    "protocols": {
        "manipulator": {"both_legs_per_orientation": 1, "single_leg_per_orientation": 0, "steps": 2},
        "robot": {"af_per_orientation": 1, "other_per_orientation": 0, "steps": 2},
        "experiment": {"trials": 1, "steps": 2},
    },
}


def capture_tiny(root: Path) -> Path:
    """3 manipulator + 3 robot trials (0/15/30 deg) and 1 experiment trial (a manipulation task's
    layout), 2 actions each."""
    plan = build_plan(PLAN, load_params(Path(__file__).resolve().parents[2] / "params.yaml")["policy"])
    with SimRig(SimConfig()) as rig:
        run_capture(rig, plan, root, "test", progress=False)
    return root
