"""The upper bound measured apart: per-trial records of ``benchmarks/task_feasibility.py``.

The upper bound (the simulator as world model) plans at 4-10 s per real step, so the policy stage
does not run it by default (``policy.references``); the feasibility benchmark runs it on the same
trials, seeds, limits and image scoring, and writes each trial's record. The policy stage shows
those records as the upper bound's rows when they were recorded under the settings it runs with:
the same ``settings_digest``, which covers everything that decides a reference trial's rollout
(the policy and planning sections, less the keys below that only the learned methods' rows or the
stage's bookkeeping read, the simulator's signature: its settings and physics version, and the pose
reader's settings).
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

# policy keys that do not change a reference trial: which learned models plan, where their rollouts
# go, how many trials a row has (trial i is the same trial at any count), how they are batched, where
# the upper bound plans on the methods' states, how many filmstrip panels
NOT_DECIDING = ("world_models", "rollouts_dir", "trials", "references", "agreement_steps", "lockstep",
                "filmstrip_panels", "upper_bound_records")


def numbers_as_floats(v):
    """Settings with every number a float, so ``75`` from JSON and ``75.0`` from YAML agree."""
    if isinstance(v, dict):
        return {k: numbers_as_floats(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [numbers_as_floats(x) for x in v]
    return float(v) if isinstance(v, int) and not isinstance(v, bool) else v


def settings_digest(policy: dict, planning: dict, sim: dict | None) -> str:
    """Ten hex digits naming the settings a reference trial's rollout depends on (``sim``: the
    params' simulator section)."""
    from ..sim import SimConfig, SimRig
    from ..vision.poses import VisionConfig

    decided = {"policy": {k: v for k, v in policy.items() if k not in NOT_DECIDING}, "planning": planning,
               "physics": SimRig(SimConfig.from_dict(sim)).signature(), "vision": dataclasses.asdict(VisionConfig())}
    text = json.dumps(numbers_as_floats(decided), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:10]


def upper_bound_records(path: str | Path, policy: dict, planning: dict, sim: dict | None) -> tuple[list[dict], str]:
    """The upper bound's per-trial records in one feasibility file, and a line saying where they
    come from. None are returned (the line says why) when the file is absent, holds no records, or
    was recorded under other settings than ``policy`` and ``planning``."""
    recs, line, _ = _read_feasibility(Path(path), policy, planning, sim)
    return recs, line


def _read_feasibility(path: Path, policy: dict, planning: dict, sim: dict | None) -> tuple[list[dict], str, set[str]]:
    """``upper_bound_records`` plus the tables the file speaks to: those of its upper-bound records,
    else those its results name, else both (absent, or naming none)."""
    both = {"table1", "table2"}
    if not path.is_file():
        return [], (f"upper bound: {path} not found (run benchmarks/task_feasibility.py --out "
                    f"{path.with_suffix('')})"), both
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not a feasibility file ({e})") from None
    named = {res["table"] for res in doc.get("results", []) if "table" in res} or both
    current = settings_digest(policy, planning, sim)
    if doc.get("settings") != current:
        return [], (f"upper bound: {path} was recorded under other settings ({doc.get('settings')}, these are "
                    f"{current}); re-run `{doc.get('command', 'benchmarks/task_feasibility.py')}`"), named
    recs = [{**r, "table": res["table"], "measured_apart": path.name}
            for res in doc.get("results", []) if res.get("row") == "simulator" for r in res.get("records") or []]
    if not recs:
        return [], f"upper bound: {path} holds no per-trial records of the upper bound", named
    return recs, (f"upper bound rows: measured apart on the same trials, limits and scoring by "
                  f"`{doc['command']}` ({path.name}, settings {doc['settings']}), not re-run by this stage"), \
        {r["table"] for r in recs}


def merge_upper_bound(records: dict[str, list[dict]], files, policy: dict, planning: dict,
                      sim: dict | None) -> dict[str, list[str]]:
    """Add the upper bound's records of each feasibility file to ``records`` (batch name -> trial
    records) under the names the policy stage gives its own batches (``table1-<task>-simulator``,
    ``table2-<slope>deg-simulator``), for the cells (task, slope) the stage ran. Returns, per table
    (``table1`` / ``table2``), one line per file that holds rows for it saying where they come from;
    a file that cannot be read for its tables speaks to both."""
    cells = {name.rsplit("-", 1)[0] for name in records}
    lines: dict[str, list[str]] = {}
    for f in files:
        recs, line, tables = _read_feasibility(Path(f), policy, planning, sim)
        for table in sorted(tables):
            lines.setdefault(table, []).append(line)
        for r in recs:
            cell = f"{r['table']}-" + (r["task"] if r["table"] == "table1" else f"{r['slope_deg']:g}deg")
            if cell in cells:
                records.setdefault(f"{cell}-simulator", []).append(r)
    return lines
