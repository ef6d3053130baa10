"""Stage pack_worldmodels: trained f_e + f_r -> the self-describing DiffusiveGRAIN model file.

`models/<size>/worldmodels/diffusivegrain.pt` is all a planner, evaluation or deploy script needs
(`diffusivegrain.worldmodels.load_world_model(path)`); it also loads as `diffusivegrain_no_eaa`.
"""
import sys
from pathlib import Path

from diffusivegrain.config import load_params
from diffusivegrain.tracking import stage_run
from diffusivegrain.utils.stage import run_stage, stage_parser
from diffusivegrain.worldmodels.build import diffusivegrain_from_checkpoints


def main(argv: list[str] | None = None) -> int:
    args = stage_parser(__doc__).parse_args(argv)
    params = load_params(args.params)
    sec = params["pack_worldmodels"]
    env, robot = params["train_env"], params["train_robot"]
    model = diffusivegrain_from_checkpoints(Path(env["out_dir"]) / "model.pt", env["data"],
                                            Path(robot["out_dir"]) / "model.pt", robot["data"])
    out = model.save(Path(sec["out_dir"]) / "diffusivegrain.pt")
    with stage_run("pack_worldmodels", params["size"], params={"pack_worldmodels": sec},
                   tags={"method": model.name}) as mlf:
        mlf.log_dict(model.input_spec.to_dict(), "model/input_spec.json")
        mlf.log_artifact(str(out), "model")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(run_stage("pack_worldmodels", main))
