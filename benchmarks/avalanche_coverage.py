"""How far up-slope of the digging legs obstacles move, in the training data and in the experiment set.

    python benchmarks/avalanche_coverage.py                        # processed/default, experiment val split
    python benchmarks/avalanche_coverage.py --data processed/default --json reports/default/avalanche_coverage.json

f_e learns obstacle moves from the manipulator's trials and is scored on the robot's (Table 3). This
counts, per dataset, the obstacle observations (one obstacle over one action, positions read from the
images by the converter) by their *lead*: how far the obstacle sits up-slope (tank +y) of the nearest
hub among the legs the action drives, for obstacles within ``--lateral-mm`` of that hub's axis. Per
lead bin it gives the share that moved more than ``--moved-mm`` (the paper's 5 mm) and their median
move; and, for the far bins, the same by the step of the trial at which the action was taken, which
shows whether the reach comes from repeated digging. Hubs are placed from the sample's
``action_pose`` (the image-derived pose), as the action image is. The manipulator's train split is
what f_e learns from; the experiment set's validation split is read by default, never its test split.
With ``--model`` (a DiffusiveGRAIN world-model file) it also gives, per bin, the median move
predicted for the obstacles that moved: on the manipulator's validation split by its f_e alone on the
recorded action images, as f_e was validated; on the experiment set by the world model's ``step``
(f_r, EAA, f_e and image combination, as Table 3 runs it), or with ``--experiment-input env`` by f_e
alone on the recorded action images, or ``env_inpainted`` the same with the robot's pixels (grown by
2 px) in-painted from the sand around them (OpenCV Telea). When its f_e predicts in a window
(``window_px``), each bin also gives the share of the moved obstacles whose centre lies outside the
window f_e places on the sample's action image, where f_e predicts no change by construction.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from diffusivegrain.datasets.h5io import open_h5
from diffusivegrain.geometry import ACTION_NAMES, ROBOT_ACTIONS, leg_hubs
from diffusivegrain.predictors.poses import GATE_MM, MOVED_MM, track_obstacles
from diffusivegrain.utils.atomic import write_bytes_atomic

LEAD_BINS_MM = ((-400, 0), (0, 30), (30, 60), (60, 90), (90, 120), (120, 150), (150, 200), (200, 400))
FAR_MM = (90.0, 200.0)
STEP_GROUPS = ((0, 2), (3, 5), (6, 99))


def observations(h5_path: Path, split: str, lateral_mm: float, predicted: list[np.ndarray] | None = None,
                 window_px: int | None = None) -> list[tuple[float, int, float, float, float]]:
    """(lead mm, trial step, move mm, predicted move mm or NaN, 1 if outside f_e's window else 0 or
    NaN) per tracked obstacle within ``lateral_mm`` of its nearest hub. ``predicted``: per sample of
    the split, in its order, the predicted obstacle positions (in the state's order)."""
    import torch

    from diffusivegrain.predictors.env_predictor import action_windows
    from diffusivegrain.worldmodels.spec import InputSpec

    grid = InputSpec.from_h5(h5_path).grid
    out = []
    with open_h5(h5_path) as f:
        fr, smp = f["frames"], f["samples"]
        obstacles, counts = fr["obstacles"][()], fr["n_obstacles"][()]
        for j, i in enumerate(f[f"splits/{split}"][()]):
            action = ACTION_NAMES[int(smp["action_id"][i])]
            pose = smp["action_pose"][i]
            if np.isnan(pose).any():
                continue
            kind = "robot" if action in ROBOT_ACTIONS else "manipulator"
            hubs = np.asarray(leg_hubs(kind, tuple(map(float, pose)), action), float)
            s, n = int(smp["state_frame"][i]), int(smp["next_frame"][i])
            ref = obstacles[s][: counts[s]].astype(float)
            labels, _ = track_obstacles(list(map(tuple, ref)), list(map(tuple, obstacles[n][: counts[n]].astype(float))),
                                        GATE_MM)
            pred = None if predicted is None else predicted[j]
            corner = None
            if window_px:
                action = torch.from_numpy(smp["action"][i][None].astype(np.float32) / 127.5 - 1.0)
                corner = action_windows(action, int(window_px))[0]
            for k, (r, lab) in enumerate(zip(ref, labels)):
                if lab is None:
                    continue
                off = r - hubs[int(np.argmin(np.hypot(*(hubs - r).T)))]
                if abs(off[0]) < lateral_mm:
                    pm = float("nan") if pred is None else float(np.hypot(*(pred[k] - r)))
                    outside = float("nan")
                    if corner is not None:
                        col, row = grid.to_px(float(r[0]), float(r[1]))
                        outside = float(not (corner[0] <= row < corner[0] + window_px
                                             and corner[1] <= col < corner[1] + window_px))
                    out.append((float(off[1]), int(smp["step"][i]), float(np.hypot(*(lab - r))), pm, outside))
    return out


def inpaint_robot(height: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``height`` with the robot's pixels ``mask`` (grown by 2 px) in-painted from the sand around them."""
    import cv2

    if not mask.any():
        return height
    return cv2.inpaint(height, cv2.dilate(mask.astype(np.uint8), np.ones((5, 5), np.uint8)), 3, cv2.INPAINT_TELEA)


def env_predictions(model, h5_path: Path, split: str, inpaint: bool = False) -> list[np.ndarray]:
    """Per sample of ``split``: the obstacle positions f_e's predicted image shows, in the state's order."""
    import torch

    from diffusivegrain.datasets.h5io import read_heights
    from diffusivegrain.worldmodels.scene import carry_obstacles, observe

    out = []
    with open_h5(h5_path) as f:
        smp, fr, mmpx = f["samples"], f["frames"], float(f.attrs["mm_per_px"])
        idx = f[f"splits/{split}"][()]
        for b in range(0, len(idx), 64):
            rows = idx[b:b + 64]
            states = [int(smp["state_frame"][i]) for i in rows]
            heights = [read_heights(f, s).astype(np.float32) for s in states]
            if inpaint:
                heights = [inpaint_robot(h, fr["robot_mask"][s]) for h, s in zip(heights, states)]
            images = torch.from_numpy(np.stack(heights))[:, None]
            actions = torch.from_numpy(np.stack([smp["action"][i] for i in rows]).astype(np.float32) / 127.5 - 1.0)
            pred = model.env.predict(images, actions, **model._env_kw(len(rows)))[:, 0].numpy()
            for s, im in zip(states, pred):
                ref = fr["obstacles"][s][: fr["n_obstacles"][s]].astype(float)
                out.append(carry_obstacles(ref, observe(im, mmpx).obstacles))
    return out


def summarise(obs: list[tuple[float, int, float, float]], moved_mm: float) -> dict:
    a = np.asarray(obs, float).reshape(-1, 5)
    lead, step, move, pred, outside = a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4]
    moved = move > moved_mm

    def cell(sel) -> dict:
        k = int(sel.sum())
        c = {"n": k, "moved_share": round(float(moved[sel].mean()), 3) if k else None,
             "median_move_of_moved_mm": round(float(np.median(move[sel & moved])), 1) if (sel & moved).any() else None}
        if not np.isnan(pred).all():
            c["predicted_median_move_of_moved_mm"] = (round(float(np.median(pred[sel & moved])), 1)
                                                      if (sel & moved).any() else None)
        if not np.isnan(outside).all():
            c["moved_outside_fe_window_share"] = (round(float(outside[sel & moved].mean()), 3)
                                                  if (sel & moved).any() else None)
        return c

    far = (lead >= FAR_MM[0]) & (lead < FAR_MM[1])
    return {"by_lead_mm": {f"{lo}..{hi}": cell((lead >= lo) & (lead < hi)) for lo, hi in LEAD_BINS_MM},
            f"lead_{FAR_MM[0]:g}..{FAR_MM[1]:g}mm_by_step": {f"steps {lo}-{hi}" if hi < 99 else f"steps {lo}+":
                                                            cell(far & (step >= lo) & (step <= hi))
                                                            for lo, hi in STEP_GROUPS}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=Path("processed/default"))
    ap.add_argument("--experiment-split", default="val", choices=("train", "val"))
    ap.add_argument("--lateral-mm", type=float, default=60.0)
    ap.add_argument("--moved-mm", type=float, default=MOVED_MM)
    ap.add_argument("--model", type=Path, help="world-model file whose predictions on the experiment split to add")
    ap.add_argument("--experiment-input", default="step", choices=("step", "env", "env_inpainted"))
    ap.add_argument("--params", default="params.yaml", help="with --model: the world-model options' params file")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    predicted = None
    if args.model:
        from diffusivegrain.evaluation.dataset_eval import evaluate_method, load_samples
        from diffusivegrain.worldmodels import load_world_model

        from diffusivegrain.config import load_params
        from diffusivegrain.worldmodels.build import world_model_options

        # sampled with the pipeline's world-model options, as Table 3 samples it
        model = load_world_model(args.model, **world_model_options(load_params(args.params), "diffusivegrain"))
        if args.experiment_input == "step":
            _, preds = evaluate_method(model, load_samples(args.data / "experiment.h5", args.experiment_split))
            predicted = [p.obstacles for p in preds]
        else:
            predicted = env_predictions(model, args.data / "experiment.h5", args.experiment_split,
                                        inpaint=args.experiment_input == "env_inpainted")
        manipulator_val = env_predictions(model, args.data / "manipulator.h5", "val")
    report = {"source": f"{args.data} (image-derived obstacle positions; SIMULATED rig)", "moved_mm": args.moved_mm,
              "lateral_mm": args.lateral_mm, "lead": "obstacle minus nearest driven hub, up-slope (tank +y), mm",
              "datasets": {}}
    if args.model:
        report["model"] = str(args.model)
        report["experiment_input"] = args.experiment_input
    window = getattr(getattr(model.env, "cfg", None), "window_px", None) if args.model else None
    runs = [("manipulator", "train", None)]
    if args.model:
        runs.append(("manipulator", "val", manipulator_val))
    for name, split, pred in runs + [("experiment", args.experiment_split, predicted)]:
        report["datasets"][f"{name} ({split})"] = summarise(
            observations(args.data / f"{name}.h5", split, args.lateral_mm, pred, window if pred is not None else None),
            args.moved_mm)
    for name, d in report["datasets"].items():
        print(f"\n{name}: lead bin (mm) -> n, share moved > {args.moved_mm:g} mm, median move of the moved (mm)"
              + (", the model's predicted median move of the moved (mm)" if predicted is not None else ""))
        for group in d.values():
            for k, c in group.items():
                share = "-" if c["moved_share"] is None else f"{100 * c['moved_share']:5.1f} %"
                extra = f"  {c['predicted_median_move_of_moved_mm']}" if "predicted_median_move_of_moved_mm" in c else ""
                if "moved_outside_fe_window_share" in c and c["moved_outside_fe_window_share"] is not None:
                    extra += f"  ({100 * c['moved_outside_fe_window_share']:.0f} % outside f_e's window)"
                print(f"  {k:>12s}  n {c['n']:4d}  {share:>7s}  {c['median_move_of_moved_mm'] or '-'}{extra}")
    if args.json:
        write_bytes_atomic(args.json, (json.dumps(report, indent=1) + "\n").encode())
        print(f"\nwrote {args.json}")


if __name__ == "__main__":
    main()
