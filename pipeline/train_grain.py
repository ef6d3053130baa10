"""Stage train_grain: GRAIN's ViT robot head (robot data) and obstacle head (manipulator data), then
its world-model file `models/grain/grain.pt`."""
import sys

from diffusivegrain.config import load_params
from diffusivegrain.training.pose_stages import stage_main
from diffusivegrain.utils.stage import run_stage, stage_parser


def main(argv: list[str] | None = None) -> int:
    args = stage_parser(__doc__).parse_args(argv)
    stage_main("train_grain", load_params(args.params))
    return 0


if __name__ == "__main__":
    sys.exit(run_stage("train_grain", main))
