"""The upper bound's rows measured apart: shown only under the settings they were recorded with."""
import copy
import json
from pathlib import Path

from diffusivegrain.config import load_params
from diffusivegrain.tasks.feasibility import merge_upper_bound, settings_digest, upper_bound_records
from diffusivegrain.tasks.tables import table1_rows

REPO = Path(__file__).resolve().parents[2]


def _params():
    p = load_params(REPO / "params.yaml")
    return copy.deepcopy(p["policy"]), copy.deepcopy(p["planning"]), copy.deepcopy(p["sim"])


def _record(task: str, success: bool, index: int = 0, slope: float = 20.0) -> dict:
    return {"trial_id": f"{task}-{index:04d}", "task": task, "method": "simulator", "index": index,
            "slope_deg": slope, "steps": 9, "failure": None, "success": success, "mae_cm": 1.0,
            "robot_cm": None, "obstacle_cm": 1.0, "final_cost": 2.0, "plan_seconds": [5.0], "model_steps": [42],
            "stop_reason": "success" if success else "step_limit", "agrees_with_upper_bound": None,
            "gt_success": success, "gt_mae_cm": 1.0}


def _write(path: Path, settings: str, records: list[dict], table: str = "table1") -> Path:
    doc = {"command": "python benchmarks/task_feasibility.py --out x", "settings": settings,
           "results": [{"table": table, "task": "manipulation", "row": "simulator", "records": records},
                       {"table": table, "task": "manipulation", "row": "random", "records": [_record("manipulation", True)]}]}
    path.write_text(json.dumps(doc))
    return path


def test_digest_ignores_what_no_reference_trial_reads_and_follows_what_it_does():
    policy, planning, sim = _params()
    base = settings_digest(policy, planning, sim)
    bookkeeping = {**policy, "agreement_steps": [0, 1, 2], "lockstep": 1, "trials": {"manipulation": 3},
                   "world_models": {}, "references": ["random", "simulator"]}
    assert settings_digest(bookkeeping, planning, sim) == base
    assert settings_digest({**policy, "line_tolerance_mm": 15}, planning, sim) != base
    assert settings_digest(policy, {**planning, "horizon": 3}, sim) != base
    # the simulator's settings decide a rollout too
    assert settings_digest(policy, planning, {**sim, "sand": {**sim["sand"], "relax": 0.5}}) != base
    # 20 and 20.0 are the same setting (JSON from --policy against YAML)
    halves = {k: int(v) for k, v in policy["target_half_mm"].items()}
    assert settings_digest({**policy, "target_half_mm": halves}, planning, sim) == base


def test_records_are_shown_only_under_the_settings_they_were_recorded_with(tmp_path):
    policy, planning, sim = _params()
    recs, line = upper_bound_records(tmp_path / "absent.json", policy, planning, sim)
    assert recs == [] and "not found" in line and "task_feasibility.py --out" in line
    stale = _write(tmp_path / "stale.json", "0123456789", [_record("manipulation", True)])
    recs, line = upper_bound_records(stale, policy, planning, sim)
    assert recs == [] and "other settings" in line
    good = _write(tmp_path / "good.json", settings_digest(policy, planning, sim),
                  [_record("manipulation", True, 0), _record("manipulation", False, 1)])
    recs, line = upper_bound_records(good, policy, planning, sim)
    assert [r["index"] for r in recs] == [0, 1]  # the upper bound's only, not the floor's
    assert all(r["table"] == "table1" and r["measured_apart"] == "good.json" for r in recs)
    assert "measured apart" in line


def test_merged_records_become_the_upper_bound_row_of_the_cells_the_stage_ran(tmp_path):
    policy, planning, sim = _params()
    good = _write(tmp_path / "good.json", settings_digest(policy, planning, sim),
                  [_record("manipulation", True, 0), _record("manipulation", False, 1)])
    stage = {"table1-manipulation-DiffusiveGRAIN": [{**_record("manipulation", False), "method": "DiffusiveGRAIN"}]}
    merge_upper_bound(stage, [good], policy, planning, sim)
    assert sorted(stage) == ["table1-manipulation-DiffusiveGRAIN", "table1-manipulation-simulator"]
    rows = {r["method"]: r for r in table1_rows([r for v in stage.values() for r in v])}
    ub = rows["upper bound (simulator as world model)"]
    assert (ub["successes"], ub["trials"]) == (1, 2)
    # a cell the stage did not run gets no row
    other = {"table1-locomotion-DiffusiveGRAIN": stage["table1-manipulation-DiffusiveGRAIN"]}
    merge_upper_bound(other, [good], policy, planning, sim)
    assert list(other) == ["table1-locomotion-DiffusiveGRAIN"]


def test_each_table_names_only_the_files_with_rows_for_it(tmp_path):
    policy, planning, sim = _params()
    digest = settings_digest(policy, planning, sim)
    t1 = _write(tmp_path / "table1.json", digest, [_record("manipulation", True)], table="table1")
    t2 = _write(tmp_path / "table2.json", digest, [_record("loco_manipulation", True, slope=16.0)], table="table2")
    stale = _write(tmp_path / "stale.json", "0123456789", [_record("manipulation", True)], table="table2")
    lines = merge_upper_bound({}, [t1, t2, stale, tmp_path / "absent.json"], policy, planning, sim)
    assert [("table1.json" in x, "table2.json" in x) for x in lines["table1"]] == [(True, False), (False, False)]
    assert "absent.json" in lines["table1"][1]  # unreadable: speaks to both tables
    assert ["table2.json" in x for x in lines["table2"][:1]] == [True]
    assert "stale.json" in lines["table2"][1] and "other settings" in lines["table2"][1]  # stale: its own table only
    assert "absent.json" in lines["table2"][2] and len(lines["table2"]) == 3
