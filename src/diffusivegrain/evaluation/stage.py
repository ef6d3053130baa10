"""Stage evaluate_dataset: every method on the experiment set -> Table 3, metrics, one MLflow run.

Params section ``evaluate_dataset``::

    data: processed/${size}/experiment.h5
    methods: {no_change: null, diffusivegrain: models/${size}/worldmodels/diffusivegrain.pt, ...}
    n_boot: 2000
    limit: null          # first N samples of each split (smoke)

Model choices use the validation split only (``dataset_eval_val.json``); the test split is
scored once, for the table.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ..utils.atomic import json_text, staged_outputs
from ..utils.repo import reports_dir
from ..worldmodels import InputSpec, get, load_world_model
from ..worldmodels.build import world_model_options
from .dataset_eval import evaluate_method, load_samples
from .table3 import LABELS, paired_differences, write_table3

NOTE = ("SIMULATED: our simulated rig's experiment set (held-out robot trials with obstacles near the "
        "front legs), test trials only; the paper's numbers come from its physical experiments.")


def build_method(name: str, file: str | None, spec: InputSpec, params: dict):
    if file is None:
        return get(name)(spec)
    return load_world_model(file, method=name, input_spec=spec, **world_model_options(params, name))


def evaluate_split(params: dict, split: str) -> tuple[dict[str, dict[str, float]], dict[str, Any]]:
    sec = params["evaluate_dataset"]
    spec = InputSpec.from_h5(sec["data"])
    samples = load_samples(sec["data"], split, sec.get("limit"))
    if not samples:
        raise ValueError(f"{sec['data']}: split {split!r} has no samples")
    summaries, scores = {}, {}
    for name, file in sec["methods"].items():
        model = build_method(name, file, spec, params)
        s, _ = evaluate_method(model, samples, int((params.get("worldmodel") or {}).get("batch_size", 64)))
        scores[name] = s
        summaries[name] = s.summary(int(sec.get("n_boot", 2000)))
        print(f"{split} {LABELS.get(name, name)}: " + json.dumps({k: round(v, 3) for k, v in summaries[name].items()}))
    return summaries, {"scores": scores, "n_samples": len(samples), "n_trials": len({x.trial for x in samples})}


def _finite(x):
    """NaN (no observation) -> null, so the metrics file is strict JSON for ``dvc metrics``."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    return None if isinstance(x, float) and x != x else x


def main(params: dict, track: bool = True) -> dict[str, Any]:
    sec = params["evaluate_dataset"]
    out = reports_dir(params)
    val, val_info = evaluate_split(params, "val")
    test, info = evaluate_split(params, "test")
    diffs = paired_differences(info["scores"], n_boot=int(sec.get("n_boot", 2000)))
    note = f"{NOTE} {info['n_samples']} samples from {info['n_trials']} test trials; size {params['size']}."
    ratio = {}
    if "diffusivegrain" in val and "no_change" in val:
        ratio = {"diffusivegrain_over_no_change_moved": val["diffusivegrain"]["obstacle_moved_cm"]
                 / val["no_change"]["obstacle_moved_cm"]}
    metrics = {"test": test, "test_paired_vs_diffusivegrain": diffs, "val": val, "val_ratio": ratio,
               "n_samples": {"test": info["n_samples"], "val": val_info["n_samples"]},
               "n_trials": {"test": info["n_trials"], "val": val_info["n_trials"]}}
    with staged_outputs() as stage:  # the table's three files and its numbers land together
        paths = write_table3(out, test, diffs, note, stage=stage)
        stage(out / "table3_metrics.json").write_text(json_text(_finite(metrics)))
    if track:
        from ..tracking import stage_run
        with stage_run("evaluate_dataset", params["size"], params={"evaluate_dataset": sec}) as mlf:
            for split, summ in (("test", test), ("val", val)):
                for name, s in summ.items():
                    mlf.log_metrics({f"{split}.{name}.{k}": v for k, v in s.items() if v == v})
            for p in paths + [out / "table3_metrics.json"]:
                mlf.log_artifact(str(p))
    return metrics
