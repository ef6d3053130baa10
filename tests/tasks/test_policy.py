"""The policy stage end to end at the smoke size, with hand-checkable world models."""
import csv
import json
import shutil
from pathlib import Path

import yaml

from diffusivegrain.config import load_params, read_raw_params
from diffusivegrain.reporting import paper_reference
from diffusivegrain.sim import SimConfig, SimRig
from diffusivegrain.tasks.policy import run_policy_stage
from diffusivegrain.tasks.scoring import STOP_REASONS
from diffusivegrain.tasks.tables import wilson

from planning.doubles import KinematicModel

REPO = Path(__file__).resolve().parents[2]


def test_wilson_interval_hand_values():
    lo, hi = wilson(8, 10)  # p = 0.8, z = 1.96: centre 0.7163, half-width 0.2149
    assert abs(lo - 0.4902) < 1e-3 and abs(hi - 0.9433) < 1e-3
    assert wilson(0, 5)[0] == 0.0 and wilson(5, 5)[1] == 1.0


def test_policy_stage_writes_tables_beside_the_paper(tmp_path, monkeypatch):
    raw = read_raw_params(REPO / "params.yaml")
    raw["size"] = "smoke"
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(raw))
    monkeypatch.chdir(tmp_path)
    params = load_params("params.yaml")
    params["policy"]["references"] = ["random"]  # the simulator upper bound's row: tests/tasks/test_upper_bound.py
    params["policy"]["agreement_steps"] = [0]  # ...but it plans on the methods' first states
    params["planning"]["horizon"] = 1  # one level of search keeps those plans cheap
    models = {"GRAIN": KinematicModel(pull_mm=120.0), "DiffusiveGRAIN": KinematicModel(pull_mm=120.0)}
    logged = []
    with SimRig(SimConfig()) as rig:
        out = run_policy_stage(params, rig, models, {"GRAIN": "g" * 16, "DiffusiveGRAIN": "d" * 16},
                               progress=False, log_batch=lambda b, r: logged.append((b.name, len(r))))
    assert [n for n, _ in logged] == [f"table1-{t}-{m}" for t in ("manipulation", "locomotion", "loco_manipulation")
                                      for m in ("GRAIN", "DiffusiveGRAIN", "random")] + [
        f"table2-20deg-{m}" for m in ("GRAIN", "DiffusiveGRAIN", "random")]
    rep = tmp_path / "reports" / "smoke"
    md = (rep / "table1.md").read_text()
    assert "SIMULATED" in md and "SIMULATED" in (rep / "table2.tex").read_text()
    paper = paper_reference()["table1"]["rows"]
    assert f"{paper[0]['mae_cm']:.2f} ± {paper[0]['mae_std_cm']:.2f}" in md  # the paper's numbers beside
    rows = list(csv.DictReader((rep / "table1.csv").open()))
    assert len(rows) == 9 and all(r["label"] == "SIMULATED" for r in rows)
    assert "floor (random actions)" in md
    trials = json.loads((rep / "policy_trials.json").read_text())
    assert sum(len(v) for v in trials.values()) == 12
    recs = [r for v in trials.values() for r in v]
    assert all(r["stop_reason"] in STOP_REASONS for r in recs)
    methods = [r for r in recs if r["method"] != "random"]
    assert all(len(r["agrees_with_upper_bound"]) == 1 for r in methods) and len(methods) == 8
    assert all(r["agreement"] is None for r in recs if r["method"] == "random")
    stops = (rep / "policy_stops.md").read_text()
    assert "SIMULATED" in stops and "| table1 | manipulation | 20 | floor (random actions) | 1 |" in stops
    metrics = json.loads((rep / "policy_metrics.json").read_text())
    assert sum(metrics["table1-locomotion-random"]["stop_reasons"].values()) == 1
    assert (rep / "fig_policy_filmstrips.png").stat().st_size > 10_000
    # every rollout is a raw trial under the rollouts folder, paired across methods
    setups = {}
    for t in (tmp_path / "rollouts" / "smoke").glob("*/*/trial.json"):  # the size's own folder
        meta = json.loads(t.read_text())
        setups.setdefault((meta["protocol"], meta["index"]), []).append(json.dumps(meta["setup"], sort_keys=True))
    assert all(len(set(v)) == 1 for v in setups.values()) and len(setups) == 4
    shutil.rmtree(tmp_path / "rollouts")
