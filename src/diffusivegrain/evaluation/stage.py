"""Stage evaluate_dataset: every method on the experiment set -> Table 3, metrics, one MLflow run.

Params section ``evaluate_dataset``::

    data: processed/${size}/experiment.h5
    methods: {no_change: null, diffusivegrain: models/${size}/worldmodels/diffusivegrain.pt, ...}
    n_boot: 2000
    limit: null          # first N samples of each split (smoke)

Model choices use the validation split only (``dataset_eval_val.json``); the test split is
scored once, for the table. With ``diffusivegrain`` among the methods, what EAA changes on the
test samples (``evaluation.eaa``) goes into the metrics (``eaa``) and under the table.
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
from .eaa import eaa_effect
from .table3 import LABELS, paired_differences, write_table3

NOTE = ("SIMULATED: our simulated rig's experiment set (held-out robot trials from the policy tasks' "
        "initial conditions, random actions), test trials only; the paper's numbers come from its physical "
        "experiments.")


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
    return summaries, {"scores": scores, "n_samples": len(samples), "n_trials": len({x.trial for x in samples}),
                       "samples": samples}


def eaa_on_samples(params: dict, samples: list) -> dict[str, float]:
    """``evaluation.eaa.eaa_effect`` of the DiffusiveGRAIN world model on ``samples``, sampled with
    its own inference options; {} when the method is not evaluated."""
    sec = params["evaluate_dataset"]
    file = sec["methods"].get("diffusivegrain")
    if not file:
        return {}
    model = build_method("diffusivegrain", file, InputSpec.from_h5(sec["data"]), params)
    kw = {k: v for k, v in model._env_kw(1).items() if k != "seed"}
    return eaa_effect(model.env, model.robot, model.input_spec, [x.state for x in samples],
                      [x.action for x in samples], kw, batch_size=model.batch_size)


def eaa_line(e: dict[str, float]) -> str:
    return (f"EAA on these samples (medians over {int(e['eaa_n'])} with a robot pose): it moves the action image's "
            f"drawn region by {e['eaa_region_shift_mm_median']:.1f} mm and turns it by "
            f"{e['eaa_heading_shift_deg_median']:.1f} deg; f_e's predicted change differs by "
            f"{e['eaa_change_diff_mm_median']:.3f} mm per pixel between the two action images, against a "
            f"predicted change of {e['eaa_change_mm_median']:.3f} mm per pixel.")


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
    eaa = eaa_on_samples(params, info["samples"])
    if eaa:
        note += "\n\n" + eaa_line(eaa)
    ratio = {}
    if "diffusivegrain" in val and "no_change" in val:
        ratio = {"diffusivegrain_over_no_change_moved": val["diffusivegrain"]["obstacle_moved_cm"]
                 / val["no_change"]["obstacle_moved_cm"]}
    metrics = {"test": test, "test_paired_vs_diffusivegrain": diffs, "val": val, "val_ratio": ratio,
               "n_samples": {"test": info["n_samples"], "val": val_info["n_samples"]},
               "n_trials": {"test": info["n_trials"], "val": val_info["n_trials"]}, "eaa": eaa}
    with staged_outputs() as stage:  # the table's three files and its numbers land together
        paths = write_table3(out, test, diffs, note, stage=stage, val=val)
        stage(out / "table3_metrics.json").write_text(json_text(_finite(metrics)))
    if track:
        from ..tracking import stage_run
        with stage_run("evaluate_dataset", params["size"], params={"evaluate_dataset": sec}) as mlf:
            for split, summ in (("test", test), ("val", val)):
                for name, s in summ.items():
                    mlf.log_metrics({f"{split}.{name}.{k}": v for k, v in s.items() if v == v})
            mlf.log_metrics({f"test.{k}": v for k, v in eaa.items() if v == v})
            for p in paths + [out / "table3_metrics.json"]:
                mlf.log_artifact(str(p))
    return metrics
