"""What f_e predicts on the robot's images: where its predicted change goes, and whether it follows the action.

    python benchmarks/fe_robot_probe.py                                  # processed/default, models/default
    python benchmarks/fe_robot_probe.py --json reports/default/fe_robot_probe.json \
        --figure reports/default/fe_robot_probe.png

f_e is trained on the gantry's frames, in which the manipulator is parked out of the camera's view,
and applied to the robot's (Table 3, the planner). Per validation sample of the experiment set (never
its test split), on the height image as recorded (``raw``) and with the robot's pixels (grown by 2 px)
in-painted from the sand around them (``inpainted``, OpenCV Telea), it measures:

- the mean predicted change over the robot's pixels p_t, beside the recorded one (the robot moves a
  few centimetres per action, so most of p_t stays robot);
- the share of the predicted change (sum of |change| over pixels changing > 3 mm) that lies on p_t
  grown by 2 px, where the world model's image combination overwrites it;
- the median predicted and recorded move of the obstacles that moved > 5 mm (positions read from the
  predicted image by the vision module, as everywhere);
- the same predicted change with the action image moved 12 px sideways: the share of its pixels
  changing > 3 mm that the move leaves the same, a measure of how little the prediction follows A_t.

The manipulator's validation split is measured the same way (no robot there) for reference. The
figure shows per row I_t, A_t, the recorded change and f_e's, raw and in-painted.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from avalanche_coverage import inpaint_robot
from diffusivegrain.datasets.h5io import open_h5, read_heights
from diffusivegrain.utils.atomic import write_bytes_atomic

CHANGE_MM = 3.0
SHIFT_PX = 12


def probe(model, h5_path: Path, split: str, n: int | None, inpaint: bool) -> tuple[dict, list]:
    import cv2
    import torch

    from diffusivegrain.predictors.poses import MOVED_MM
    from diffusivegrain.worldmodels.scene import carry_obstacles, observe

    rows_out, moved_true, moved_pred, on_robot_pred, on_robot_true, share_on_robot, same_after_shift = \
        [], [], [], [], [], [], []
    with open_h5(h5_path) as f:
        smp, fr, mmpx = f["samples"], f["frames"], float(f.attrs["mm_per_px"])
        idx = f[f"splits/{split}"][()]
        idx = idx if n is None else idx[:: max(len(idx) // n, 1)][:n]
        for b in range(0, len(idx), 32):
            rows = idx[b:b + 32]
            states = [int(smp["state_frame"][i]) for i in rows]
            nexts = [int(smp["next_frame"][i]) for i in rows]
            masks = [fr["robot_mask"][s].astype(bool) for s in states]
            heights = [read_heights(f, s) for s in states]
            inputs = [inpaint_robot(h, m) if inpaint else h for h, m in zip(heights, masks)]
            acts = np.stack([smp["action"][i] for i in rows])
            x = torch.from_numpy(np.stack(inputs))[:, None]
            kw = model._env_kw(2 * len(rows))
            a = torch.from_numpy(np.concatenate([acts, np.roll(acts, SHIFT_PX, axis=3)]).astype(np.float32) / 127.5 - 1.0)
            pred = model.env.predict(torch.cat([x, x]), a, **kw)[:, 0].numpy()
            for k, i in enumerate(rows):
                h0, h1, m = heights[k], read_heights(f, nexts[k]), masks[k]
                d_pred, d_shift, d_true = pred[k] - inputs[k], pred[len(rows) + k] - inputs[k], h1 - h0
                grown = cv2.dilate(m.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
                big = np.abs(d_pred) > CHANGE_MM
                if m.any():
                    on_robot_pred.append(float(d_pred[m].mean()))
                    on_robot_true.append(float(d_true[m].mean()))
                    mass = np.abs(d_pred)[big].sum()
                    share_on_robot.append(float(np.abs(d_pred)[big & grown].sum() / mass) if mass > 0 else 0.0)
                if big.any():
                    same_after_shift.append(float((big & (np.abs(d_shift) > CHANGE_MM)).sum() / big.sum()))
                ref = fr["obstacles"][states[k]][: fr["n_obstacles"][states[k]]].astype(float)
                nxt = fr["obstacles"][nexts[k]][: fr["n_obstacles"][nexts[k]]].astype(float)
                seen = carry_obstacles(ref, observe(pred[k], mmpx).obstacles)
                truth = carry_obstacles(ref, nxt)
                for r, t, p in zip(ref, truth, seen):
                    move = float(np.hypot(*(t - r)))
                    if move > MOVED_MM:
                        moved_true.append(move)
                        moved_pred.append(float(np.hypot(*(p - r))))
                if len(rows_out) < 4 and m.any() == ("experiment" in h5_path.name):
                    rows_out.append((inputs[k], h0, acts[k], d_true, d_pred))

    def med(v):
        return round(float(np.median(v)), 2) if v else None

    return {"samples": int(len(idx)),
            "robot_pixels_mean_change_mm": {"predicted": med(on_robot_pred), "recorded": med(on_robot_true)},
            "predicted_change_on_robot_share": med(share_on_robot),
            "moved_obstacles": {"n": len(moved_true), "recorded_median_mm": med(moved_true),
                                "predicted_median_mm": med(moved_pred)},
            f"changing_pixels_unchanged_by_{SHIFT_PX}px_action_shift": med(same_after_shift)}, rows_out


def figure(rows: list, path: Path) -> None:
    import cv2

    def grey(x, lo, hi):
        return cv2.cvtColor(np.clip((x - lo) / (hi - lo) * 255, 0, 255).astype(np.uint8), cv2.COLOR_GRAY2BGR)

    tiles = []
    for (raw_in, h0, act, d_true, d_raw), (inp_in, _, _, _, d_inp) in rows:
        tiles.append(np.hstack([grey(h0, -40, 120), act.transpose(1, 2, 0)[:, :, ::-1].copy(), grey(d_true, -32, 32),
                                grey(d_raw, -32, 32), grey(inp_in, -40, 120), grey(d_inp, -32, 32)]))
    img = cv2.resize(np.vstack(tiles), None, fx=2, fy=2, interpolation=cv2.INTER_NEAREST)
    ok, buf = cv2.imencode(".png", img)
    write_bytes_atomic(path, buf.tobytes())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=Path("processed/default"))
    ap.add_argument("--model", type=Path, default=Path("models/default/worldmodels/diffusivegrain.pt"))
    ap.add_argument("--params", default="params.yaml", help="the world-model options' params file")
    ap.add_argument("--samples", type=int, default=64, help="validation samples per dataset (evenly spaced)")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--figure", type=Path)
    args = ap.parse_args()
    from diffusivegrain.config import load_params
    from diffusivegrain.worldmodels import load_world_model
    from diffusivegrain.worldmodels.build import world_model_options

    model = load_world_model(args.model, **world_model_options(load_params(args.params), "diffusivegrain"))
    report = {"source": f"{args.data}, {args.model} (SIMULATED rig; validation splits)",
              "change_mm": CHANGE_MM, "window_px": getattr(model.env.cfg, "window_px", None), "datasets": {}}
    fig_rows = {}
    for name in ("experiment", "manipulator"):
        for mode in ("raw", "inpainted"):
            if name == "manipulator" and mode == "inpainted":
                continue
            res, rows = probe(model, args.data / f"{name}.h5", "val", args.samples, mode == "inpainted")
            report["datasets"][f"{name} (val), {mode}"] = res
            fig_rows[(name, mode)] = rows
            print(f"{name} (val), {mode}: {json.dumps(res)}", flush=True)
    if args.json:
        write_bytes_atomic(args.json, (json.dumps(report, indent=1) + "\n").encode())
        print(f"wrote {args.json}")
    if args.figure:
        figure(list(zip(fig_rows[("experiment", "raw")], fig_rows[("experiment", "inpainted")])), args.figure)
        print(f"wrote {args.figure}")


if __name__ == "__main__":
    main()
