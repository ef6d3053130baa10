"""Stage augment: processed/<size>/robot.h5 -> processed/<size>/robot_augmented.h5 (params section ``augment``)."""
from __future__ import annotations

import sys
from pathlib import Path

from diffusivegrain.config import load_params
from diffusivegrain.datasets.augment import AugmentConfig, augment_file
from diffusivegrain.datasets.figures import augmentation_figure
from diffusivegrain.datasets.h5io import open_h5
from diffusivegrain.tracking import stage_run
from diffusivegrain.utils import require_inputs
from diffusivegrain.utils.repo import reports_dir
from diffusivegrain.utils.process import temp_files_removed_on_signal
from diffusivegrain.utils.stage import run_stage, stage_parser


def main(argv: list[str] | None = None) -> int:
    ap = stage_parser(__doc__)
    ap.add_argument("--no-track", action="store_true")
    args = ap.parse_args(argv)
    params = load_params(args.params)
    p = dict(params["augment"])
    cfg = AugmentConfig.from_params(p)
    src, out = Path(p.get("source", "processed/robot.h5")), Path(p.get("out", "processed/robot_augmented.h5"))
    fig = reports_dir(params) / "fig_augmentation.png"
    require_inputs("augment", {src: "convert"})
    open_h5(src).close()  # a damaged source stops here, before the MLflow run

    def run(mlf):
        s = augment_file(src, out, cfg)
        augmentation_figure(src, out, fig)
        print(f"augment: {s['n_samples']} samples, {s['obstacles_mean']:.2f} obstacles per frame "
              f"({s['obstacles_min']}..{s['obstacles_max']}) -> {out}; figure {fig}")
        if mlf is not None:
            mlf.log_metrics({k: float(v) for k, v in s.items()})
            mlf.log_artifact(str(fig), artifact_path="samples")

    with temp_files_removed_on_signal():
        if args.no_track:
            run(None)
        else:
            with stage_run("augment", params["size"], {"augment": p}) as mlf:
                run(mlf)
    return 0


if __name__ == "__main__":
    sys.exit(run_stage("augment", main))
