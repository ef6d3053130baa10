"""Task feasibility: the upper bound (the simulator as world model) and the random floor on the policy trials.

The task geometry (``policy.geometry``, thresholds, step limits) is chosen on these two rows only,
never on a learned method's results. For each Table 1 task (at ``policy.slope_deg``) and each Table 2
slope, the policy stage's trials (same seeds and setups) run with the upper bound's planner
(``planning``: the same search, costs and limits as DiffusiveGRAIN) and with random actions, are
scored from their images as the stage scores them, and the success rates are printed with Wilson
95 % intervals, the stop reasons and the upper bound's planning seconds per real step.

    python benchmarks/task_feasibility.py                          # the params' trial counts
    python benchmarks/task_feasibility.py --trials 4 --rows simulator --tasks manipulation
    python benchmarks/task_feasibility.py --policy '{"geometry": {"manipulation": {"above_line_mm": [30, 80]}}}'

``--policy`` (JSON) is merged over ``params: policy`` and checked by the params schema, so a new
geometry can be tried without editing the params files. Rollouts are raw trials under
``--rollouts/<settings>/<row>``, ``<settings>`` the digest of the settings that decide a reference
trial (``tasks.feasibility.settings_digest``: the merged ``policy`` and ``planning`` params, the
simulator's physics version and the pose reader's settings): a trial's id covers its setup, not its
step limits, search or image reading, so a trial is reused only when it was recorded under the same
settings. ``--out`` keeps every trial's record as well, and the policy stage shows the upper bound's
records as rows of Tables 1 and 2 while the digest matches its own settings
(``policy.upper_bound_records``). Goals (README "Policy tasks"):
upper bound >= 80 % per Table 1 task and >= 60 % per Table 2 slope, floor <= 10 %.

Set OMP_NUM_THREADS=1 on a shared machine.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

from diffusivegrain.config import load_params, validate_section
from diffusivegrain.planning import CostWeights
from diffusivegrain.rig.factory import rig_from_params
from diffusivegrain.tasks.definitions import TASKS
from diffusivegrain.tasks.feasibility import settings_digest
from diffusivegrain.tasks.policy import limits_factory, planner_factory
from diffusivegrain.tasks.rollouts import run_rollouts
from diffusivegrain.tasks.scoring import score_rollout
from diffusivegrain.tasks.tables import summarise
from diffusivegrain.tasks.trials import policy_trials
from diffusivegrain.sim.rig import PHYSICS_VERSION
from diffusivegrain.utils.atomic import write_bytes_atomic

GOALS = {"simulator": (">=", {"table1": 0.8, "table2": 0.6}), "random": ("<=", {"table1": 0.1, "table2": 0.1})}


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(base.get(k) or {}, v) if isinstance(v, dict) and isinstance(base.get(k), dict) else v
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--policy", default="{}", help="JSON merged over params: policy (e.g. a new geometry)")
    ap.add_argument("--trials", type=int, default=None, help="per task and slope (default: the params' counts)")
    ap.add_argument("--rows", nargs="+", default=["simulator", "random"], choices=["simulator", "random"])
    ap.add_argument("--tasks", nargs="*", default=list(TASKS), choices=list(TASKS), help="Table 1 tasks (none: skip Table 1)")
    ap.add_argument("--slopes", type=float, nargs="*", default=None, help="Table 2 slopes (default: the params'; "
                                                                            "none: skip Table 2)")
    ap.add_argument("--rollouts", default="benchmarks/out/feasibility")
    ap.add_argument("--shard", default="0/1", metavar="I/N",
                    help="run only the trials whose index is I modulo N (one process per core; a later run "
                         "without --shard reuses their rollouts and reports all)")
    ap.add_argument("--out", default=None, help="also write the figures to OUT.json and OUT.md")
    args = ap.parse_args()
    params = load_params(args.params)
    p = _merge(params["policy"], json.loads(args.policy))
    validate_section("policy", p)
    pl = params["planning"]
    weights = CostWeights.from_params(pl["costs"])
    limits = limits_factory(p)
    slopes = p["ood"]["slopes_deg"] if args.slopes is None else args.slopes
    cells = [("table1", task, float(p["slope_deg"]), "hemisphere", task, int(args.trials or p["trials"][task]))
             for task in args.tasks]
    cells += [("table2", "loco_manipulation", float(s), p["ood"].get("obstacle_kind", "rock"), f"ood_{s:g}deg",
               int(args.trials or p["ood"]["trials"])) for s in slopes]
    print(f"planner: {pl['mode']} (horizon {pl['horizon']}, gamma {pl['gamma']}, beam {pl.get('beam_width')}); "
          f"geometry: {json.dumps(p.get('geometry', {}))}", flush=True)
    shard, shards = (int(v) for v in args.shard.split("/"))
    if not 0 <= shard < shards:
        raise SystemExit(f"--shard {args.shard}: need 0 <= I < N")
    settings = settings_digest(p, pl, params.get("sim"))  # the physics and the pose reader decide a rollout too
    print(f"rollouts: {Path(args.rollouts) / settings}", flush=True)
    results = []
    with rig_from_params({**params, "rig": {**params["rig"], "type": "sim"}}) as rig:
        for table, task, slope, kind, protocol, n in cells:
            trials = {row: [pt for pt in policy_trials(task, n, p["seed"], slope, row, p, weights, kind,
                                                       protocol=protocol) if pt.spec.index % shards == shard]
                      for row in args.rows}
            for row in args.rows:
                t0 = time.perf_counter()
                paths = run_rollouts(rig, trials[row], planner_factory(row, None, pl), limits,
                                     Path(args.rollouts) / settings / row, progress=False, desc=f"{protocol} {row}")
                recs = [score_rollout(q, weights, limits(pt.task.kind), float(p["line_tolerance_mm"]))
                        for q, pt in zip(paths, trials[row])]
                s = summarise(recs)
                secs = [x for r in recs for x in r["plan_seconds"]]
                op, goal = GOALS[row][0], GOALS[row][1][table]
                met = s["success"] >= goal if op == ">=" else s["success"] <= goal
                res = {"table": table, "task": task, "slope_deg": slope, "row": row, "trials": s["trials"],
                       "successes": s["successes"], "success": s["success"], "wilson95": [s["success_lo"], s["success_hi"]],
                       "goal": f"{op} {goal:.0%}", "goal_met": bool(met), "mae_cm": s["mae_cm"],
                       "stop_reasons": {k: v for k, v in s["stop_reasons"].items() if v},
                       "plan_seconds_per_step_median": statistics.median(secs) if secs else None,
                       "wall_seconds": time.perf_counter() - t0, "records": recs}
                results.append(res)
                print(json.dumps({k: v for k, v in res.items() if k != "records"}), flush=True)
    print()
    print(f"{'cell':<32} {'row':<10} {'success':>8} {'Wilson 95 %':>14} {'goal':>7} {'met':>4} {'plan s/step':>11}  stops")
    for r in results:
        cell = f"{r['table']} {r['task']} {r['slope_deg']:g} deg"
        ps = r["plan_seconds_per_step_median"]
        print(f"{cell:<32} {r['row']:<10} {r['successes']:>3}/{r['trials']:<4} "
              f"[{100 * r['wilson95'][0]:3.0f}, {100 * r['wilson95'][1]:3.0f}] % {r['goal']:>7} "
              f"{'yes' if r['goal_met'] else 'NO':>4} {('%.2f' % ps) if ps is not None else '-':>11}  "
              f"{', '.join(f'{k} {v}' for k, v in r['stop_reasons'].items())}")
    if args.out:
        out = Path(args.out)
        doc = {"command": " ".join(["python", "benchmarks/task_feasibility.py", *sys.argv[1:]]),
               "physics_version": PHYSICS_VERSION, "settings": settings, "policy": p, "planning": pl,
               "results": results}
        write_bytes_atomic(out.with_suffix(".json"), json.dumps(doc, indent=1, default=float).encode())
        write_bytes_atomic(out.with_suffix(".md"), markdown(doc).encode())
    return 0


def markdown(doc: dict) -> str:
    """The feasibility figures as a page: one row per table, task, slope and reference row."""
    lines = ["# Task feasibility: the upper bound and the random floor", "",
             "SIMULATED: the simulator as its own world model (the upper bound, a perfect model, never a "
             "method) and uniformly random actions (the floor), on the policy stage's trials, scored from "
             "the images as the stage scores them. Success with a Wilson 95 % interval. Simulator physics "
             f"version {doc['physics_version']}.", "",
             f"`{doc['command']}`", "",
             "| table | task | slope | row | success | Wilson 95 % | goal | met | MAE, cm | plan s/step | stops |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in doc["results"]:
        ps = r["plan_seconds_per_step_median"]
        lines.append(f"| {r['table']} | {r['task']} | {r['slope_deg']:g} deg | "
                     f"{'upper bound' if r['row'] == 'simulator' else 'floor'} | {r['successes']}/{r['trials']} | "
                     f"[{100 * r['wilson95'][0]:.0f}, {100 * r['wilson95'][1]:.0f}] % | {r['goal']} | "
                     f"{'yes' if r['goal_met'] else 'no'} | {r['mae_cm']:.2f} | {'-' if ps is None else f'{ps:.2f}'} | "
                     f"{', '.join(f'{k} {v}' for k, v in r['stop_reasons'].items())} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
