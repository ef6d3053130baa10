"""Stage train_env: train f_e (conditional DDPM U-Net) on manipulator data.

Single process: `python pipeline/train_env.py`; multi-GPU: `torchrun --nproc_per_node=N pipeline/train_env.py`.
Resumes from the latest checkpoint in `train_env.out_dir` after an interruption.
"""
import sys

from diffusivegrain.training.stages import stage_main
from diffusivegrain.utils.stage import run_stage, stage_parser


def main(argv: list[str] | None = None) -> int:
    args = stage_parser(__doc__).parse_args(argv)
    stage_main("env", args.params)
    return 0


if __name__ == "__main__":
    sys.exit(run_stage("train_env", main))
