"""The policy stage's batches: Table 1 (three tasks) and Table 2 (out-of-distribution
loco-manipulation with rocks on each slope), every method on the same seeds.

DiffusiveGRAIN plans with ``planning.mode`` (receding horizon over its image world model); GRAIN
plans greedily one step ahead on the same costs and stops when no action lowers the cost (it
predicts poses, not the next image, so it is not rolled four steps forward; Hu et al. 2024).
Two reference rows (``policy.references``), never methods:
- ``simulator``, the upper bound: the same planner, costs and limits as DiffusiveGRAIN over the
  simulator itself as world model (``worldmodels.simulator``), which predicts every step exactly.
  On DiffusiveGRAIN's and GRAIN's trials it also plans on each observed state, and its first action
  is recorded beside theirs (first-action agreement). Without its row, ``policy.agreement_steps``
  names the steps at which it still does so (at 4-10 s per plan, every step would cost hours), and
  its rows come from the trials ``benchmarks/task_feasibility.py`` recorded under the same settings
  (``policy.upper_bound_records``, ``tasks.feasibility``).
- ``random``, the floor: actions uniform over the six, seeded per trial, the same limits.
"""
from __future__ import annotations

import hashlib
import math
import zlib
from dataclasses import dataclass
from pathlib import Path

from ..planning import CostWeights, GreedySearch, RandomPolicy, planner_from_params
from ..worldmodels import WorldModel
from ..worldmodels.simulator import SimulatorWorldModel
from .closed_loop import Limits
from .definitions import TASKS, Task
from .feasibility import merge_upper_bound
from .trials import PolicyTrial, policy_trials

METHODS = ("GRAIN", "DiffusiveGRAIN")
REFERENCES = ("simulator", "random")


@dataclass
class Batch:
    name: str  # e.g. "table1-locomotion-GRAIN", "table2-16deg"
    table: str  # table1 | table2
    method: str
    trials: list[PolicyTrial]


def file_digest(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()[:16]


def policy_batches(p: dict, weights: CostWeights, digests: dict[str, str]) -> list[Batch]:
    """Every batch of the stage for the methods in ``digests`` (method -> model file hash) and the
    references of ``policy.references`` (digest "": they have no model file)."""
    rows = [m for m in METHODS if m in digests] + [r for r in p.get("references", REFERENCES)]
    digest = lambda m: digests.get(m, "")  # noqa: E731
    out = []
    for task in TASKS:
        n = int(p["trials"][task])
        for method in rows:
            out.append(Batch(f"table1-{task}-{method}", "table1", method,
                             policy_trials(task, n, p["seed"], float(p["slope_deg"]), method, p, weights,
                                           model_digest=digest(method))))
    ood = p["ood"]
    for slope in ood["slopes_deg"]:
        for method in rows:
            out.append(Batch(f"table2-{slope:g}deg-{method}", "table2", method,
                             policy_trials("loco_manipulation", int(ood["trials"]), p["seed"], float(slope),
                                           method, p, weights, ood.get("obstacle_kind", "rock"),
                                           protocol=f"ood_{slope:g}deg", model_digest=digest(method))))
    return out


def planner_factory(method: str, model: WorldModel | None, planning: dict):
    """``make(task, spec=None, rig=None, view=None)`` -> the method's planner for one trial.
    ``rig``: the trial's rig (the upper bound predicts from its world); ``view``: plan over this
    model instead (a lockstep group's view of the same one); ``spec`` seeds the random floor."""
    def make(task: Task, spec=None, rig=None, view: WorldModel | None = None):
        m = view or model
        if method == "random":
            key = [0, 0, 0] if spec is None else [int(spec.seed), int(spec.index), zlib.crc32(spec.protocol.encode())]
            return RandomPolicy(key)
        if method == "simulator":
            if rig is None:
                raise ValueError("policy: the simulator upper bound needs the trial's simulated rig")
            return planner_from_params(SimulatorWorldModel(lambda: rig.world), task.cost, planning)
        if method == "GRAIN":
            return GreedySearch(m, task.cost, int(planning.get("batch_size", 256)))
        return planner_from_params(m, task.cost, planning)
    return make


def limits_factory(p: dict):
    return lambda kind: Limits.from_params(p, kind)


def load_methods(p: dict, planning: dict, worldmodel_options: dict) -> tuple[dict[str, WorldModel], dict[str, str], list[str]]:
    """World models of ``policy.world_models`` whose files exist -> (models, file digests, missing).

    DiffusiveGRAIN plans with ``planning.sampler`` over the file's own inference options."""
    from ..worldmodels import load_world_model

    models, digests, missing = {}, {}, []
    for method in METHODS:
        path = p["world_models"].get(method)
        if not path or not Path(path).is_file():
            missing.append(f"{method} ({path or 'no path in policy.world_models'})")
            continue
        opts = {**worldmodel_options, **planning.get("sampler", {})} if method == "DiffusiveGRAIN" else {}
        models[method] = load_world_model(path, **opts)
        digests[method] = file_digest(path)
    return models, digests, missing


def run_policy_stage(params: dict, rig, models: dict[str, WorldModel], digests: dict[str, str],
                     progress: bool = True, log_batch=None, missing: tuple[str, ...] = ()) -> dict:
    """Run every batch, score every rollout from its images, write Tables 1 and 2 and filmstrips.

    ``log_batch(batch, records)``: called once per batch (one MLflow run each); ``missing``: methods
    without a world model file, named in the tables. Returns the summary."""
    from ..utils.atomic import json_text, staged_outputs
    from ..utils.repo import reports_dir
    from .figures import filmstrip
    from .scoring import score_rollout
    from .rollouts import run_rollouts
    from .tables import summarise, table1_rows, table2_rows, write_stop_summary, write_table

    p, pl = params["policy"], params["planning"]
    weights = CostWeights.from_params(pl["costs"])
    limits = limits_factory(p)
    raw_root = Path(p["rollouts_dir"])
    records: dict[str, list[dict]] = {}
    paths: dict[str, list[Path]] = {}
    refs = tuple(p.get("references", REFERENCES))
    agreement_steps = None if "simulator" in refs else tuple(p.get("agreement_steps") or ())
    upper = planner_factory("simulator", None, pl) if agreement_steps is None or agreement_steps else None
    for batch in policy_batches(p, weights, digests):
        model = models.get(batch.method)
        grid = model.input_spec.grid if getattr(model, "uses_images", False) else None
        paths[batch.name] = run_rollouts(rig, batch.trials, planner_factory(batch.method, model, pl), limits,
                                         raw_root, grid, progress, desc=batch.name,
                                         make_reference=upper if batch.method in METHODS else None,
                                         reference_steps=agreement_steps,
                                         lockstep=int(p.get("lockstep", 1)), lockstep_model=model,
                                         batch_size=int(pl.get("batch_size", 256)))
        records[batch.name] = [score_rollout(q, weights, limits(pt.task.kind), float(p["line_tolerance_mm"]))
                               for q, pt in zip(paths[batch.name], batch.trials)]
        if log_batch is not None:
            log_batch(batch, records[batch.name])
    out = reports_dir(params)
    # the upper bound's rows, measured apart under the same settings, unless it ran here
    sources = {} if "simulator" in refs else merge_upper_bound(records, p.get("upper_bound_records") or (), p, pl,
                                                                      params.get("sim"))
    t1 = [r for name, rs in records.items() if name.startswith("table1") for r in rs]
    t2 = [r for name, rs in records.items() if name.startswith("table2") for r in rs]
    files = []
    notes = tuple(f"not run, no world model file: {m}" for m in missing)
    notes += (f"success from the images; Wilson 95 % interval in brackets; MAE of the final state; "
              f"DiffusiveGRAIN plans with {pl['mode']} search, GRAIN greedily one step ahead",)
    if refs or any(n.endswith("-simulator") for n in records):
        notes += ("reference rows, not methods: the upper bound plans like DiffusiveGRAIN over the simulator "
                  "itself (a perfect world model); the floor takes uniformly random actions; same trials and limits",)
    summary = {name: {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in summarise(rs).items()}
               for name, rs in records.items()}
    with staged_outputs() as stage:  # tables, filmstrips and records land together or not at all
        for records_of, table_rows, table, keys, title, fig in (
                (t1, table1_rows, "table1", ["task", "method"], "Table 1: policy execution",
                 "fig_policy_filmstrips.png"),
                (t2, table2_rows, "table2", ["slope_deg", "method"],
                 "Table 2: out-of-distribution loco-manipulation with rocks", "fig_ood_filmstrips.png")):
            if not records_of:
                continue
            files += write_table(table_rows(records_of), keys, title, out / table, notes + tuple(sources.get(table, ())),
                                 stage=stage)
            strip = [paths[n][0] for n in paths if n.startswith(table) and paths[n] and not n.endswith("-random")]
            filmstrip(strip, stage(out / fig), int(p.get("filmstrip_panels", 5)))
            files.append(out / fig)
        if records:
            files.append(write_stop_summary(records, out / "policy_stops.md", stage=stage))
        stage(out / "policy_trials.json").write_text(json_text(records))
        stage(out / "policy_metrics.json").write_text(json_text(summary))
    return {"summary": summary, "files": [str(f) for f in files]}
