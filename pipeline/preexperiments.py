"""Stage preexperiments: paper Fig. 3 (right) from the pre-experiment trials' depth images."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from diffusivegrain.analysis.preexperiments import (
    figure, missing_trials, robot_state_changes, spacing_displacements, spacing_table,
)
from diffusivegrain.config import load_params
from diffusivegrain.raw import load_manifest
from diffusivegrain.tracking import stage_run
from diffusivegrain.utils.atomic import write_json_atomic
from diffusivegrain.vision import TankGrid


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--params", default="params.yaml")
    args = ap.parse_args(argv)
    params = load_params(args.params)
    cfg = params["preexperiments"]
    raw = Path(params["capture"]["raw_dir"])
    manifest = load_manifest(raw)
    grid = TankGrid(int(cfg.get("analysis_px", 400)))
    simulated = manifest["rig"]["type"] == "sim"
    with stage_run("preexperiments", params["size"], {"preexperiments": cfg}) as mlf:
        ids = manifest["protocols"].get("pre_spacing")
        spacing = spacing_table(spacing_displacements(raw, grid, ids),
                                expected=params["capture"]["protocols"].get("pre_spacing"),
                                missing=missing_trials(raw, "pre_spacing", ids))
        robot = robot_state_changes(raw, grid, manifest["protocols"].get("pre_robot"))
        out = {"data": "simulated" if simulated else "real", "spacing": spacing, "robot": robot,
               "paper": {"fore_aft_ratio": {"0": 0.42, "2": 0.67}}}
        write_json_atomic(cfg["metrics"], out)
        figure(spacing, robot, Path(cfg["figure"]), simulated=simulated)
        for direction, rows in spacing["directions"].items():
            for gap, row in rows.items():
                if row["ratio"] is not None:
                    mlf.log_metric(f"ratio.{direction}.{gap}cm", row["ratio"])
        for action, row in robot.items():
            mlf.log_metrics({f"robot.{action}.fore_aft_mm": row["fore_aft_mm"],
                             f"robot.{action}.dphi_deg": row["dphi_deg"]})
        mlf.log_artifact(cfg["figure"])
        mlf.log_artifact(cfg["metrics"])
    for direction, rows in spacing["directions"].items():
        print(direction, " ".join(f"{g}cm:" + ("MISSING" if r["ratio"] is None else f"{r['ratio']:.2f}")
                                  for g, r in rows.items()))
    if spacing["missing_trials"]:
        print(f"preexperiments: {len(spacing['missing_trials'])} pre_spacing trial(s) listed in "
              f"{raw / 'manifest.json'} are missing: {', '.join(spacing['missing_trials'])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
