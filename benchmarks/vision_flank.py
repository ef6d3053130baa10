"""The obstacle detector's flank blur, chosen on frames whose true poses the simulator knows.

The flank test (``vision.poses.VisionConfig``) keeps a raised segment only if part of its rim is
steeper than sand can rest, read after a Gaussian blur of ``flank_blur_mm``. Irregular rocks stand
0.55-0.95 of their radius tall, so their rims are steep over a few millimetres only. For each blur,
the detector reads every frame of the given raw trials and is checked against the ground truth
(``vision.evaluate.PoseErrors``; checking only, never labels). Trials with an even index form the
half the blur is chosen on, the odd ones are reported beside it and were not looked at to choose:

- rock frames: the Table 2 rollouts (``ood_*``) of ``benchmarks/task_feasibility.py``;
- hemisphere frames: the robot and experiment raw trials of a default run, where legs throw and
  push sand into piles and ridges (the false detections the flank test exists for).

Rule: the blur that misses the fewest unoccluded rocks on the even half while false detections
stay under 1 % of the true obstacles on it, in both sets::

    python benchmarks/vision_flank.py --rocks 'benchmarks/out/feasibility/*/*/ood_*/*' \\
        --hemispheres 'raw/default/robot/*' 'raw/default/experiment/*'
"""
from __future__ import annotations

import argparse
import dataclasses
import glob
from multiprocessing import Pool
from pathlib import Path

from diffusivegrain.raw.reader import RawTrial
from diffusivegrain.vision import TankGrid, detect, height_map
from diffusivegrain.vision.evaluate import PoseErrors
from diffusivegrain.vision.poses import VISION_PX, VisionConfig

BLURS_MM = (1.5, 2.25, 3.0, 4.5)
FALSE_PER_TRUE_MAX = 0.01


def _read_trial(job: tuple[str, float]) -> tuple[PoseErrors, int, int]:
    """Pose errors of every frame, and (rocks read, rocks placed) in the first frame."""
    path, blur = job
    trial = RawTrial(Path(path))
    cfg = dataclasses.replace(VisionConfig(), flank_blur_mm=blur)
    grid = TankGrid(VISION_PX, trial.calibration.tank_size_mm)
    gt = {r["frame"]: r for r in trial.ground_truth}
    errors, first = PoseErrors(), (0, 0)
    for i in range(len(trial.frames)):
        if i not in gt:
            continue
        state = detect(height_map(trial.decode_frame(trial.read_frame_bytes(i), i), trial.calibration, grid), grid, cfg)
        errors.add(state, gt[i], f"{Path(path).name}:{i}")
        if i == 0:
            first = (len(state.obstacles), len(gt[i]["obstacles"]))
    return errors, *first


def _half(paths: list[str], even: bool) -> list[str]:
    return [p for p in paths if (int(Path(p).name.split("-")[1]) % 2 == 0) == even]


def measure(paths: list[str], blur: float, pool: Pool) -> dict:
    total, read0, placed0 = PoseErrors(), 0, 0
    for errors, seen, placed in pool.map(_read_trial, [(p, blur) for p in paths]):
        total.merge(errors)
        read0, placed0 = read0 + seen, placed0 + placed
    s = total.summary()
    return {"true": s["obstacles_true"], "missed_unoccluded": s["obstacle_missed_unoccluded_frac"],
            "false_per_true": s["obstacle_false_per_true"], "first_frame": (read0, placed0)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rocks", nargs="+", required=True, help="globs of raw trial folders with rocks")
    ap.add_argument("--hemispheres", nargs="+", required=True, help="globs of raw trial folders with hemispheres")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    sets = {name: sorted({p for g in globs for p in glob.glob(g) if Path(p, "trial.json").exists()})
            for name, globs in (("rocks", args.rocks), ("hemispheres", args.hemispheres))}
    for name, paths in sets.items():
        if not paths:
            raise SystemExit(f"--{name}: no raw trial folder matches")
        print(f"{name}: {len(paths)} trials")
    rows = []
    with Pool(args.workers) as pool:
        for blur in BLURS_MM:
            row = {"blur": blur}
            for name, paths in sets.items():
                for half, even in (("chosen on", True), ("held out", False)):
                    row[name, half] = measure(_half(paths, even), blur, pool)
            rows.append(row)
    print(f"\n{'blur mm':>7}  {'set':<11} {'half':<9} {'true':>6} {'missed, unoccluded':>19} {'false/true':>10} "
          f"{'rocks read in frame 0':>22}")
    for row in rows:
        for (name, half), m in ((k, v) for k, v in row.items() if k != "blur"):
            f0 = f"{m['first_frame'][0]} of {m['first_frame'][1]}" if name == "rocks" else ""
            print(f"{row['blur']:7.2f}  {name:<11} {half:<9} {m['true']:6d} {100 * m['missed_unoccluded']:18.1f}% "
                  f"{100 * m['false_per_true']:9.2f}% {f0:>22}")
    ok = [r for r in rows if all(r[n, "chosen on"]["false_per_true"] < FALSE_PER_TRUE_MAX for n in sets)]
    best = min(ok, key=lambda r: r["rocks", "chosen on"]["missed_unoccluded"]) if ok else None
    chosen = "none passes" if best is None else f"flank_blur_mm = {best['blur']}"
    print(f"\nrule: fewest rocks missed on the even half, false detections < {100 * FALSE_PER_TRUE_MAX:.0f} % of true "
          f"in both sets: {chosen} (the detector uses {VisionConfig().flank_blur_mm})")


if __name__ == "__main__":
    main()
