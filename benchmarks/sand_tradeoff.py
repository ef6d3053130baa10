"""Repose angle against avalanche runout at 24 deg, over the sand's stopping law.

    python benchmarks/sand_tradeoff.py [--json reports/simulator/sand_tradeoff.json]

Two validation targets of the simulator pull the flow rule's constants in opposite directions: a
heap or pit face should settle at 21-23 deg, and one leg excavation on a 24 deg bed should stay
local. Pouliquen's h_stop law (``sim.sand``: theta_1 ``angle_of_repose_deg``, theta_2
``thin_flow_stop_angle_deg``, L ``h_stop_length_mm``) sets both: a moving layer on a 24 deg bed stops
once it has thinned to h_stop(24) = L (tan theta_2 - tan 24) / (tan 24 - tan theta_1), so a deposit of
volume V spreads over about V / h_stop before it comes to rest. A larger theta_1 or L stops it
sooner and also steepens every face at rest.

This sweeps theta_1 and L around the configured glass-bead values (Forterre & Pouliquen 2003:
theta_1 = 20.9 deg, L = 1.3 d = 0.39 mm for d = 0.3 mm) and runs, at each point, the calibration's
sand checks (``calibrate_sim.sand_checks``: the heap and pit-face angles, the idle bed), then one
leg excavation at y = 400 mm on 20 and 24 deg beds: how far its disturbance (> 0.5 mm of change)
reaches down-slope and up-slope of the hub, and whether it runs to a wall.
Nothing is fitted and no configured value changes; the table shows the trade-off. Simulator ground truth: this describes
the simulator, it reports no pipeline result.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time

from calibrate_sim import excavation, sand_checks
from diffusivegrain.sim import SimConfig
from diffusivegrain.sim.rig import PHYSICS_VERSION
from diffusivegrain.utils.atomic import write_bytes_atomic

THETA_1_DEG = (19.5, 20.0, 20.9, 22.0, 23.0, 24.0)
STOP_LENGTH_MM = (0.39, 0.78, 1.5, 3.0)  # 1.3, 2.6, 5 and 10 grain diameters
EXCAVATION_Y_MM = 400.0
REPORTED = ("disturbed_cm2", "down_slope_mm", "up_slope_mm", "reaches_a_wall", "flow_iterations")
REPOSE_TARGET_DEG = (21.0, 23.0)


def h_stop_mm(theta_1: float, theta_2: float, length: float, slope: float) -> float | None:
    """Thickness below which a layer stops on ``slope`` (None: a layer of any thickness stops)."""
    t, t1, t2 = (math.tan(math.radians(a)) for a in (slope, theta_1, theta_2))
    return None if t <= t1 else length * (t2 - t) / (t - t1)


def point(theta_1: float, length: float) -> dict:
    base = SimConfig()
    cfg = dataclasses.replace(base, sand=dataclasses.replace(base.sand, angle_of_repose_deg=theta_1,
                                                             h_stop_length_mm=length))
    s = sand_checks(cfg)
    return {"theta_1_deg": theta_1, "h_stop_length_mm": length,
            "h_stop_24deg_mm": h_stop_mm(theta_1, base.sand.thin_flow_stop_angle_deg, length, 24.0),
            "heap_repose_deg": s["heap_repose_deg"], "pit_face_median_deg": s["pit_face_deg"]["median"],
            "idle_moved_mm3": {k: s[f"slope_{k}"]["idle_moved_mm3"] for k in (16, 20, 24)},
            "excavation": {k: {f: e[f] for f in REPORTED}
                           for k, e in ((k, excavation(cfg, float(k), EXCAVATION_Y_MM)) for k in (20, 24))},
            "repose_in_target": all(REPOSE_TARGET_DEG[0] <= a <= REPOSE_TARGET_DEG[1]
                                    for a in (s["heap_repose_deg"], s["pit_face_deg"]["median"]))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", help="also write the report here")
    args = ap.parse_args()
    t0 = time.perf_counter()
    cfg = SimConfig().sand
    print(f"configured: theta_1 {cfg.angle_of_repose_deg} deg, theta_2 {cfg.thin_flow_stop_angle_deg} deg, "
          f"L {cfg.h_stop_length_mm} mm (SIMULATED ground truth)")
    print(f"one excavation at y = {EXCAVATION_Y_MM:g} mm: disturbed area, reach down-slope / up-slope of the hub "
          f"(* = to a wall); flow-rule iterations 24 / 20 deg")
    print("theta_1  L mm  h_stop(24) mm  heap deg  pit deg  repose 21-23 |  20 deg: cm2  down  up |  24 deg: cm2  down  up"
          " | iterations")
    rows = []
    for theta_1 in THETA_1_DEG:
        for length in STOP_LENGTH_MM:
            r = point(theta_1, length)
            rows.append(r)
            ex = "".join(f" | {e['disturbed_cm2']:11.0f} {e['down_slope_mm']:5.0f} {e['up_slope_mm']:3.0f}"
                         f"{'*' if e['reaches_a_wall'] else ' '}" for e in r["excavation"].values())
            it = r["excavation"][24]["flow_iterations"] / max(r["excavation"][20]["flow_iterations"], 1)
            hs = "inf" if r["h_stop_24deg_mm"] is None else f"{r['h_stop_24deg_mm']:.2f}"
            print(f"{theta_1:7.1f} {length:5.2f} {hs:>14} {r['heap_repose_deg']:9.1f} "
                  f"{r['pit_face_median_deg']:8.1f} {'yes' if r['repose_in_target'] else 'no':>13}{ex} | {it:9.2f}x")
    both = [r for r in rows if r["repose_in_target"] and not r["excavation"][24]["reaches_a_wall"]]
    print(f"points with the repose in 21-23 deg and a 24 deg excavation short of both walls: {len(both)} "
          f"of {len(rows)}  ({time.perf_counter() - t0:.0f} s)")
    if args.json:
        report = {"source": "SIMULATED ground truth (benchmarks/sand_tradeoff.py)", "physics_version": PHYSICS_VERSION,
                  "configured": {"theta_1_deg": cfg.angle_of_repose_deg, "theta_2_deg": cfg.thin_flow_stop_angle_deg,
                                 "h_stop_length_mm": cfg.h_stop_length_mm},
                  "excavation_y_mm": EXCAVATION_Y_MM, "points": rows,
                  "repose_and_local_24deg": [[r["theta_1_deg"], r["h_stop_length_mm"]] for r in both]}
        write_bytes_atomic(args.json, (json.dumps(report, indent=1, allow_nan=False) + "\n").encode())


if __name__ == "__main__":
    main()
