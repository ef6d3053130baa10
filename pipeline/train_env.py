"""Stage train_env: train f_e (conditional DDPM U-Net) on manipulator data.

Single process: `python pipeline/train_env.py`; multi-GPU: `torchrun --nproc_per_node=N pipeline/train_env.py`.
Resumes from the latest checkpoint in `train_env.out_dir` after an interruption.
"""
import sys

from diffusivegrain.training.stages import stage_main

if __name__ == "__main__":
    stage_main("env", sys.argv[1] if len(sys.argv) > 1 else "params.yaml")
