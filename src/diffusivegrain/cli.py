"""diffusivegrain: the commands a user reaches for, run from the repository root.

    diffusivegrain check [--emulate]            rig health table (python -m diffusivegrain.rig.check)
    diffusivegrain capture [--protocol P]       the capture stage (pipeline/capture.py)
    diffusivegrain predict --model M ...        one height map + action -> next height map, poses, figure
    diffusivegrain deploy ...                   one task in closed loop on the rig (diffusivegrain.deploy)
    diffusivegrain report                       reports/<size>/README.md + summary.json (pipeline/report.py)

Stages keep one implementation: ``capture`` and ``report`` run the pipeline scripts, ``check`` and
``deploy`` their modules, each with the remaining arguments.
"""
from __future__ import annotations

import argparse
import importlib
import json
import math
import runpy
import sys
from pathlib import Path
from typing import Sequence

from .utils.errors import ProjectError
from .utils.stage import run_stage, stage_parser

PIPELINE = Path(__file__).resolve().parents[2] / "pipeline"  # the checkout this package is installed from


def _run_script(name: str, args: Sequence[str]) -> int:
    script = PIPELINE / f"{name}.py"
    if not script.is_file():
        print(f"diffusivegrain {name}: error: {script} not found (install the package from a checkout: pip install -e .)",
              file=sys.stderr)
        return 2
    argv = sys.argv
    sys.argv = [str(script), *args]
    try:
        runpy.run_path(str(script), run_name="__main__")
    except SystemExit as e:
        if e.code is None or isinstance(e.code, int):
            return e.code or 0
        print(e.code, file=sys.stderr)
        return 1
    finally:
        sys.argv = argv
    return 0


def _run_module(command: str, module: str, args: Sequence[str]) -> int:
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as e:
        if e.name is not None and module.startswith(e.name):
            print(f"diffusivegrain {command}: error: module {module} is not installed in this checkout "
                  f"(its stage is not built yet)", file=sys.stderr)
            return 2
        raise
    if not hasattr(mod, "main"):
        print(f"diffusivegrain {command}: error: {module} has no main()", file=sys.stderr)
        return 2
    return run_stage(f"diffusivegrain {command}", mod.main, args)


def _predict_parser() -> argparse.ArgumentParser:
    ap = stage_parser("One height map and action -> the predicted next height map, the poses read from it "
                      "by the vision module, and a figure.", prog="diffusivegrain predict", params=False)
    ap.add_argument("--model", required=True, help="a trained predictor file, e.g. models/default/robot/model.pt")
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--height", help=".npy (H, W) float height map in mm, at the model's resolution")
    src.add_argument("--h5", help="a processed HDF5 file: take I_t and A_t of --sample from it")
    ap.add_argument("--sample", type=int, default=0, help="sample index in --h5")
    ap.add_argument("--action", help="with --height: LFE RFE LP RP FP AF (robot) or both left right (manipulator)")
    ap.add_argument("--pose", help="with --height: x_mm,y_mm,phi_rad of the robot or the bar; default: the robot "
                                   "read from the height map")
    ap.add_argument("--seed", type=int, default=0, help="sampling seed (f_e)")
    ap.add_argument("--out", default="prediction", help="output prefix: .npy, .json and .png are written")
    return ap


def predict(args: Sequence[str]) -> int:
    import numpy as np
    import torch

    from .datasets.action_image import action_image
    from .geometry import MANIPULATOR_LEG_GROUPS, ROBOT_ACTIONS, TANK_MM
    from .predictors import load_predictor
    from .vision.grid import TankGrid
    from .vision.poses import poses_from_height

    a = _predict_parser().parse_args(args)
    model = load_predictor(a.model)
    spec = model_input_spec(a.model)
    label = None
    if a.h5:
        from .datasets.h5io import open_h5, read_heights

        with open_h5(a.h5) as f:
            n = f["samples/state_frame"].shape[0]
            if not 0 <= a.sample < n:
                print(f"diffusivegrain predict: error: {a.h5}: --sample {a.sample} out of range 0..{n - 1}",
                      file=sys.stderr)
                return 2
            state = read_heights(f, int(f["samples/state_frame"][a.sample]))
            label = read_heights(f, int(f["samples/next_frame"][a.sample]))
            act = f["samples/action"][a.sample]
        check_height_map(state, spec, model.normalizer.state_range_mm, f"{a.h5} sample {a.sample}")
    else:
        try:
            state = np.load(a.height)
        except (OSError, ValueError) as e:
            raise PredictInputError(f"{a.height}: not a readable .npy height map ({e})") from None
        check_height_map(state, spec, model.normalizer.state_range_mm, a.height)
        state = state.astype(np.float32)
        if a.action in ROBOT_ACTIONS:
            kind = "robot"
        elif a.action in MANIPULATOR_LEG_GROUPS:
            kind = "manipulator"
        else:
            print(f"diffusivegrain predict: error: --action must be one of "
                  f"{', '.join([*ROBOT_ACTIONS, *MANIPULATOR_LEG_GROUPS])}, got {a.action!r}", file=sys.stderr)
            return 2
        grid = TankGrid(state.shape[1], TANK_MM)
        pose = parse_pose(a.pose) if a.pose else poses_from_height(state, grid.mm_per_px)["robot"]
        if pose is None:
            print(f"diffusivegrain predict: error: {a.height}: no robot seen in the height map; give --pose",
                  file=sys.stderr)
            return 2
        act = action_image(grid, kind, pose, a.action)
    mm_per_px = TANK_MM[0] / state.shape[1]
    s = torch.from_numpy(np.asarray(state, np.float32))[None, None]
    at = torch.from_numpy(np.asarray(act, np.float32) / 127.5 - 1.0)[None]
    kw = {"seed": a.seed} if model.kind == "env" else {}
    nxt = model.predict(s, at, **kw)[0, 0].cpu().numpy()
    poses = poses_from_height(nxt, mm_per_px)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    np.save(out.with_suffix(".npy"), nxt)
    result = {"model": str(a.model), "mm_per_px": mm_per_px,
              "robot": None if poses["robot"] is None else [float(v) for v in poses["robot"]],
              "obstacles": [[float(x), float(y)] for x, y in poses["obstacles"]]}
    out.with_suffix(".json").write_text(json.dumps(result, indent=2) + "\n")
    _figure(state, act, nxt, label, out.with_suffix(".png"))
    print(f"predict: {out.with_suffix('.npy')} ({nxt.shape[0]}x{nxt.shape[1]} mm), poses {out.with_suffix('.json')}: "
          f"robot {result['robot']}, {len(result['obstacles'])} obstacle(s); figure {out.with_suffix('.png')}")
    return 0


class PredictInputError(ProjectError, ValueError):
    """A height map given to ``diffusivegrain predict`` does not fit the model; names the file."""

    hint = "give an (H, W) float .npy in mm at the model's resolution (docs: README, Predicting)"


def model_input_spec(path: str | Path):
    """The input spec a predictor file was trained on (files from before it was saved have none)."""
    from .predictors.model_file import load_checkpoint
    from .worldmodels.spec import InputSpec

    d = load_checkpoint(path).get("input_spec")
    return None if d is None else InputSpec.from_dict(d, str(path))


def parse_pose(text: str) -> tuple[float, float, float]:
    try:
        pose = tuple(float(v) for v in text.split(","))
    except ValueError:
        pose = ()
    if len(pose) != 3 or not all(math.isfinite(v) for v in pose):
        raise PredictInputError(f"--pose {text!r}: expected x_mm,y_mm,phi_rad (three finite numbers)")
    return pose


def check_height_map(state, spec, state_range_mm: tuple[float, float], source: str) -> None:
    """Refuse a height map the model cannot read: not (H, W), another size than the model's input
    spec, non-finite values, or values far outside the model's trained range (another unit)."""
    import numpy as np

    if state.ndim != 2:
        raise PredictInputError(f"{source}: expected an (H, W) height map, got {state.shape}")
    if not np.issubdtype(state.dtype, np.number) or np.issubdtype(state.dtype, np.complexfloating):
        raise PredictInputError(f"{source}: expected real heights in mm, got dtype {state.dtype}")
    if spec is not None and tuple(state.shape) != tuple(spec.resolution):
        raise PredictInputError(f"{source}: height map is {state.shape[0]}x{state.shape[1]} px, the model was "
                                f"trained on {spec.resolution[0]}x{spec.resolution[1]} px")
    bad = int(np.size(state) - np.isfinite(state).sum())
    if bad:
        raise PredictInputError(f"{source}: {bad} of {state.size} heights are NaN or infinite")
    lo, hi = state_range_mm
    span = hi - lo
    zmin, zmax = float(state.min()), float(state.max())
    if zmin < lo - span or zmax > hi + span:
        raise PredictInputError(f"{source}: heights {zmin:g}..{zmax:g} are far outside the model's range "
                                f"{lo:g}..{hi:g} mm (another unit?)")
    if zmax - zmin < span * 1e-3 and max(abs(zmin), abs(zmax)) < 1.0 and zmax > zmin:
        raise PredictInputError(f"{source}: heights span only {zmax - zmin:g} (metres? expected mm)")


def _figure(state, act, nxt, label, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    panels = [("I_t (mm)", state), ("A_t", np.moveaxis(act, 0, -1)), ("predicted I_t+1 (mm)", nxt),
              ("predicted change (mm)", nxt - state)]
    if label is not None:
        panels.append(("recorded I_t+1 (mm)", label))
    fig, axes = plt.subplots(1, len(panels), figsize=(3 * len(panels), 3.2))
    for ax, (title, img) in zip(axes, panels):
        im = ax.imshow(img, cmap=None if img.ndim == 3 else "coolwarm" if "change" in title else "viridis")
        if img.ndim == 2:
            fig.colorbar(im, ax=ax, fraction=0.046)
        ax.set_title(title, fontsize=9)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


COMMANDS = {
    "check": ("rig health: every device in params.yaml rig.real (--emulate: emulated devices)",
              lambda rest: _run_module("check", "diffusivegrain.rig.check", rest)),
    "capture": ("run the capture protocols on the rig of params.yaml (the capture stage)",
                lambda rest: _run_script("capture", rest)),
    "predict": ("one height map + action -> next height map, poses and a figure",
                lambda rest: run_stage("diffusivegrain predict", predict, rest)),
    "deploy": ("run one task in closed loop on rig.type (the deploy stage's command)",
               lambda rest: _run_module("deploy", "diffusivegrain.deploy", rest)),
    "report": ("write reports/<size>/README.md and summary.json (the report stage)",
               lambda rest: _run_script("report", rest)),
}


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(prog="diffusivegrain", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="\n".join(f"  {k:<8} {v[0]}" for k, v in COMMANDS.items()))
    ap.add_argument("command", choices=COMMANDS, metavar="command")
    ap.add_argument("args", nargs=argparse.REMAINDER, help="the command's own arguments (command --help)")
    ns = ap.parse_args(argv[:1])
    return COMMANDS[ns.command][1](argv[1:])


if __name__ == "__main__":
    sys.exit(main())
