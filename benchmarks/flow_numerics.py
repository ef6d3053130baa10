"""The relaxation flow rule's numerical settings against its cost and its physics.

    python benchmarks/flow_numerics.py                                  # the default settings grid, one core
    python benchmarks/flow_numerics.py --settings 0.4:0.01 1.0:0.05 --json reports/simulator/flow_numerics.json
    python benchmarks/flow_numerics.py --stop-rule excess --json reports/simulator/flow_numerics_excess.json

``sim.sand.relax`` (the share of a cell's excess slope it gives away per iteration) and
``sim.sand.tol_mm`` (where a cell counts as at rest, by ``sim.sand.stop_rule``: its outflow in one
iteration, or the excess height a full relaxation would move) are numerical choices, not
material ones: a converged scheme gives the same deposits for any small enough values. Per setting
``relax:tol_mm``, with everything else as configured, this measures side by side in one run:
- cost: median execute ms and flow-rule iterations per action at 20 and 24 deg (``bench_sim.py
  --slopes``' two cases, 5 terrains each);
- physics: the repose of a dropped heap and of a dug pit's faces, the Fig. 3 fore-aft ratios at
  0 and 2 cm and the lateral one at 0 cm, the untouched move at 20 deg (hub 60 and 80 mm) and the
  robot's AF fore-aft change (``calibrate_sim.py``'s probes, ground truth, SIMULATED).
A setting is only worth adopting if its physics stays within the spread of the configured one.
"""
from __future__ import annotations

import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[var] = "1"

import argparse
import dataclasses
import json
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_sim  # noqa: E402
import calibrate_sim as cal  # noqa: E402

from diffusivegrain.rig import ActionCommand, ObstacleSpec, TrialSetup  # noqa: E402
from diffusivegrain.sim import SimConfig, SimRig  # noqa: E402
from diffusivegrain.utils.atomic import write_bytes_atomic  # noqa: E402

DEFAULT_SETTINGS = {  # tol_mm of the excess rule = the outflow rule's / relax at the configured 0.4
    "outflow": tuple(f"{r:g}:{t:g}" for t in (0.01, 0.005, 0.03, 0.1) for r in (0.4, 0.2, 0.7, 1.0)),
    "excess": tuple(f"{r:g}:{t:g}" for t in (0.025, 0.0125, 0.05, 0.1) for r in (0.4, 0.2, 0.7, 1.0)),
}
CASES = {
    "manipulator": lambda slope, seed: (
        TrialSetup("manipulator", slope, (ObstacleSpec(260, 330), ObstacleSpec(340, 330)), 0.0, None, seed),
        [ActionCommand("both", (300, 290 - 20 * i), 0.0) for i in range(3)]),
    "robot_AF": lambda slope, seed: (TrialSetup("robot", slope, (), 0.0, (300, 150), seed), [ActionCommand("AF")] * 3),
}


def with_numerics(cfg: SimConfig, relax: float, tol: float, stop_rule: str | None = None) -> SimConfig:
    return dataclasses.replace(cfg, sand=dataclasses.replace(cfg.sand, relax=relax, tol_mm=tol,
                                                             stop_rule=stop_rule or cfg.sand.stop_rule))


def cost(cfg: SimConfig, seeds: int = 5) -> dict:
    rig = SimRig(cfg)
    rig.connect()
    bench_sim.timed_trial(rig, *CASES["robot_AF"](20.0, 0))  # JIT warm-up
    out = {}
    for name, make in CASES.items():
        for slope in (20.0, 24.0):
            parts = [bench_sim.timed_trial(rig, *make(slope, seed))[2] for seed in range(1, seeds + 1)]
            out[f"{name}_{slope:g}deg_ms"] = round(statistics.median(p["execute"] / 3 * 1000 for p in parts), 1)
            out[f"{name}_{slope:g}deg_iterations"] = round(statistics.median(p["flow_iterations"] / 3 for p in parts))
    return out


def physics(values: dict, cfg: SimConfig) -> dict:
    """The calibration probes at ``cfg``'s sand numerics (``values``: the configured identified values)."""
    sand = cfg.sand
    keyed = {**values, "sim.sand.relax": sand.relax, "sim.sand.tol_mm": sand.tol_mm, "sim.sand.stop_rule": sand.stop_rule}
    spacing = cal.spacing_ratios(keyed, 3, gaps=(0, 2), directions=("fore_aft", "lateral"))
    untouched = cal.untouched_move(keyed, 4)
    checks = cal.sand_checks(cfg)
    return {"heap_repose_deg": round(checks["heap_repose_deg"], 2),
            "pit_face_median_deg": round(checks["pit_face_deg"]["median"], 2),
            "excavation_24deg_rows_mm": checks["slope_24"]["disturbed_rows_mm"],
            "fore_aft_ratio_0cm": round(spacing["fore_aft_ratio_0cm"], 3),
            "fore_aft_ratio_2cm": round(spacing["fore_aft_ratio_2cm"], 3),
            "lateral_ratio_0cm": round(spacing["lateral_ratio_0cm"], 3),
            "lone_move_mm": round(spacing["lone_mm"], 1),
            "untouched_hub_60mm": round(untouched["hub_60mm"], 1), "untouched_hub_80mm": round(untouched["hub_80mm"], 1),
            "robot_AF_fore_aft_mm": round(cal.robot_changes(keyed, 3, actions=("AF",))["AF"]["fore_aft_mm"], 1)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stop-rule", choices=tuple(DEFAULT_SETTINGS), default=None,
                    help="sim.sand.stop_rule for every setting (default: the configured one)")
    ap.add_argument("--settings", nargs="+", default=None, metavar="RELAX:TOL_MM",
                    help="default: a 4 x 4 grid around the configured values, per stop rule")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    base, values = SimConfig(), cal.configured_values()
    rule = args.stop_rule or base.sand.stop_rule
    rows = {}
    for s in args.settings or DEFAULT_SETTINGS[rule]:
        relax, tol = (float(v) for v in s.split(":"))
        cfg = with_numerics(base, relax, tol, rule)
        rows[s] = {"relax": relax, "tol_mm": tol, "cost": cost(cfg), "physics": physics(values, cfg)}
        print(s, json.dumps(rows[s]), flush=True)
    report = {"source": "SIMULATED ground truth (benchmarks/flow_numerics.py), one core",
              "configured": f"{base.sand.stop_rule} {base.sand.relax:g}:{base.sand.tol_mm:g}", "stop_rule": rule,
              "settings": rows}
    if args.json:
        write_bytes_atomic(args.json, (json.dumps(report, indent=1) + "\n").encode())
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
