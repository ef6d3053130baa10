"""Stage train_e2e: E2E-Diffusion, f_e's conditional U-Net diffusion trained on manipulator and robot
trials together (the whole next image, robot included), then its world-model file."""
import sys
from pathlib import Path

from diffusivegrain.config import load_params
from diffusivegrain.training.stages import stage_main
from diffusivegrain.worldmodels.build import e2e_from_checkpoint

if __name__ == "__main__":
    path = sys.argv[1] if len(sys.argv) > 1 else "params.yaml"
    stage_main("env", path, stage="train_e2e")
    sec = load_params(path)["train_e2e"]
    out = e2e_from_checkpoint(Path(sec["out_dir"]) / "model.pt", sec["data"]).save(Path(sec["out_dir"]) / "e2e_diffusion.pt")
    print(f"wrote {out}")
