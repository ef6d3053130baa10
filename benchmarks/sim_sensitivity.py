"""How the simulator's pre-experiment results respond to a setting: ground truth, side by side.

    python benchmarks/sim_sensitivity.py baseline sand.tol_mm=0.03 --robot
    python benchmarks/sim_sensitivity.py baseline leg_offset_mm=75 leg_offset_mm=100
    python benchmarks/sim_sensitivity.py sand.angle_max_stability_deg=26 sand.angle_max_stability_deg=24

Each variant is ``baseline`` or comma-separated ``key=value`` overrides: ``sand.*``/``leg.*``/
``robot.*`` keys of the sim config, or ``leg_offset_mm`` (the pre_spacing reference obstacle's
distance up-slope of the leg hub). For every variant it prints the seconds taken, the lone
obstacle's displacement and the fore-aft interference ratios (pre_spacing, neighbour down-slope),
and with ``--robot`` the mean fore-aft change per robot action (pre_robot). A check of numerical
settings and a map of physical ones; not a way to fit the paper.
"""
from __future__ import annotations

import argparse
import math
import time

import numpy as np

from diffusivegrain.capture.protocols import pre_robot, pre_spacing
from diffusivegrain.sim import SimConfig, SimRig

GAPS_CM = [0, 2, 4, 8]


def parse_variant(text: str) -> tuple[dict, float]:
    sim: dict = {}
    leg_offset = 40.0
    if text == "baseline":
        return sim, leg_offset
    for item in text.split(","):
        key, _, value = item.partition("=")
        if key == "leg_offset_mm":
            leg_offset = float(value)
            continue
        section, _, name = key.partition(".")
        if not name:
            raise SystemExit(f"variant {text!r}: expected section.key=value, got {item!r}")
        sim.setdefault(section, {})[name] = float(value)
    return sim, leg_offset


def spacing(rig: SimRig, leg_offset: float, repeats: int) -> tuple[float, dict]:
    p = {"repeats": repeats, "lone_trials": repeats, "gaps_cm": GAPS_CM, "radius_mm": 25.0,
         "leg_offset_mm": leg_offset, "directions": ["fore_aft"]}
    moved: dict = {}
    for spec in pre_spacing(p, 0, 20.0):
        rig.reset(spec.setup)
        o0 = rig.ground_truth()["obstacles"][0]
        for cmd in spec.actions:
            rig.execute(cmd)
        o1 = rig.ground_truth()["obstacles"][0]
        moved.setdefault(spec.labels["gap_cm"], []).append(math.hypot(o1["x"] - o0["x"], o1["y"] - o0["y"]))
    lone = float(np.mean(moved.pop(None)))
    return lone, {g: float(np.mean(v)) / lone for g, v in moved.items()}


def robot(rig: SimRig, trials: int) -> dict:
    fore_aft: dict = {}
    for spec in pre_robot({"trials_per_action": trials, "steps": 3}, 0, 20.0):
        rig.reset(spec.setup)
        x0, y0, phi0 = rig.ground_truth()["robot"]
        for cmd in spec.actions:
            rig.execute(cmd)
            x1, y1, phi1 = rig.ground_truth()["robot"]
            fore_aft.setdefault(spec.labels["action"], []).append(
                (x1 - x0) * math.cos(phi0) + (y1 - y0) * math.sin(phi0))
            x0, y0, phi0 = x1, y1, phi1
    return {a: (float(np.mean(v)), float(np.std(v) / math.sqrt(len(v)))) for a, v in fore_aft.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("variants", nargs="+")
    ap.add_argument("--repeats", type=int, default=3, help="pre_spacing trials per cell")
    ap.add_argument("--robot", action="store_true", help="also the robot protocol (6 trials x 3 steps per action)")
    args = ap.parse_args()
    head = f"{'variant':40s} {'s':>6s} {'lone mm':>8s} " + " ".join(f"{g:>2d} cm" for g in GAPS_CM)
    print(head + ("   robot fore-aft mm (mean ± s.e.)" if args.robot else ""))
    for text in args.variants:
        sim, leg_offset = parse_variant(text)
        rig = SimRig(SimConfig.from_dict(sim))
        rig.connect()
        t = time.perf_counter()
        lone, ratio = spacing(rig, leg_offset, args.repeats)
        line = f"{text:40s} {{:6.1f}} {lone:8.1f} " + " ".join(f"{ratio[g]:5.2f}" for g in GAPS_CM)
        extra = ""
        if args.robot:
            per = robot(rig, 6)
            extra = "   " + " ".join(f"{a} {m:.2f}±{e:.2f}" for a, (m, e) in per.items())
        print(line.format(time.perf_counter() - t) + extra)


if __name__ == "__main__":
    main()
