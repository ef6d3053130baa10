"""Planner benchmark: exhaustive (the paper's 6^4 tree) against beam search, same world model and sampler.

On recorded states (settled frames of captured robot trials, read by vision like the closed loop),
for a loco-manipulation task placed relative to each state's robot: seconds per real step
(observation with vision + planning, the simulator's step excluded; CPU seconds of one thread, which
a shared machine does not inflate, and wall seconds), world-model system steps and
U-Net evaluations per real step, first-action agreement with exhaustive search and cost regret
(exhaustive's best cost under the beam's first action minus its best cost). Also the paper-size
exhaustive step cost in FLOPs (torch's FLOP counter on the paper's U-Nets at 400 px) and its
projected time on one H100.

    python benchmarks/bench_planner.py --model models/default/worldmodels/diffusivegrain.pt --raw raw/default --states 20
    python benchmarks/bench_planner.py --untrained --states 2          # timing only: random weights
    python benchmarks/bench_planner.py --model models/default/worldmodels/diffusivegrain.pt --closed-loop locomotion \
        --trials 3 --rollouts benchmarks/out/rollouts        # success of each search on the same trials

``--lockstep N`` times the policy stage's batching: the first N trials of ``--task`` (Table 1's seeds
and setups, ``--steps`` real steps each) on the simulated rig, once one trial at a time and once all N
in lockstep (one world-model call per tree level for all live trials), with the same model and
planner; it prints world-model seconds per real step (wall, and CPU of the calling thread: a
shared machine inflates wall time), wall and process CPU seconds per real step and world-model
calls, side by side, and checks that both runs chose the same actions:

    python benchmarks/bench_planner.py --untrained --lockstep 8 --steps 3      # timing: random weights

``--closed-loop TASK`` runs the policy stage's first ``--trials`` trials of TASK (the same seeds and
setups as Table 1) on the simulated rig, once with exhaustive search and once per beam width, and
scores each rollout from its images as the policy stage does. Rollouts are raw trials under
``--rollouts/<search>/``; a trial already recorded there is reused.

Set OMP_NUM_THREADS=1 on a shared machine; figures are medians.
"""
from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np
import torch

from diffusivegrain.config import load_params
from diffusivegrain.planning import CostWeights, TreeSearch
from diffusivegrain.raw import RawTrial, iter_trials
from diffusivegrain.rig.base import DepthFrame
from diffusivegrain.tasks.closed_loop import Observer
from diffusivegrain.tasks.definitions import Task

H100_BF16_DENSE_FLOPS = 989e12  # NVIDIA H100 SXM datasheet, dense BF16 tensor-core peak
ASSUMED_UTILISATION = 0.3  # sustained fraction of peak for small-batch conv U-Nets (an assumption)


def unet_evals_per_step(num_inference_steps: int) -> int:
    """One DiffusiveGRAIN system step: f_r once, f_e once per sampler step."""
    return 1 + num_inference_steps


def untrained_diffusivegrain(params: dict, **options):
    """The params' size architecture with random weights: timing only."""
    from diffusivegrain.datasets.action_image import ActionImageSpec
    from diffusivegrain.geometry import ACTION_IDS
    from diffusivegrain.predictors import Normalizer
    from diffusivegrain.predictors.model_file import build_predictor
    from diffusivegrain.worldmodels import DiffusiveGRAIN, InputSpec

    res = int(params["convert"]["resolution"])
    spec = InputSpec.from_dict({"resolution": [res, res], "mm_per_px": 600.0 / res, "tank_mm": [600.0, 600.0],
                                "action_image": ActionImageSpec().to_dict(), "action_ids": ACTION_IDS})
    conv = params["convert"]
    norm = lambda sec: Normalizer.from_dict({"state_range_mm": conv["state_range_mm"],  # noqa: E731
                                             "delta_range_mm": conv["delta_range_mm"], **sec.get("normalizer", {})})
    te, tr = params["train_env"], params["train_robot"]
    env = build_predictor({"unet": dict(te["unet"]), "diffusion": dict(te["diffusion"])}, "env", norm(te))
    robot = build_predictor({"unet": dict(tr["unet"]), "loss": tr.get("loss", "mse")}, "robot", norm(tr))
    return DiffusiveGRAIN(env, robot, spec, {}, **options)


def recorded_states(raw: Path, n: int, grid) -> list:
    """Settled frames of captured robot trials (experiment protocol first) with the robot visible."""
    out = []
    for proto in ("experiment", "robot"):
        for trial in iter_trials(raw, proto):
            for st in trial.steps:
                obs = Observer(grid)
                i = st["frame_after"]
                s = obs(DepthFrame(trial.frame(i), 0.0, i), trial.calibration)
                if s.robot is not None:
                    out.append(s)
                    break
            if len(out) >= n:
                return out
    return out


def task_for(state, weights: CostWeights) -> Task:
    """Loco-manipulation relative to the robot: target 8 cm right and 4 cm up-slope, line 9 cm up-slope."""
    x, y, _ = state.robot
    return Task("loco_manipulation", weights, (x + 80.0, y + 40.0), 30.0, y + 90.0)


def paper_step_flops() -> dict:
    from torch.utils.flop_counter import FlopCounterMode

    from diffusivegrain.predictors import UNet, paper_env_unet, paper_robot_unet

    res = 400
    out = {}
    for name, cfg, ch in (("f_e", paper_env_unet(), 5), ("f_r", paper_robot_unet(), 4)):
        net = UNet(cfg).eval()
        x = torch.zeros(1, ch, res, res)
        with torch.no_grad(), FlopCounterMode(display=False) as fc:
            net(x, torch.zeros(1, dtype=torch.long)) if cfg.time_emb_dim else net(x)
        out[name] = fc.get_total_flops()
    steps = 6 + 36 + 216 + 1296
    total = steps * (150 * out["f_e"] + out["f_r"])
    return {"f_e_flops_per_eval": out["f_e"], "f_r_flops_per_eval": out["f_r"], "system_steps": steps,
            "unet_evals": steps * 151, "flops_per_real_step": total,
            "h100_seconds_at_assumed_utilisation": total / (H100_BF16_DENSE_FLOPS * ASSUMED_UTILISATION),
            "h100_seconds_at_peak": total / H100_BF16_DENSE_FLOPS, "assumed_utilisation": ASSUMED_UTILISATION}


def closed_loop(params: dict, model, model_file: str, task: str, n: int, beam_widths: list[int],
                rollouts: Path, exhaustive: bool = True) -> dict:
    """Policy-stage trials of ``task`` with each search: success, MAE and planning seconds per step."""
    from diffusivegrain.rig.factory import rig_from_params
    from diffusivegrain.tasks.policy import file_digest, limits_factory, planner_factory
    from diffusivegrain.tasks.rollouts import run_rollouts
    from diffusivegrain.tasks.scoring import score_rollout
    from diffusivegrain.tasks.trials import policy_trials

    p, pl = params["policy"], params["planning"]
    weights = CostWeights.from_params(pl["costs"])
    limits = limits_factory(p)
    trials = policy_trials(task, n, p["seed"], float(p["slope_deg"]), "DiffusiveGRAIN", p, weights,
                           model_digest=file_digest(model_file))
    searches = ([("exhaustive", {"mode": "exhaustive"})] if exhaustive else []) + [
        (f"beam{K}", {"mode": "beam", "beam_width": K}) for K in beam_widths]
    out = {}
    with rig_from_params({**params, "rig": {**params["rig"], "type": "sim"}}) as rig:
        for name, mode in searches:
            paths = run_rollouts(rig, trials, planner_factory("DiffusiveGRAIN", model, {**pl, **mode}), limits,
                                 rollouts / name, model.input_spec.grid, desc=f"{task} {name}")
            recs = [score_rollout(q, weights, limits(pt.task.kind), float(p["line_tolerance_mm"]))
                    for q, pt in zip(paths, trials)]
            secs = [s for r in recs for s in r["plan_seconds"]]
            out[name] = {"trials": [{k: r[k] for k in ("index", "success", "mae_cm", "gt_mae_cm", "steps", "failure",
                                                       "final_cost")} for r in recs],
                         "successes": sum(bool(r["success"]) for r in recs), "n": len(recs),
                         "median_plan_wall_seconds": statistics.median(secs) if secs else None}
            print(json.dumps({name: out[name]}), flush=True)
    return out


class TimedModel:
    """A world model that sums the seconds and counts the calls of its ``step``."""

    def __init__(self, model):
        self.model, self.seconds, self.cpu_seconds, self.calls = model, 0.0, 0.0, 0
        self.input_spec, self.uses_images = model.input_spec, model.uses_images

    def step(self, states, actions):
        t0, c0 = time.perf_counter(), time.thread_time()
        out = self.model.step(states, actions)
        self.seconds += time.perf_counter() - t0
        self.cpu_seconds += time.thread_time() - c0
        self.calls += 1
        return out


def lockstep_benchmark(params: dict, model, task: str, n: int, steps: int, rollouts: Path) -> dict:
    """The first ``n`` trials of ``task``, ``steps`` real steps each: one at a time, then in lockstep."""
    import shutil

    from diffusivegrain.rig.factory import rig_from_params
    from diffusivegrain.tasks.closed_loop import Limits
    from diffusivegrain.tasks.policy import planner_factory
    from diffusivegrain.tasks.rollouts import run_rollouts
    from diffusivegrain.tasks.trials import policy_trials

    p, pl = params["policy"], params["planning"]
    weights = CostWeights.from_params(pl["costs"])
    limits = Limits.from_params({**p, "max_steps": {**p["max_steps"], task: steps}}, task)
    trials = policy_trials(task, n, p["seed"], float(p["slope_deg"]), "bench", p, weights)
    out, actions = {}, {}
    with rig_from_params({**params, "rig": {**params["rig"], "type": "sim"}}) as rig:
        for name, group in (("one_at_a_time", 1), (f"lockstep_{n}", n)):
            timed = TimedModel(model)
            folder = rollouts / name
            shutil.rmtree(folder, ignore_errors=True)  # time every trial afresh
            t0, c0 = time.perf_counter(), time.process_time()
            paths = run_rollouts(rig, trials, planner_factory("DiffusiveGRAIN", timed, pl), lambda k: limits, folder,
                                 model.input_spec.grid, progress=False, lockstep=group, lockstep_model=timed,
                                 batch_size=int(pl.get("batch_size", 256)))
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            real = [[st["action"] for st in RawTrial(q).steps] for q in paths]
            actions[name] = real
            k = sum(map(len, real))
            out[name] = {"trials": n, "real_steps": k, "world_model_calls": timed.calls,
                         "world_model_seconds_per_real_step": timed.seconds / max(k, 1),
                         "world_model_cpu_seconds_per_real_step": timed.cpu_seconds / max(k, 1),
                         "process_cpu_seconds_per_real_step": cpu / max(k, 1),
                         "wall_seconds_per_real_step": wall / max(k, 1), "wall_seconds": wall}
            print(json.dumps({name: out[name]}), flush=True)
    a, b = out["one_at_a_time"], out[f"lockstep_{n}"]
    out["same_actions"] = actions["one_at_a_time"] == actions[f"lockstep_{n}"]
    out["speedup_world_model"] = a["world_model_seconds_per_real_step"] / max(b["world_model_seconds_per_real_step"], 1e-12)
    out["speedup_wall"] = a["wall_seconds_per_real_step"] / max(b["wall_seconds_per_real_step"], 1e-12)
    print(f"\n{'per real step':<34} {'one at a time':>14} {f'lockstep {n}':>12} {'ratio':>7}")
    for key, label in (("world_model_seconds_per_real_step", "world-model wall seconds"),
                       ("world_model_cpu_seconds_per_real_step", "world-model CPU seconds"),
                       ("wall_seconds_per_real_step", "wall seconds (incl. simulator)"),
                       ("process_cpu_seconds_per_real_step", "CPU seconds (incl. simulator)")):
        print(f"{label:<34} {a[key]:>14.3f} {b[key]:>12.3f} {a[key] / max(b[key], 1e-12):>6.2f}x")
    print(f"{'world-model calls (all trials)':<34} {a['world_model_calls']:>14} {b['world_model_calls']:>12}")
    print(f"same actions in both runs: {out['same_actions']}")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--params", default="params.yaml")
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--model", help="world-model file (DiffusiveGRAIN)")
    g.add_argument("--untrained", action="store_true", help="random weights of the size's architecture (timing)")
    ap.add_argument("--raw", default="raw/default", help="captured raw trials to take states from")
    ap.add_argument("--states", type=int, default=20)
    ap.add_argument("--first", type=int, default=0, help="skip this many recorded states (split a run over processes)")
    ap.add_argument("--beam-widths", type=int, nargs="+", default=[3])
    ap.add_argument("--num-inference-steps", type=int, default=None, help="f_e sampler steps (both searches)")
    ap.add_argument("--no-exhaustive", action="store_true")
    ap.add_argument("--paper-flops", action="store_true")
    ap.add_argument("--out", default=None, help="also write the figures here (JSON)")
    ap.add_argument("--closed-loop", default=None, metavar="TASK",
                    help="instead: policy trials of TASK (manipulation | locomotion | loco_manipulation)")
    ap.add_argument("--trials", type=int, default=3, help="with --closed-loop: the first N trials of the task")
    ap.add_argument("--rollouts", default="benchmarks/out/rollouts", help="with --closed-loop: raw trials go here")
    ap.add_argument("--lockstep", type=int, default=None, metavar="N",
                    help="instead: N trials one at a time and in lockstep, planning seconds per real step")
    ap.add_argument("--task", default="loco_manipulation", help="with --lockstep: the task whose trials run")
    ap.add_argument("--steps", type=int, default=3, help="with --lockstep: real steps per trial")
    args = ap.parse_args()
    torch.set_num_threads(1)
    params = load_params(args.params)
    pl = params["planning"]
    sampler = dict(pl.get("sampler", {}))
    if args.num_inference_steps:
        sampler["num_inference_steps"] = args.num_inference_steps
    opts = {**params.get("worldmodel", {}), **sampler}
    if args.untrained:
        model = untrained_diffusivegrain(params, **opts)
    else:
        from diffusivegrain.worldmodels import load_world_model
        model = load_world_model(args.model, **opts)
    grid = model.input_spec.grid
    if args.lockstep:
        res = lockstep_benchmark(params, model, args.task, args.lockstep, args.steps, Path(args.rollouts) / "lockstep")
        if args.out:
            Path(args.out).write_text(json.dumps({"lockstep": res, "sampler": sampler}, indent=1, default=float))
        return 0
    if args.closed_loop:
        if args.untrained:
            raise SystemExit("bench_planner: --closed-loop needs --model (a trained world model)")
        res = closed_loop(params, model, args.model, args.closed_loop, args.trials, args.beam_widths,
                          Path(args.rollouts), not args.no_exhaustive)
        if args.out:
            Path(args.out).write_text(json.dumps({"closed_loop": args.closed_loop, "sampler": sampler, **res},
                                                 indent=1, default=float))
        return 0
    weights = CostWeights.from_params(pl["costs"])
    states = recorded_states(Path(args.raw), args.first + args.states, grid)[args.first:]
    print(f"{len(states)} recorded states from {args.raw}; sampler {sampler}")
    per_eval = unet_evals_per_step(int(sampler["num_inference_steps"]))
    rows = []
    for k, s in enumerate(states):
        task = task_for(s, weights)
        t0 = time.perf_counter()
        row = {"state": args.first + k}
        if not args.no_exhaustive:
            c0 = time.process_time()
            ex = TreeSearch(model, task.cost, pl["horizon"], pl["gamma"], None, pl["batch_size"]).plan(s)
            row["exhaustive"] = {"action": ex.action, "cost": ex.cost, "seconds": ex.seconds,
                                 "cpu_seconds": time.process_time() - c0,
                                 "model_steps": ex.model_steps, "first_costs": ex.first_costs}
        for K in args.beam_widths:
            c0 = time.process_time()
            b = TreeSearch(model, task.cost, pl["horizon"], pl["gamma"], K, pl["batch_size"]).plan(s)
            r = {"action": b.action, "cost": b.cost, "seconds": b.seconds, "cpu_seconds": time.process_time() - c0,
                 "model_steps": b.model_steps}
            if "exhaustive" in row:
                ex = row["exhaustive"]
                r["agree"] = b.action == ex["action"]
                r["regret"] = ex["first_costs"][b.action] - ex["cost"]
                r["regret_rel"] = r["regret"] / max(abs(ex["cost"]), 1e-9)
            row[f"beam{K}"] = r
        row["wall"] = time.perf_counter() - t0
        rows.append(row)
        print(json.dumps({k2: (v if not isinstance(v, dict) else {a: b for a, b in v.items() if a != "first_costs"})
                          for k2, v in row.items()}), flush=True)
    # vision per observation (part of every real step)
    trial = next(iter_trials(Path(args.raw), "experiment"))
    i = trial.steps[0]["frame_after"]
    frame = DepthFrame(trial.frame(i), 0.0, i)
    vt = []
    for _ in range(5):
        t0 = time.process_time()
        Observer(grid)(frame, trial.calibration)
        vt.append(time.process_time() - t0)
    vision_s = statistics.median(vt)
    summary = {"states": len(rows), "sampler": sampler, "vision_cpu_seconds": vision_s,
               "unet_evals_per_system_step": per_eval}
    for key in (["exhaustive"] if not args.no_exhaustive else []) + [f"beam{K}" for K in args.beam_widths]:
        sec = [r[key]["seconds"] for r in rows]
        cpu = [r[key]["cpu_seconds"] for r in rows]
        steps = rows[0][key]["model_steps"] if rows else 0
        summary[key] = {"median_cpu_seconds_per_real_step": statistics.median(cpu) + vision_s if cpu else None,
                        "median_plan_wall_seconds": statistics.median(sec) if sec else None,
                        "median_plan_cpu_seconds_1_thread": statistics.median(cpu) if cpu else None,
                        "model_steps_per_real_step": steps, "unet_evals_per_real_step": steps * per_eval}
        if key != "exhaustive" and not args.no_exhaustive:
            summary[key].update({
                "first_action_agreement": float(np.mean([r[key]["agree"] for r in rows])),
                "median_regret": statistics.median([r[key]["regret"] for r in rows]),
                "mean_regret": float(np.mean([r[key]["regret"] for r in rows])),
                "median_regret_rel": statistics.median([r[key]["regret_rel"] for r in rows])})
        summary[key]["fewer_unet_evals_than_exhaustive_ddpm150"] = (
            (6 + 36 + 216 + 1296) * 151 / max(summary[key]["unet_evals_per_real_step"], 1))
    if args.paper_flops:
        summary["paper_exhaustive_ddpm150"] = paper_step_flops()
    print(json.dumps(summary, indent=1))
    if args.out:
        Path(args.out).write_text(json.dumps({"summary": summary, "rows": rows}, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
