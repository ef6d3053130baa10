"""Stage train_robot: train f_r (U-Net) on augmented robot data.

Single process: `python pipeline/train_robot.py`; multi-GPU: `torchrun --nproc_per_node=N pipeline/train_robot.py`.
Resumes from the latest checkpoint in `train_robot.out_dir` after an interruption.
"""
import sys

from diffusivegrain.training.stages import stage_main
from diffusivegrain.utils.stage import run_stage, stage_parser


def main(argv: list[str] | None = None) -> int:
    args = stage_parser(__doc__).parse_args(argv)
    stage_main("robot", args.params)
    return 0


if __name__ == "__main__":
    sys.exit(run_stage("train_robot", main))
