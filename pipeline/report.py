"""Stage report: reports/<size>/README.md (every table and figure, beside the paper's) + summary.json."""
from __future__ import annotations

import sys
from pathlib import Path

from diffusivegrain.config import load_params
from diffusivegrain.reporting.page import data_source, status, write_report
from diffusivegrain.tracking import finish_pipeline_run, stage_run, stage_seconds
from diffusivegrain.utils.repo import git_sha, reports_dir
from diffusivegrain.utils.stage import run_stage, stage_parser


def main(argv: list[str] | None = None) -> int:
    ap = stage_parser(__doc__)
    ap.add_argument("--no-track", action="store_true", help="no MLflow run")
    args = ap.parse_args(argv)
    params = load_params(args.params)
    reports = reports_dir(params)
    raw = Path(params["capture"]["raw_dir"])
    data_source(raw)  # a damaged manifest stops here, before MLflow is read
    times = [] if args.no_track else stage_seconds()
    summary = write_report(params, reports, raw, git_sha(), times)
    missing = [f"{o.name} ({o.stage})" for o, ok in status(reports) if not ok]
    print(f"report: {reports / 'README.md'}; not produced: {', '.join(missing) or 'none'}")
    if not args.no_track:
        with stage_run("report", params["size"]) as mlf:
            mlf.log_metrics({k: v for k, v in summary.items() if v is not None})
            mlf.log_artifact(str(reports / "README.md"))
            mlf.log_artifact(str(reports / "summary.json"))
        finish_pipeline_run()
    return 0


if __name__ == "__main__":
    sys.exit(run_stage("report", main))
