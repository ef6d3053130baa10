"""Stage fig10: GRAIN and f_e prediction error against the gap between two obstacles (paper Fig. 10)."""
import json
import sys

from diffusivegrain.config import load_params
from diffusivegrain.evaluation.fig10 import errors_by_gap, fig10_figure, predict_fe, predict_grain, spacing_samples
from diffusivegrain.tracking import stage_run
from diffusivegrain.utils.atomic import json_text, staged_outputs
from diffusivegrain.utils.repo import reports_dir
from diffusivegrain.utils.stage import run_stage, stage_parser
from diffusivegrain.worldmodels import load_world_model
from diffusivegrain.worldmodels.build import world_model_options


def main(argv: list[str] | None = None) -> int:
    args = stage_parser(__doc__).parse_args(argv)
    params = load_params(args.params)
    sec = params["fig10"]
    samples = spacing_samples(sec["data"], params["capture"]["raw_dir"])
    fe = load_world_model(sec["diffusivegrain"], **world_model_options(params, "diffusivegrain"))
    grain = load_world_model(sec["grain"], **world_model_options(params, "grain"))
    res = {"GRAIN": errors_by_gap(samples, predict_grain(grain, samples)),
           "DiffusiveGRAIN": errors_by_gap(samples, predict_fe(fe, samples))}
    out = reports_dir(params)
    metrics = {m: {d: {f"{g:g}cm": v for g, v in by.items()} for d, by in r.items()} for m, r in res.items()}
    with staged_outputs() as stage:  # the figure and its numbers land together or not at all
        fig10_figure(res, stage(out / "fig10_error_vs_gap.png"))
        stage(out / "fig10_metrics.json").write_text(json_text(metrics))
    with stage_run("fig10", params["size"], params={"fig10": sec}) as mlf:
        for m, r in res.items():
            mlf.log_metrics({f"{m}.{d}.gap{g:g}cm": v for d, by in r.items() for g, v in by.items()})
        mlf.log_artifact(str(out / "fig10_error_vs_gap.png"))
    print(json.dumps(metrics, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(run_stage("fig10", main))
