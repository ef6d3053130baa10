"""Stage convert: raw/ -> processed/{manipulator,robot,experiment}.h5 (params section ``convert``)."""
from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

from diffusivegrain.capture import build_plan
from diffusivegrain.config import load_params
from diffusivegrain.datasets import ConvertConfig, convert_dataset
from diffusivegrain.datasets.convert import DATASETS
from diffusivegrain.datasets.figures import samples_figure
from diffusivegrain.raw import load_manifest
from diffusivegrain.reporting import paper_reference
from diffusivegrain.tracking import stage_run
from diffusivegrain.utils import require_inputs
from diffusivegrain.utils.atomic import json_text, staged_outputs
from diffusivegrain.utils.process import temp_files_removed_on_signal
from diffusivegrain.utils.repo import reports_dir
from diffusivegrain.vision.evaluate import goals_met
from diffusivegrain.utils.stage import run_stage, stage_parser


def main(argv: list[str] | None = None) -> int:
    ap = stage_parser(__doc__)
    ap.add_argument("--skip-bad", action="store_true", help="skip bad trials and report them instead of failing")
    ap.add_argument("--no-track", action="store_true", help="no MLflow run")
    args = ap.parse_args(argv)
    params = load_params(args.params)
    p = dict(params["convert"])
    if args.skip_bad:
        p["skip_bad"] = True
    cfg = ConvertConfig.from_params(p)
    raw = [Path(d) for d in p.get("raw_dirs") or [params["capture"]["raw_dir"]]]
    out = Path(p.get("out_dir", "processed"))
    report_path = reports_dir(params) / "convert_report.json"
    require_inputs("convert", {r / "manifest.json": "capture" for r in raw})
    for r in raw:
        load_manifest(r)  # a damaged manifest stops here, before the MLflow run
    plan = build_plan(params["capture"], params.get("policy")) if params["capture"].get("protocols") else {}
    report = {"size": params["size"], "datasets": {},
              "data": "SIMULATED: poses read from simulated depth images, compared against the simulator's ground "
                      "truth (settled frames only); the paper reports no pose-error figures",
              "paper_data": paper_reference()["data"]}

    def run(mlf, stage):
        for name in p.get("datasets", ["manipulator", "robot", "experiment"]):
            target = out / f"{name}.h5"
            built = stage(target)  # renamed onto target with the others once every dataset is built
            r = convert_dataset(raw, built, name, cfg, size=params["size"], progress=True)
            s = {**r.summary(), "path": str(target)}
            s["planned_trials"] = len(plan[name]) if name in plan else None  # more than n_trials: a subset
            s["goals_met"] = goals_met(s["pose_errors"], has_robot=DATASETS[name].kind == "robot",
                                       has_obstacles=DATASETS[name].has_obstacles)
            report["datasets"][name] = s
            run_figures = r.run_figures()
            print(f"convert {name}: {r.n_trials} trials, {r.n_frames} frames, {r.n_samples} samples "
                  f"{s['split_samples']}, {run_figures['frames_per_s']} frames/s, skipped {len(r.skipped)}")
            print(f"  pose errors vs sim ground truth: {json.dumps(s['pose_errors'])}")
            if mlf is not None:
                mlf.log_metrics({f"{name}.n_samples": r.n_samples, f"{name}.n_frames": r.n_frames,
                                 f"{name}.n_trials": r.n_trials, f"{name}.skipped": len(r.skipped),
                                 **{f"{name}.{k}": v for k, v in run_figures.items()},
                                 **{f"{name}.split.{k}": v for k, v in r.split_samples.items()},
                                 **{f"{name}.pose.{k}": float(v) for k, v in s["pose_errors"].items()
                                    if isinstance(v, (int, float))}})
                with tempfile.TemporaryDirectory() as tmp:
                    fig = samples_figure(built, Path(tmp) / f"{name}_samples.png")
                    mlf.log_artifact(str(fig), artifact_path="samples")
        stage(report_path).write_text(json_text(report))

    # the HDF5 files and the report land together or not at all
    with temp_files_removed_on_signal():
        if args.no_track:
            with staged_outputs() as stage:
                run(None, stage)
        else:
            with stage_run("convert", params["size"], {"convert": p}) as mlf:
                with staged_outputs() as stage:
                    run(mlf, stage)
                mlf.log_artifact(str(report_path))
    return 0


if __name__ == "__main__":
    sys.exit(run_stage("convert", main))
