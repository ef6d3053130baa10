"""Stage preexperiments: paper Fig. 3 (right) from the pre-experiment trials' depth images."""
from __future__ import annotations

import sys
from pathlib import Path

from diffusivegrain.analysis.preexperiments import (
    figure, missing_trials, robot_state_changes, spacing_displacements, spacing_table, table_markdown,
)
from diffusivegrain.config import load_params
from diffusivegrain.raw import load_manifest
from diffusivegrain.reporting import paper_reference
from diffusivegrain.reporting.page import ratio_vs_gap_csv
from diffusivegrain.tracking import stage_run
from diffusivegrain.utils import require_inputs
from diffusivegrain.utils.atomic import json_text, staged_outputs
from diffusivegrain.utils.repo import reports_dir
from diffusivegrain.vision import TankGrid
from diffusivegrain.utils.stage import run_stage, stage_parser


def main(argv: list[str] | None = None) -> int:
    ap = stage_parser(__doc__)
    args = ap.parse_args(argv)
    params = load_params(args.params)
    cfg = params["preexperiments"]
    raw = Path(params["capture"]["raw_dir"])
    require_inputs("preexperiments", {raw / "manifest.json": "capture"})
    reports = reports_dir(params)
    fig_path, metrics_path = reports / "fig3_pre_experiments.png", reports / "pre_experiments.json"
    manifest = load_manifest(raw)
    grid = TankGrid(int(cfg.get("analysis_px", 400)))
    simulated = manifest["rig"]["type"] == "sim"
    ids = manifest["protocols"].get("pre_spacing")
    spacing = spacing_table(spacing_displacements(raw, grid, ids),
                            expected=params["capture"]["protocols"].get("pre_spacing"),
                            missing=missing_trials(raw, "pre_spacing", ids))
    robot = robot_state_changes(raw, grid, manifest["protocols"].get("pre_robot"))
    out = {"data": "simulated" if simulated else "real", "spacing": spacing, "robot": robot,
           "paper": {"fore_aft_ratio": {str(g): r for g, r in
                                        paper_reference()["fig3"]["fore_aft_ratio"]["by_gap_cm"].items()}}}
    with staged_outputs() as stage:  # the four land together or not at all
        stage(metrics_path).write_text(json_text(out))
        stage(reports / "fig3_ratio_vs_gap.csv").write_text(ratio_vs_gap_csv(spacing))
        stage(reports / "fig3_pre_experiments.md").write_text(table_markdown(spacing, robot, simulated=simulated))
        figure(spacing, robot, stage(fig_path), simulated=simulated)
    with stage_run("preexperiments", params["size"], {"preexperiments": cfg}) as mlf:
        for direction, rows in spacing["directions"].items():
            for gap, row in rows.items():
                if row["ratio"] is not None:
                    mlf.log_metric(f"ratio.{direction}.{gap}cm", row["ratio"])
        for action, row in robot.items():
            mlf.log_metrics({f"robot.{action}.fore_aft_mm": row["fore_aft_mm"],
                             f"robot.{action}.dphi_deg": row["dphi_deg"]})
        mlf.log_artifact(str(fig_path))
        mlf.log_artifact(str(metrics_path))
    for direction, rows in spacing["directions"].items():
        print(direction, " ".join(f"{g}cm:" + ("no trials" if r["ratio"] is None else f"{r['ratio']:.2f}")
                                  for g, r in rows.items()))
    if spacing["missing_trials"]:
        print(f"preexperiments: {len(spacing['missing_trials'])} pre_spacing trial(s) listed in "
              f"{raw / 'manifest.json'} are missing: {', '.join(spacing['missing_trials'])}")
    return 0


if __name__ == "__main__":
    sys.exit(run_stage("preexperiments", main))
