"""Stage train_grain: GRAIN's ViT robot head (robot data) and obstacle head (manipulator data), then
its world-model file `models/grain/grain.pt`."""
import sys

from diffusivegrain.config import load_params
from diffusivegrain.training.pose_stages import stage_main

if __name__ == "__main__":
    stage_main("train_grain", load_params(sys.argv[1] if len(sys.argv) > 1 else "params.yaml"))
