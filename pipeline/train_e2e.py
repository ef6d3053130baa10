"""Stage train_e2e: E2E-Diffusion, f_e's conditional U-Net diffusion trained on manipulator and robot
trials together (the whole next image, robot included), then its world-model file."""
import sys
from pathlib import Path

from diffusivegrain.config import load_params
from diffusivegrain.training.stages import stage_main
from diffusivegrain.utils.stage import run_stage, stage_parser
from diffusivegrain.worldmodels.build import e2e_from_checkpoint


def main(argv: list[str] | None = None) -> int:
    args = stage_parser(__doc__).parse_args(argv)
    stage_main("env", args.params, stage="train_e2e")
    sec = load_params(args.params)["train_e2e"]
    out = e2e_from_checkpoint(Path(sec["out_dir"]) / "model.pt", sec["data"]).save(Path(sec["out_dir"]) / "e2e_diffusion.pt")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(run_stage("train_e2e", main))
