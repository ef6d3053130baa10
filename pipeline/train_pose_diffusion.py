"""Stage train_pose_diffusion: f_r and f_e retrained on poses (vector DDPMs), then the world-model file
`models/pose_diffusion/pose_diffusion.pt`."""
import sys

from diffusivegrain.config import load_params
from diffusivegrain.training.pose_stages import stage_main
from diffusivegrain.utils.stage import run_stage, stage_parser


def main(argv: list[str] | None = None) -> int:
    args = stage_parser(__doc__).parse_args(argv)
    stage_main("train_pose_diffusion", load_params(args.params))
    return 0


if __name__ == "__main__":
    sys.exit(run_stage("train_pose_diffusion", main))
