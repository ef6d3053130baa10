"""Stage train_robot: train f_r (U-Net) on augmented robot data.

Single process: `python pipeline/train_robot.py`; multi-GPU: `torchrun --nproc_per_node=N pipeline/train_robot.py`.
Resumes from the latest checkpoint in `train_robot.out_dir` after an interruption.
"""
import sys

from diffusivegrain.training.stages import stage_main

if __name__ == "__main__":
    stage_main("robot", sys.argv[1] if len(sys.argv) > 1 else "params.yaml")
