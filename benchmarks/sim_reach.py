"""How far the simulated avalanche moves an obstacle the leg does not touch, by slope.

    python benchmarks/sim_reach.py [--slopes 16 20 22 24] [--seeds 4] [--json reports/simulator/reach.json]
                                   [--sand flow_model=two_layer --sand exchange_rate=5 ...]

One gantry leg ("left") excavates with its hub ``lead`` mm down-slope of a lone 25 mm hemisphere,
``lateral`` mm beside its axis. Per slope and placement: the obstacle's median displacement over
``--seeds`` groomed terrains, its median move before a leg first touched it (the avalanche's
share: the flow carries an obstacle near the pit into the leg's reach) and the share of trials in
which the leg touched it; then a summary per slope: how far up-slope and beside the leg the
avalanche alone still moves the obstacle 5 mm, the bare excavation's disturbed area and extent
(cells that changed by more than 0.5 mm), and the sand surface's own displacement at the
obstacle's place on the bare bed (``surface_tracer``), against which the obstacle's move shows
its coupling to the flow.
``--sand`` overrides a field of ``sim.sand`` (e.g. the flow model) for this run only.
Simulator ground truth: this describes the simulator, it reports no pipeline result.

On slopes below the thick-layer angle of repose (``sim.sand.angle_of_repose_deg``, theta_1) sand
set moving stops as soon as the leg's pit has relaxed, so the reach is the pit's own; above it the
bed is metastable (Daerr & Douady 1999) and the failure spreads up-slope and sideways.
"""
from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np

from diffusivegrain.rig import ActionCommand, TrialSetup
from diffusivegrain.sim import SimConfig, SimRig
from diffusivegrain.sim.probes import excavate_near, surface_tracer
from diffusivegrain.sim.rig import PHYSICS_VERSION
from diffusivegrain.utils.atomic import write_bytes_atomic

LEADS_MM = (30, 40, 50, 60, 70, 80, 100)
LATERALS_MM = (0.0, 20.0, 40.0, 60.0)
MOVED_MM = 5.0  # "moved": the vision's obstacle error is about 1 mm, the paper's moved threshold 5 mm


def reach(rig: SimRig, slope: float, seeds: int) -> dict:
    """(lead, lateral) -> (median move mm, share of trials with leg contact, moves without contact,
    median move before any leg contact mm)."""
    x0, y0 = 300.0, 330.0
    out = {}
    for lateral in LATERALS_MM:
        for lead in LEADS_MM:
            trials = [excavate_near(rig, slope, x0, y0, lead, lateral, 100 + seed) for seed in range(seeds)]
            free = [m for m, _, c in trials if not c]
            out[lead, lateral] = (float(np.median([m for m, _, _ in trials])), float(np.mean([c for _, _, c in trials])),
                                  free, float(np.median([u for _, u, _ in trials])))
    return out


def bare_excavation(rig: SimRig, slope: float, lead: float = 60.0) -> dict:
    """The same action on a bed without obstacles: the disturbed area (cm2) and how far the
    disturbance reaches down- and up-slope of the hub (mm)."""
    x0, y0 = 300.0, 330.0
    rig.reset(TrialSetup("manipulator", slope, (), 0.0, None, 100))
    before = rig.world.sand.h.copy()
    rig.execute(ActionCommand("left", (x0 + 75.0, y0 - lead), 0.0, park_after=True))
    changed = np.abs(rig.world.sand.h - before) > 0.5
    dx = rig.world.sand.dx
    rows = np.nonzero(changed.any(axis=1))[0]
    if not len(rows):
        return {"area_cm2": 0.0, "down_slope_mm": 0.0, "up_slope_mm": 0.0}
    hub = y0 - lead
    return {"area_cm2": round(float(changed.sum()) * dx * dx / 100.0, 1),
            "down_slope_mm": round(max(hub - rows.min() * dx, 0.0), 1),
            "up_slope_mm": round(max((rows.max() + 1) * dx - hub, 0.0), 1)}


def sand_overrides(pairs: list[str], sand) -> dict:
    """``["key=value", ...]`` -> typed overrides of the ``SandConfig`` fields they name."""
    fields = {f.name: f for f in dataclasses.fields(sand)}
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or key not in fields:
            raise SystemExit(f"--sand {pair!r}: expected FIELD=VALUE with FIELD one of {sorted(fields)}")
        current = getattr(sand, key)
        out[key] = value if isinstance(current, str) else type(current)(value)
    return out


def summary(r: dict) -> tuple[str, str, str]:
    """Farthest lead (on the axis) and lateral offset at which the median move is >= MOVED_MM with no
    leg contact in any trial, and the largest single move without contact."""
    free = [(lead, lat) for (lead, lat), (m, c, _, _) in r.items() if m >= MOVED_MM and c == 0.0]
    up = [lead for lead, lat in free if lat == 0.0]
    side = [lat for _, lat in free]
    biggest = max((m for v in r.values() for m in v[2]), default=0.0)
    return f"{max(up)} mm" if up else "-", f"{max(side):.0f} mm" if side else "-", f"{biggest:.1f} mm"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--slopes", type=float, nargs="+", default=[16.0, 20.0, 22.0, 24.0])
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--json", help="also write the placements and the summary here")
    ap.add_argument("--sand", action="append", default=[], metavar="FIELD=VALUE",
                    help="override a sim.sand field for this run (repeatable)")
    a = ap.parse_args()
    cfg = SimConfig()
    overrides = sand_overrides(a.sand, cfg.sand)
    cfg = dataclasses.replace(cfg, sand=dataclasses.replace(cfg.sand, **overrides))
    rig = SimRig(cfg)
    rig.connect()
    results, bare = {}, {}
    for slope in a.slopes:
        bare[slope] = bare_excavation(rig, slope)
        bare[slope]["surface_tracer_mm"] = {
            f"{lead:g}": round(float(np.median([surface_tracer(rig, slope, 300.0, 330.0, lead, 100 + seed)
                                                for seed in range(a.seeds)])), 2) for lead in LEADS_MM}
        r = results[slope] = reach(rig, slope, a.seeds)
        print(f"\nslope {slope:g} deg, {a.seeds} terrains per placement")
        print(f"{'lead mm':>7} {'lateral mm':>10} {'median move mm':>14} {'before contact':>14} {'leg contact':>11}")
        for lateral in LATERALS_MM:
            for lead in LEADS_MM:
                m, c, _, u = r[lead, lateral]
                print(f"{lead:7.0f} {lateral:10.0f} {m:14.1f} {u:14.1f} {c:11.0%}")
    rig.disconnect()
    print(f"\nthe avalanche alone (no leg contact in any trial; theta_1 = {cfg.sand.angle_of_repose_deg:g} deg):")
    print(f"{'slope':>6} {'up-slope reach':>15} {'lateral reach':>14} {'largest move':>13}")
    print(f"{'':>6} {'(median >= 5 mm)':>15} {'(median >= 5 mm)':>14} {'w/o contact':>13}")
    for slope, r in results.items():
        up, side, big = summary(r)
        print(f"{slope:6g} {up:>15} {side:>14} {big:>13}")
    print("\nbare excavation (hub 60 mm down-slope of the obstacle's place, no obstacle):")
    for slope, b in bare.items():
        print(f"{slope:6g} deg: {b['area_cm2']:.0f} cm2 disturbed, {b['down_slope_mm']:.0f} mm down-slope "
              f"and {b['up_slope_mm']:.0f} mm up-slope of the hub")
    print("\nthe sand surface at the obstacle's place (bare bed, median mm) and the obstacle's move before contact over it:")
    for slope, b in bare.items():
        cells = "  ".join(f"{lead}: {t:.1f} ({results[slope][float(lead), 0.0][3] / t:.2f}x)" if t > 0 else f"{lead}: 0.0"
                          for lead, t in b["surface_tracer_mm"].items())
        print(f"{slope:6g} deg  {cells}")
    if a.json:
        out = {"source": "SIMULATED ground truth (benchmarks/sim_reach.py)", "physics_version": PHYSICS_VERSION,
               "seeds": a.seeds, "sand_overrides": overrides,
               "theta_1_deg": cfg.sand.angle_of_repose_deg, "moved_mm": MOVED_MM, "slopes": {
                   f"{slope:g}": {"placements": [{"lead_mm": lead, "lateral_mm": lat, "median_move_mm": round(m, 2),
                                                  "median_move_before_contact_mm": round(u, 2),
                                                  "leg_contact": round(c, 3)} for (lead, lat), (m, c, _, u) in r.items()],
                                  "summary": dict(zip(("up_slope_reach", "lateral_reach", "largest_move_without_contact"),
                                                      summary(r))),
                                  "bare_excavation": bare[slope]} for slope, r in results.items()}}
        write_bytes_atomic(a.json, (json.dumps(out, indent=1) + "\n").encode())


if __name__ == "__main__":
    main()
