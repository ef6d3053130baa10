"""Stage policy: Tables 1 and 2 in closed loop on the simulated rig (paired seeds), with filmstrips.

Rollouts are raw trials under `policy.rollouts_dir`; tables, figures and per-trial records under
`reports/<size>/`. One MLflow run per batch (task x method, or slope), per-trial metrics by index.
"""
from __future__ import annotations

import statistics
import sys

from diffusivegrain.config import load_params
from diffusivegrain.rig.factory import rig_from_params
from diffusivegrain.tasks.policy import load_methods, run_policy_stage
from diffusivegrain.tracking import stage_run
from diffusivegrain.worldmodels.build import world_model_options
from diffusivegrain.utils.stage import run_stage, stage_parser


def main(argv: list[str] | None = None) -> int:
    ap = stage_parser(__doc__)
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    params = load_params(args.params)
    models, digests, missing = load_methods(params["policy"], params["planning"], world_model_options(params))
    if "DiffusiveGRAIN" not in models:
        raise SystemExit(f"policy: no DiffusiveGRAIN world model: {', '.join(missing)}")
    for m in missing:
        print(f"policy: skipping {m}: world model file not found", file=sys.stderr)
    rig = rig_from_params({**params, "rig": {**params["rig"], "type": "sim"}})  # dvc repro never drives hardware

    def log_batch(batch, records):
        with stage_run("policy", params["size"], {"planning": params["planning"], "policy": params["policy"]},
                       tags={"batch": batch.name, "method": batch.method, "model": digests.get(batch.method, "")}) as mlf:
            for r in records:
                mlf.log_metrics({"success": float(r["success"]), "mae_cm": r["mae_cm"] or float("nan"),
                                 "steps": r["steps"], "final_cost": r["final_cost"],
                                 **({"gt_mae_cm": r["gt_mae_cm"]} if r.get("gt_mae_cm") is not None else {})},
                                step=r["index"])
            secs = [s for r in records for s in r["plan_seconds"]]
            mlf.log_metrics({"success_rate": sum(r["success"] for r in records) / len(records),
                             "trials": len(records),
                             **({"plan_seconds_median": statistics.median(secs)} if secs else {})})

    with rig:
        result = run_policy_stage(params, rig, models, digests, progress=not args.no_progress, log_batch=log_batch,
                                  missing=tuple(missing))
    for f in result["files"]:
        print(f"wrote {f}")
    return 0


if __name__ == "__main__":
    sys.exit(run_stage("policy", main))
