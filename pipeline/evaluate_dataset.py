"""Stage evaluate_dataset: Table 3 (every world model plus no change on the experiment set)."""
import sys

from diffusivegrain.config import load_params
from diffusivegrain.evaluation.stage import main

if __name__ == "__main__":
    main(load_params(sys.argv[1] if len(sys.argv) > 1 else "params.yaml"))
