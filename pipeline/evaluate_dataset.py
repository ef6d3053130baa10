"""Stage evaluate_dataset: Table 3 (every world model plus no change on the experiment set)."""
import sys

from diffusivegrain.config import load_params
from diffusivegrain.evaluation.stage import main as evaluate
from diffusivegrain.utils.stage import run_stage, stage_parser


def main(argv: list[str] | None = None) -> int:
    args = stage_parser(__doc__).parse_args(argv)
    evaluate(load_params(args.params))
    return 0


if __name__ == "__main__":
    sys.exit(run_stage("evaluate_dataset", main))
