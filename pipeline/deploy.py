"""Stage deploy: `python -m diffusivegrain.deploy --rig sim` (dvc repro never drives hardware)."""
import sys

from diffusivegrain.deploy import main
from diffusivegrain.utils.stage import run_stage

if __name__ == "__main__":
    sys.exit(run_stage("deploy", main, ["--rig", "sim", *sys.argv[1:]]))
