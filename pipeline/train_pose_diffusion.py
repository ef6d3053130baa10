"""Stage train_pose_diffusion: f_r and f_e retrained on poses (vector DDPMs), then the world-model file
`models/pose_diffusion/pose_diffusion.pt`."""
import sys

from diffusivegrain.config import load_params
from diffusivegrain.training.pose_stages import stage_main

if __name__ == "__main__":
    stage_main("train_pose_diffusion", load_params(sys.argv[1] if len(sys.argv) > 1 else "params.yaml"))
