"""System identification of the simulator's unpublished parameters, with held-out validation.

    python benchmarks/calibrate_sim.py                 # fit + validation + sensitivity (~10 min)
    python benchmarks/calibrate_sim.py --quick         # fewer repeats and a coarser grid (~3 min)
    python benchmarks/calibrate_sim.py --json calibration.json
    python benchmarks/calibrate_sim.py --no-fit --json reports/simulator/calibration.json
                                                       # the configured values: targets, validation, sensitivity (~2 min)

The paper does not give the obstacles' make-up (infill, burial), their base friction on the sand,
the sand-obstacle drag, the leg's placement relative to the obstacle pair, the leg's stride, a
planted leg's resistance or the robot's centre of mass. Each is identified here within
declared physical bounds (``PARAMS``, with the source of each bound) against the calibration
targets and only those (``TARGETS``): the Fig. 3 fore-aft ratios at 0 and 2 cm (paper text),
the robot's AF, FP and LP fore-aft changes (authors' draft plot data), all read from
``diffusivegrain.reporting.paper_reference()``, and the untouched move the paper's title states
(``UNTOUCHED``: an obstacle the leg does not touch, 60-80 mm up-slope of a gantry-leg excavation
at 20 deg, moves at least 10 mm). Everything under "validation" is measured
afterwards and never enters the fit; Tables 1-3 and Fig. 10 are never looked at.

Simulator ground truth is used throughout: this identifies the simulator, it reports no
pipeline result (those come from the images, ``pipeline/preexperiments.py``). The fitted values
are printed, not written to params.yaml; copying them there is a reviewed, committed step.
"""
from __future__ import annotations

import argparse
import itertools
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from diffusivegrain.capture.protocols import pre_robot, pre_spacing
from diffusivegrain.config import load_params
from diffusivegrain.reporting import paper_reference
from diffusivegrain.rig import ActionCommand, ObstacleSpec, TrialSetup
from diffusivegrain.sim import SimConfig, SimRig
from diffusivegrain.sim.probes import excavate_near
from diffusivegrain.sim.rig import PHYSICS_VERSION
from diffusivegrain.utils.atomic import write_bytes_atomic


ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Param:
    key: str  # sim.<section>.<name>, or pre_spacing.leg_offset_mm
    low: float
    high: float
    grid: tuple[float, ...]
    source: str


PARAMS = (
    Param("sim.obstacle.print_fill", 0.15, 1.0, (0.25, 0.5, 1.0),
          "solid fraction of a 50 mm FDM hemisphere: 2 walls + 15 % infill (slicer defaults, "
          "Prusa/Cura) gives ~0.25; a solid print 1.0"),
    Param("sim.obstacle.embed_mm", 0.0, 8.0, (1.0, 3.0, 6.0),
          "placed on the surface (0) to pressed in by a third of its 25 mm height (8 mm)"),
    Param("sim.sand.obstacle_friction_deg", 24.0, 28.8, (),
          "Coulomb friction of a PLA or granite base on dry glass beads, mu 0.45-0.55 (24.2-28.8 deg); "
          "at least 24 deg, the steepest bed the rig runs (Table 2); the fit also requires obstacles "
          "placed on that bed to rest (placement_moves)"),
    Param("sim.obstacle.rft_n_cm3", 0.02, 0.5, (0.05, 0.15, 0.4),
          "resistive-force coefficient alpha for dry granular media, Li, Zhang & Goldman 2013 "
          "(Science 339, 1408, Fig. 2: loosely to closely packed 0.3 mm glass beads, ~0.05-0.3 N/cm^3); "
          "down to 0.02 for the fluidised flowing layer"),
    Param("pre_spacing.leg_offset_mm", 35.0, 60.0, (40.0, 45.0, 50.0),
          "Fig. 3 (left): the leg excavates just down-slope of the pair; 35 mm: the leg's 30 mm arc "
          "touches the reference's 25 mm footprint; 60 mm: the lone reference no longer moves"),
    Param("sim.robot.stride_mm", 5.0, 94.2, (),
          "forward travel of a rotating C-leg per half turn: 0 (full slip) to pi R = 94.2 mm (rolling "
          "without slip, R = 30 mm)"),
    Param("sim.robot.passive_drag_ratio", 2.0, 20.0, (3.0, 4.0, 5.0, 6.0, 8.0, 12.0),
          "resistance of a planted leg over a rotating, fluidising one; not published for this robot: "
          "2 (a planted leg barely resists more) to 20 (a planted leg is all but anchored)"),
    Param("sim.robot.com_height_mm", 30.0, 80.0, (30.0, 40.0, 55.0, 70.0),
          "centre of mass above the leg contacts: from the leg hubs, where the four servos sit (30 mm, "
          "the C-leg radius), to the top of the 80 mm chassis"),
)

_REF = paper_reference()["fig3"]
_RATIO = {int(g): float(v) for g, v in _REF["fore_aft_ratio"]["by_gap_cm"].items()}
TARGETS = {
    "fore_aft_ratio_0cm": _RATIO[0],
    "fore_aft_ratio_2cm": _RATIO[2],
    "robot_AF_fore_aft_mm": 10.0 * float(_REF["robot_fore_aft_cm"]["AF"]),
    "robot_FP_fore_aft_mm": 10.0 * float(_REF["robot_fore_aft_cm"]["FP"]),
    "robot_LP_fore_aft_mm": 10.0 * float(_REF["robot_fore_aft_cm"]["LP"]),
}
UNTOUCHED = {"slope_deg": 20.0, "leads_mm": (60.0, 80.0), "radius_mm": 25.0, "min_move_mm": 10.0,
             "source": "the paper's title and Sec. 1: the leg's excavation sets off an avalanche that "
                       "repositions rocks it does not touch; the distance is the region where the "
                       "sand fails up-slope of one excavation at 20 deg (the bare excavation in sim_reach.py)"}
TARGETS["untouched_move_mm"] = UNTOUCHED["min_move_mm"]
PLACEMENT_MM = 1.0  # a placed obstacle "rests" when it moves no more than the vision's error
STANCE_ACTIONS = ("FP", "LP")  # calibration; RP, LFE and RFE stay for validation
ROBOT_DRAFT_MM = {a: 10.0 * float(v) for a, v in _REF["robot_fore_aft_cm"].items() if a != "source"}


def sim_config(values: dict) -> SimConfig:
    d: dict = {}
    for key, v in values.items():
        parts = key.split(".")
        if parts[0] == "sim":
            d.setdefault(parts[1], {})[parts[2]] = v
    return SimConfig.from_dict(d)


def spacing_ratios(values: dict, repeats: int, gaps=(0, 2), directions=("fore_aft",), slope=20.0) -> dict:
    """Ground-truth displacement of the reference obstacle relative to the lone one."""
    rig = SimRig(sim_config(values))
    rig.connect()
    p = {"repeats": repeats, "lone_trials": repeats, "gaps_cm": list(gaps), "radius_mm": 25.0,
         "leg_offset_mm": values["pre_spacing.leg_offset_mm"], "directions": list(directions)}
    moved: dict = {}
    for spec in pre_spacing(p, 0, slope):
        rig.reset(spec.setup)
        o0 = rig.ground_truth()["obstacles"][0]
        for cmd in spec.actions:
            rig.execute(cmd)
        o1 = rig.ground_truth()["obstacles"][0]
        key = (spec.labels["direction"], spec.labels["gap_cm"])
        moved.setdefault(key, []).append(math.hypot(o1["x"] - o0["x"], o1["y"] - o0["y"]))
    lone = float(np.mean(moved.pop(("lone", None))))
    out = {"lone_mm": lone}
    for (direction, gap), v in moved.items():
        out[f"{direction}_ratio_{gap:g}cm"] = float(np.mean(v)) / lone if lone > 0 else float("nan")
    return out


def robot_changes(values: dict, trials: int, slope=20.0, actions=None) -> dict:
    """Mean per-action fore-aft, lateral (mm) and heading (deg) change, ground truth."""
    rig = SimRig(sim_config(values))
    rig.connect()
    acc: dict = {}
    for spec in pre_robot({"trials_per_action": trials, "steps": 3}, 0, slope):
        a = spec.labels["action"]
        if actions and a not in actions:
            continue
        rig.reset(spec.setup)
        x0, y0, p0 = rig.ground_truth()["robot"]
        for cmd in spec.actions:
            rig.execute(cmd)
            x1, y1, p1 = rig.ground_truth()["robot"]
            c, s = math.cos(p0), math.sin(p0)
            acc.setdefault(a, []).append(((x1 - x0) * c + (y1 - y0) * s, -(x1 - x0) * s + (y1 - y0) * c,
                                          math.degrees(p1 - p0)))
            x0, y0, p0 = x1, y1, p1
    return {a: {"fore_aft_mm": float(np.mean([v[0] for v in vs])),
                "lateral_mm": float(np.mean([abs(v[1]) for v in vs])),
                "heading_deg": float(np.mean([abs(v[2]) for v in vs]))} for a, vs in acc.items()}


def untouched_move(values: dict, seeds: int) -> dict:
    """A lone hemisphere, one gantry leg ("left") excavating with its hub ``lead`` mm down-slope on
    its axis (``sim_reach.excavate_near``): per lead, the median over the terrains of its move
    before a leg first touched it (its whole move where none did; the avalanche carries an
    obstacle near the pit into the leg's reach), the share of terrains where a leg touched it, and
    the smaller of the medians (the calibrated quantity)."""
    rig = SimRig(sim_config(values))
    rig.connect()
    out: dict = {}
    for lead in UNTOUCHED["leads_mm"]:
        trials = [excavate_near(rig, UNTOUCHED["slope_deg"], 300.0, 330.0, lead, 0.0, 100 + seed,
                                UNTOUCHED["radius_mm"]) for seed in range(seeds)]
        out[f"hub_{lead:g}mm"] = float(np.median([u for _, u, _ in trials]))
        out[f"hub_{lead:g}mm_leg_contact"] = float(np.mean([c for _, _, c in trials]))
    out["untouched_move_mm"] = min(out[f"hub_{lead:g}mm"] for lead in UNTOUCHED["leads_mm"])
    return out


def placement_moves(values: dict, seeds: int = 8, idle_settles: int = 0) -> float:
    """The largest move (mm) of obstacles placed on a groomed 24 deg bed (the steepest of Table 2),
    4 hemispheres or 4 rocks per terrain, over the trial's reset (placement and settling) and
    ``idle_settles`` more settles with nothing done. A placed obstacle must rest there, as the
    paper's rocks do (an admissibility bound, not a target)."""
    rig = SimRig(sim_config(values))
    rig.connect()
    worst = 0.0
    for kind in ("hemisphere", "rock"):
        for seed in range(seeds):
            obs = tuple(ObstacleSpec(150.0 + 100.0 * i, 250.0 + 60.0 * (i % 2), kind, 22.0, 10 * seed + i)
                        for i in range(4))
            rig.reset(TrialSetup("manipulator", 24.0, obs, 0.0, None, seed))
            for _ in range(idle_settles):
                rig.world.settle()
            for o, spec in zip(rig.ground_truth()["obstacles"], obs):
                worst = max(worst, math.hypot(o["x"] - spec.x_mm, o["y"] - spec.y_mm))
    return worst


def fit_friction(values: dict, seeds: int, log) -> tuple[dict, dict]:
    """The untouched move falls as the base friction rises, and obstacles placed on a 24 deg bed
    slide off below some angle. First the smallest angle (bisection, 0.1 deg) at which placed
    obstacles rest (``placement_moves`` <= PLACEMENT_MM): the admissible bound. Then, above it,
    the largest angle whose untouched move still meets the target (the least mobile obstacle the
    title's claim allows); if none does, the admissible bound itself, and the target is not met.
    Returns the values and the untouched-move measurement at the fit."""
    p = next(q for q in PARAMS if q.key == "sim.sand.obstacle_friction_deg")
    target = TARGETS["untouched_move_mm"]
    lo, hi = p.low, p.high
    while hi - lo > 0.1:
        mid = 0.5 * (lo + hi)
        worst = placement_moves({**values, p.key: mid})
        log(f"  friction {mid:.2f} deg: placed obstacles on 24 deg move up to {worst:.1f} mm")
        lo, hi = (lo, mid) if worst <= PLACEMENT_MM else (mid, hi)
    floor = math.ceil(hi * 100.0) / 100.0
    r = untouched_move({**values, p.key: floor}, seeds)
    log(f"  admissible from {floor:.2f} deg: untouched move {r['untouched_move_mm']:.1f} mm")
    if r["untouched_move_mm"] < target:
        log("  the untouched-move target is not met at an admissible angle: the admissible bound is kept")
        return {**values, p.key: floor}, r
    lo, hi, best = floor, p.high, r
    for _ in range(6):
        mid = 0.5 * (lo + hi)
        m = untouched_move({**values, p.key: mid}, seeds)
        log(f"  friction {mid:.2f} deg: untouched move {m['untouched_move_mm']:.1f} mm")
        if m["untouched_move_mm"] >= target:
            lo, best = mid, m
        else:
            hi = mid
    return {**values, p.key: math.floor(lo * 100.0) / 100.0}, best


def spacing_loss(r: dict) -> float:
    return ((r["fore_aft_ratio_0cm"] - TARGETS["fore_aft_ratio_0cm"]) ** 2
            + (r["fore_aft_ratio_2cm"] - TARGETS["fore_aft_ratio_2cm"]) ** 2)


def grid_then_refine(keys: list, start: dict, score, steps: tuple[float, ...], log, describe,
                     admissible=lambda r: True) -> tuple[dict, dict]:
    """Every combination of the ``keys``' grid points, then coordinate steps of ``step`` x a quarter
    of each bound's span, clipped to the bounds. ``score(values) -> (result, loss)``; a result that is
    not ``admissible`` is never kept. Returns the best values and their result."""
    best, best_r, best_loss = None, None, float("inf")
    for combo in itertools.product(*(p.grid for p in keys)):
        values = {**start, **{p.key: v for p, v in zip(keys, combo)}}
        r, loss = score(values)
        log(f"  grid {combo}: {describe(r)}, loss {loss:.4f}")
        if admissible(r) and loss < best_loss:
            best, best_r, best_loss = values, r, loss
    assert best is not None, "no admissible grid point"
    for step in steps:
        for p in keys:
            for sign in (-1, 1):
                v = min(max(best[p.key] + sign * step * (p.high - p.low) / 4, p.low), p.high)
                values = {**best, p.key: v}
                r, loss = score(values)
                if admissible(r) and loss < best_loss:
                    best, best_r, best_loss = values, r, loss
                    log(f"  refine {p.key}={v:.3g}: loss {loss:.4f}")
    return best, best_r


def fit_spacing(start: dict, repeats: int, seeds: int, log) -> tuple[dict, dict]:
    """Grid over the declared grid points, then coordinate refinement inside the bounds; a fit must
    move the lone reference obstacle and keep the untouched move at its target (the make-up sets how
    the flow carries an obstacle as much as the friction does)."""
    def score(v: dict):
        r = {**spacing_ratios(v, repeats), **untouched_move(v, seeds)}
        return r, spacing_loss(r)

    target = TARGETS["untouched_move_mm"]
    return grid_then_refine([p for p in PARAMS if p.grid and not p.key.startswith("sim.robot.")], start, score,
                            (0.5, 0.25), log,
                            lambda r: f"0 cm {r['fore_aft_ratio_0cm']:.2f}, 2 cm {r['fore_aft_ratio_2cm']:.2f}, "
                                      f"lone {r['lone_mm']:.1f} mm, untouched {r['untouched_move_mm']:.1f} mm",
                            admissible=lambda r: r["lone_mm"] > 1.0 and r["untouched_move_mm"] >= target)


def fit_stride(values: dict, trials: int, log) -> tuple[dict, float]:
    """AF fore-aft grows monotonically with the stride: bisection inside the bounds."""
    p = next(q for q in PARAMS if q.key == "sim.robot.stride_mm")
    lo, hi = p.low, p.high
    target = TARGETS["robot_AF_fore_aft_mm"]
    af = float("nan")
    for _ in range(7):
        mid = 0.5 * (lo + hi)
        af = robot_changes({**values, p.key: mid}, trials, actions=("AF",))["AF"]["fore_aft_mm"]
        log(f"  stride {mid:.1f} mm: AF {af:.1f} mm")
        lo, hi = (mid, hi) if af < target else (lo, mid)
    stride = 0.5 * (lo + hi)
    return {**values, p.key: stride}, robot_changes({**values, p.key: stride}, trials, actions=("AF",))["AF"]["fore_aft_mm"]


def stance_loss(r: dict) -> float:
    """Squared log ratios to the FP and LP draft values (both are small, so ratios, not mm)."""
    return sum(math.log(max(r[a]["fore_aft_mm"], 1e-3) / TARGETS[f"robot_{a}_fore_aft_mm"]) ** 2
               for a in STANCE_ACTIONS)


def fit_stance(values: dict, trials: int, log) -> tuple[dict, dict]:
    """Planted-leg resistance and centre-of-mass height -> FP and LP fore-aft: grid, then refinement."""
    def score(v: dict):
        r = robot_changes(v, trials, actions=STANCE_ACTIONS)
        return r, stance_loss(r)

    return grid_then_refine([p for p in PARAMS if p.key in ("sim.robot.passive_drag_ratio", "sim.robot.com_height_mm")],
                            values, score, (0.25, 0.1), log,
                            lambda r: f"FP {r['FP']['fore_aft_mm']:.2f} mm, LP {r['LP']['fore_aft_mm']:.2f} mm")


def terrain_memory(values: dict, histories: int = 5) -> dict:
    """Same obstacle pose and action on different terrain histories (seed and 0-2 earlier
    excavations elsewhere): spread of the obstacle's displacement relative to its mean."""
    rig = SimRig(sim_config(values))
    rig.connect()
    hub_y = 330.0 - values["pre_spacing.leg_offset_mm"]
    moved = []
    for h in range(histories):
        rig.reset(TrialSetup("manipulator", 20.0, (ObstacleSpec(300.0, 330.0),), 0.0, None, 100 + h))
        for k in range(h % 3):  # earlier excavations beside the obstacle's path
            rig.execute(ActionCommand("left", (300.0 + 75.0 + 120.0 * (-1) ** k, hub_y + 40.0 * k), 0.0))
        o0 = rig.ground_truth()["obstacles"][0]
        rig.execute(ActionCommand("left", (300.0 + 75.0, hub_y), 0.0))
        o1 = rig.ground_truth()["obstacles"][0]
        moved.append(math.hypot(o1["x"] - o0["x"], o1["y"] - o0["y"]))
    m = float(np.mean(moved))
    return {"displacements_mm": [round(x, 2) for x in moved], "mean_mm": m,
            "spread_over_mean": float(np.std(moved) / m) if m > 0 else float("nan")}


def sand_checks(cfg: SimConfig | None = None) -> dict:
    """Repose angle of a dropped heap and of a dug pit's faces, idle stability, runout with slope
    (no fitted parameter). ``cfg``: the configured simulator unless given."""
    from diffusivegrain.sim.world import SimWorld

    out: dict = {}
    cfg = cfg or SimConfig()
    w = SimWorld(cfg, 0.0, np.random.default_rng(0))
    X, Y = np.meshgrid((np.arange(w.sand.nx) + 0.5) * w.sand.dx, (np.arange(w.sand.ny) + 0.5) * w.sand.dx)
    w.sand.h[:] = np.clip(60.0 - np.hypot(X - 300, Y - 300), 0, None) * 2.0  # a 120 mm steep cone
    v0 = w.sand.volume_mm3
    w.sand.settle()
    gy, gx = np.gradient(w.sand.h, w.sand.dx)
    flank = (w.sand.h > 3.0) & (w.sand.h < w.sand.h.max() - 3.0)
    out["heap_repose_deg"] = float(np.degrees(np.arctan(np.median(np.hypot(gx, gy)[flank]))))
    out["heap_volume_error_mm3"] = float(w.sand.volume_mm3 - v0)
    # a pit dug by three cuts of the leg, each 8 mm deeper, on a level bed: the angle its faces settle at
    w = SimWorld(cfg, 0.0, np.random.default_rng(1))
    w.groom()
    h0 = w.sand.h.copy()
    for k in range(3):
        w.carve_leg(300, 300, math.pi / 2, cfg.leg.hub_height_mm - 8.0 * k)
    w.settle()
    gy, gx = np.gradient(w.sand.h, w.sand.dx)
    face = np.degrees(np.arctan(np.hypot(gx, gy)))[np.abs(w.sand.h - h0) > 3.0]
    out["pit_face_deg"] = {"median": float(np.median(face)), "p90": float(np.percentile(face, 90)),
                           "pit_depth_mm": float(-(w.sand.h - h0).min())}
    for slope in (16.0, 20.0, 24.0):
        e = excavation(cfg, slope, 250.0)
        out[f"slope_{slope:g}"] = {k: e[k] for k in ("idle_moved_mm3", "disturbed_cm2", "disturbed_rows_mm")}
    return out


def excavation(cfg: SimConfig, slope: float, y_mm: float, disturbed_mm: float = 0.5) -> dict:
    """A groomed bed left idle (5 settles), then one leg excavation with the hub at ``y_mm`` heading
    up-slope: the idle bed's flow, and the area and reach of the change > ``disturbed_mm``."""
    from diffusivegrain.sim.world import SimWorld

    w = SimWorld(cfg, slope, np.random.default_rng(1))
    w.groom()
    h0 = w.sand.h.copy()
    idle = sum(w.sand.settle()[1] for _ in range(5))
    iters0 = w.sand.flow_iterations
    w.carve_leg(300.0, y_mm, math.pi / 2, 10.0)
    w.settle()
    changed = np.abs(w.sand.h - h0) > disturbed_mm
    rows = np.nonzero(changed.any(axis=1))[0]
    low, high = rows.min() * w.sand.dx, (rows.max() + 1) * w.sand.dx
    return {"idle_moved_mm3": float(idle), "disturbed_cm2": float(changed.sum() * w.sand.dx ** 2 / 100.0),
            "disturbed_rows_mm": [float(low), float(rows.max() * w.sand.dx)],
            "down_slope_mm": float(y_mm - low), "up_slope_mm": float(high - y_mm),
            "reaches_a_wall": bool(low <= 0.0 or high >= cfg.tank_mm[1]),
            "flow_iterations": int(w.sand.flow_iterations - iters0)}


def sensitivity(values: dict, repeats: int, trials: int, seeds: int) -> dict:
    """Change of each target for a step of 10 % of each parameter's bounded range."""
    out = {}
    base_s = spacing_ratios(values, repeats)
    base_af = robot_changes(values, trials, actions=("AF",))["AF"]["fore_aft_mm"]
    base_stance = robot_changes(values, trials, actions=STANCE_ACTIONS)
    for p in PARAMS:
        v = min(values[p.key] + 0.1 * (p.high - p.low), p.high)
        if v == values[p.key]:
            v = values[p.key] - 0.1 * (p.high - p.low)
        moved = {**values, p.key: v}
        row = {"step": v - values[p.key]}
        if p.key == "sim.sand.obstacle_friction_deg":
            row["untouched_move_mm"] = (untouched_move(moved, seeds)["untouched_move_mm"]
                                        - untouched_move(values, seeds)["untouched_move_mm"])
        if p.key == "sim.robot.stride_mm":
            row["robot_AF_fore_aft_mm"] = robot_changes(moved, trials, actions=("AF",))["AF"]["fore_aft_mm"] - base_af
        elif p.key.startswith("sim.robot."):
            r = robot_changes(moved, trials, actions=STANCE_ACTIONS)
            for a in STANCE_ACTIONS:
                row[f"robot_{a}_fore_aft_mm"] = r[a]["fore_aft_mm"] - base_stance[a]["fore_aft_mm"]
        else:
            r = spacing_ratios(moved, repeats)
            row["fore_aft_ratio_0cm"] = r["fore_aft_ratio_0cm"] - base_s["fore_aft_ratio_0cm"]
            row["fore_aft_ratio_2cm"] = r["fore_aft_ratio_2cm"] - base_s["fore_aft_ratio_2cm"]
        out[p.key] = row
    return out


def configured_values() -> dict:
    """The identified parameters as configured (``PARAMS``' keys), the fit's starting point."""
    cfg = SimConfig()
    return {"sim.sand.obstacle_friction_deg": cfg.sand.obstacle_friction_deg,
            "sim.obstacle.print_fill": cfg.obstacle.print_fill, "sim.obstacle.embed_mm": cfg.obstacle.embed_mm,
            "sim.obstacle.rft_n_cm3": cfg.obstacle.rft_n_cm3, "pre_spacing.leg_offset_mm": float(
                load_params(ROOT / "params.yaml")["capture"]["protocols"]["pre_spacing"]["leg_offset_mm"]),
            "sim.robot.stride_mm": cfg.robot.stride_mm,
            "sim.robot.passive_drag_ratio": cfg.robot.passive_drag_ratio,
            "sim.robot.com_height_mm": cfg.robot.com_height_mm}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true",
                    help="2 repeats per cell, 2 robot trials per action, 2 terrains per untouched-move lead")
    ap.add_argument("--json", help="also write the report here")
    ap.add_argument("--no-fit", action="store_true",
                    help="evaluate the configured values (params.yaml's sim section) instead of fitting them")
    args = ap.parse_args()
    repeats, trials, seeds = (2, 2, 2) if args.quick else (3, 3, 4)
    t0 = time.perf_counter()
    log = print
    start = configured_values()
    log("# Simulator calibration (SIMULATED; ground truth)")
    if args.no_fit:
        log("\n## The configured values, not fitted")
        fitted = start
        fit_r = spacing_ratios(fitted, repeats)
        untouched = untouched_move(fitted, seeds)
        af = robot_changes(fitted, trials, actions=("AF",))["AF"]["fore_aft_mm"]
        stance = robot_changes(fitted, trials, actions=STANCE_ACTIONS)
    else:
        log("\n## Fit: base friction -> untouched move 60-80 mm up-slope of an excavation at 20 deg")
        fitted, untouched = fit_friction(start, seeds, log)
        log("\n## Fit: obstacle mechanics and leg placement -> Fig. 3 fore-aft ratios at 0 and 2 cm")
        fitted, fit_r = fit_spacing(fitted, repeats, seeds, log)
        log("\n## Refit: base friction -> untouched move, at the fitted obstacle mechanics")
        fitted, untouched = fit_friction(fitted, seeds, log)
        log("\n## Fit: stride -> robot AF fore-aft")
        fitted, af = fit_stride(fitted, trials, log)
        log("\n## Fit: planted-leg resistance and centre of mass -> robot FP and LP fore-aft")
        fitted, stance = fit_stance(fitted, trials, log)
        log("\n## Refit: stride -> robot AF fore-aft, at the fitted stance")
        fitted, af = fit_stride(fitted, trials, log)
    report: dict = {"source": "SIMULATED ground truth (benchmarks/calibrate_sim.py)", "physics_version": PHYSICS_VERSION,
                    "values": "configured (params.yaml)" if args.no_fit else "fitted",
                    "parameters": {p.key: {"value": fitted[p.key], "bounds": [p.low, p.high], "source": p.source}
                                   for p in PARAMS},
                    "calibration": {"fore_aft_ratio_0cm": [fit_r["fore_aft_ratio_0cm"], TARGETS["fore_aft_ratio_0cm"]],
                                    "fore_aft_ratio_2cm": [fit_r["fore_aft_ratio_2cm"], TARGETS["fore_aft_ratio_2cm"]],
                                    "untouched_move_mm": [untouched["untouched_move_mm"], TARGETS["untouched_move_mm"]],
                                    "untouched_move_by_hub_mm": {k: v for k, v in untouched.items() if k.startswith("hub_")},
                                    "robot_AF_fore_aft_mm": [af, TARGETS["robot_AF_fore_aft_mm"]],
                                    **{f"robot_{a}_fore_aft_mm": [stance[a]["fore_aft_mm"], TARGETS[f"robot_{a}_fore_aft_mm"]]
                                       for a in STANCE_ACTIONS}}}
    log("\n## Validation (never fitted)")
    val: dict = {}
    val["spacing"] = spacing_ratios(fitted, repeats, gaps=(0, 2, 4, 8), directions=("fore_aft", "lateral"))
    for lead in (fitted["pre_spacing.leg_offset_mm"] - 5.0, fitted["pre_spacing.leg_offset_mm"] + 5.0):
        val[f"spacing_leg_offset_{lead:g}mm"] = spacing_ratios({**fitted, "pre_spacing.leg_offset_mm": lead},
                                                               repeats, gaps=(0, 2, 4, 8))
    val["robot_20deg"] = robot_changes(fitted, trials)
    val["robot_vs_draft_mm"] = {a: [val["robot_20deg"][a]["fore_aft_mm"], ROBOT_DRAFT_MM[a]] for a in ROBOT_DRAFT_MM}
    val["AF_fore_aft_by_slope_mm"] = {s: robot_changes(fitted, trials, slope=s, actions=("AF",))["AF"]["fore_aft_mm"]
                                      for s in (16.0, 20.0, 24.0)}
    val["terrain_memory"] = terrain_memory(fitted)
    val["placed_on_24deg_max_move_mm"] = {"placement": placement_moves(fitted),
                                          "placement_and_3_idle_settles": placement_moves(fitted, idle_settles=3)}
    val["sand"] = sand_checks()
    report["validation"] = val
    log("\n## Sensitivity (change of each target per 10 % of the parameter's range)")
    report["sensitivity"] = sensitivity(fitted, repeats, trials, seeds)
    report["seconds"] = time.perf_counter() - t0
    log(json.dumps(report, indent=1, default=float))
    if args.json:
        write_bytes_atomic(args.json, (json.dumps(report, indent=1, default=float) + "\n").encode())


if __name__ == "__main__":
    main()
