"""Deploy: one task in closed loop on ``rig.type`` with the trained world model.

    python -m diffusivegrain.deploy                      # params.deploy on rig.type (default: the simulator)
    python -m diffusivegrain.deploy --rig real           # the physical rig (rig.real): a person runs it
    python -m diffusivegrain.deploy --rig sim            # the dvc stage

The task is one of the policy's seeded initial conditions (``deploy.task``, ``deploy.index``); the
method is ``deploy.method`` (DiffusiveGRAIN plans with ``planning``; GRAIN greedily).

Safety:
- the robot's centre, read from the images, must stay inside ``deploy.workspace_mm``;
- at most ``deploy.max_steps`` actions;
- a flip, stall or leaving the tank read from the images, or a flip / servo stall / out-of-tank
  event reported by the rig, stops the run;
- Ctrl-C or SIGTERM halts and limps every servo and feed-holds the gantry (the rig's ``safe_stop``
  on any exception inside a device call, and the rig's context exit); the frames so far are kept
  as an incomplete trial (``.incomplete/``);
- on the real rig the operator confirms the start (typing ``yes``) and is asked before every
  step; ``q`` there stops the run between steps.
Each run is recorded in the raw trial format under ``deploy.out_dir/<UTC time>/<task>/`` (an interrupted run in ``.incomplete/`` there)
and summarised in one MLflow run.
"""
from __future__ import annotations

import contextlib
import dataclasses
import signal
import sys
import time
from pathlib import Path
from typing import Callable

from .capture.runner import capture_trial
from .planning import CostWeights
from .rig.base import Rig
from .rig.errors import OperatorAbort
from .tasks.closed_loop import Limits, Observer, PlannerSource, StepInfo
from .tasks.policy import METHODS, load_methods, planner_factory
from .tasks.scoring import score_rollout
from .tasks.trials import policy_trials
from .worldmodels import SystemState, WorldModel

RIG_STOP_EVENTS = ("flip", "stall", "out_of_tank")


@contextlib.contextmanager
def sigterm_as_interrupt():
    """SIGTERM raises KeyboardInterrupt (like Ctrl-C), so the rig's stop paths run; restored after."""
    def handler(signum, frame):
        raise KeyboardInterrupt(f"signal {signum}")
    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def deploy(params: dict, rig: Rig, model: WorldModel, model_digest: str, real: bool,
           prompt: Callable[[str], str] = input, say: Callable[[str], None] = print) -> dict:
    """Run ``params.deploy`` once on ``rig`` (connected here). Returns the scored run."""
    d, p, pl = params["deploy"], params["policy"], params["planning"]
    if d["task"] not in p["max_steps"]:
        raise ValueError(f"params: deploy.task must be one of {sorted(p['max_steps'])}, got {d['task']!r}")
    if d["method"] not in METHODS:
        raise ValueError(f"params: deploy.method must be one of {METHODS}, got {d['method']!r}")
    weights = CostWeights.from_params(pl["costs"])
    index = int(d["index"])
    trial = policy_trials(d["task"], index + 1, p["seed"], float(p["slope_deg"]), d["method"], p, weights,
                          protocol=d["task"], model_digest=model_digest)[index]
    limits = Limits.from_params({**p, "max_steps": {d["task"]: int(d["max_steps"])}}, d["task"])
    x0, x1, y0, y1 = (float(v) for v in d["workspace_mm"])
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    out_root = Path(d["out_dir"]) / stamp  # one folder per run

    def guard(step: int, state: SystemState) -> str | None:
        if state.robot is not None and not (x0 <= state.robot[0] <= x1 and y0 <= state.robot[1] <= y1):
            return "outside_workspace"
        if real and step > 0:
            if prompt(f"step {step}: Enter to run the next action, q to stop: ").strip().lower() in ("q", "quit", "stop"):
                return "operator_abort"
        return None

    def show(info: StepInfo) -> None:
        pose = "not seen" if info.state.robot is None else \
            "x={:.1f} y={:.1f} phi={:.1f} deg".format(info.state.robot[0], info.state.robot[1],
                                                       float(info.state.robot[2]) * 57.29577951308232)
        act = f"-> {info.action} (planned in {info.plan_seconds:.2f} s)" if info.action else "-> stop"
        say(f"step {info.step}: robot {pose}, {len(info.state.obstacles)} obstacle(s), cost {info.cost:.3f} {act}")

    grid = model.input_spec.grid if getattr(model, "uses_images", False) else None
    source = PlannerSource(trial.task, planner_factory(d["method"], model, pl)(trial.task), Observer(grid), limits,
                           on_step=show, guard=guard)
    spec = dataclasses.replace(trial.spec, stop_on=RIG_STOP_EVENTS)
    say(f"deploy: {d['task']} #{index} with {d['method']} on the {'real' if real else 'simulated'} rig; "
        f"{trial.spec.setup.notes}; at most {limits.max_steps} steps; workspace x {x0:.0f}-{x1:.0f}, y {y0:.0f}-{y1:.0f} mm")
    with sigterm_as_interrupt(), rig:
        if real and prompt("Type yes to start (the legs will move): ").strip().lower() != "yes":
            raise OperatorAbort("deploy: the operator did not confirm the start")
        path = capture_trial(rig, spec, out_root, source=source)
    rec = score_rollout(path, weights, limits, float(p["line_tolerance_mm"]))
    rec.update({"path": str(path), "stop_reason": source.stop_reason})
    say(f"deploy: {rec['steps']} step(s), stop: {source.stop_reason}, success (images): {rec['success']}, "
        f"MAE {rec['mae_cm']:.2f} cm" + (f" (ground truth: {rec['gt_mae_cm']:.2f} cm)" if rec.get("gt_mae_cm") is not None else "")
        + f"; recorded in {path}")
    return rec


def main(argv: list[str] | None = None) -> int:
    from .config import load_params
    from .rig.factory import rig_from_params
    from .tracking import stage_run
    from .utils.stage import stage_parser
    from .worldmodels.build import world_model_options

    ap = stage_parser(__doc__)
    ap.add_argument("--rig", choices=("sim", "real"), help="override rig.type")
    args = ap.parse_args(argv)
    params = load_params(args.params)
    d = params["deploy"]
    kind = args.rig or params["rig"]["type"]
    models, digests, missing = load_methods({**params["policy"], "world_models": {
        d["method"]: params["policy"]["world_models"][d["method"]]}}, params["planning"], world_model_options(params))
    if d["method"] not in models:
        raise SystemExit(f"deploy: no world model for {d['method']}: {', '.join(missing)}")
    rig = rig_from_params({**params, "rig": {**params["rig"], "type": kind}})
    with stage_run("deploy", params["size"], {"deploy": d, "planning": params["planning"]},
                   tags={"rig": kind, "method": d["method"], "model": digests[d["method"]]}) as mlf:
        try:
            rec = deploy(params, rig, models[d["method"]], digests[d["method"]], real=kind == "real")
        except (OperatorAbort, KeyboardInterrupt) as e:
            mlf.set_tag("aborted", str(e) or type(e).__name__)
            print(f"deploy: stopped ({e or type(e).__name__}); every servo halted and limp", file=sys.stderr)
            return 130
        mlf.log_metrics({k: float(rec[k]) for k in ("success", "mae_cm", "steps", "final_cost") if rec.get(k) is not None})
        mlf.set_tags({"stop_reason": str(rec["stop_reason"]), "trial": rec["path"]})
    return 0


if __name__ == "__main__":
    from .utils.stage import run_stage

    sys.exit(run_stage("deploy", main))
