"""Stage deploy: `python -m diffusivegrain.deploy --rig sim` (dvc repro never drives hardware)."""
import sys

from diffusivegrain.deploy import main

if __name__ == "__main__":
    sys.exit(main(["--rig", "sim", *sys.argv[1:]]))
