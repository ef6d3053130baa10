"""Tables 1 and 2 from scored rollouts, beside the paper's numbers (``reporting.paper_reference``).

Success: k/n with a Wilson 95 % score interval. MAE: mean +- sample std over trials, in cm, of the
final state read from the images; for loco-manipulation both parts (robot, obstacles) and their mean.
The simulator's ground-truth success and MAE sit beside as a check.
"""
from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from ..reporting import paper_reference
from .scoring import STOP_REASONS
from ..utils.atomic import write_bytes_atomic

Z95 = 1.959963984540054
BANNER = "SIMULATED: rollouts on the simulated rig, not the paper's physical rig; the paper's numbers beside."


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k/n."""
    if n == 0:
        return (float("nan"), float("nan"))
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z / d * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return (max(0.0, c - h), min(1.0, c + h))


def _mean_std(values) -> tuple[float, float]:
    v = np.array([x for x in values if x is not None], float)
    if len(v) == 0:
        return (float("nan"), float("nan"))
    return (float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else 0.0)


def summarise(records: list[dict]) -> dict:
    n = len(records)
    k = sum(r["success"] for r in records)
    lo, hi = wilson(k, n)
    out = {"trials": n, "successes": k, "success": k / n if n else float("nan"), "success_lo": lo, "success_hi": hi}
    for key in ("mae_cm", "robot_cm", "obstacle_cm", "gt_mae_cm"):
        out[key], out[key.replace("_cm", "_std_cm")] = _mean_std(r.get(key) for r in records)
    gts = [r["gt_success"] for r in records if "gt_success" in r]
    out["gt_success"] = sum(gts) / len(gts) if gts else float("nan")
    out["failures"] = {f: sum(r["failure"] == f for r in records) for f in ("flip", "stall", "out_of_tank")}
    out["stop_reasons"] = {k: sum(r.get("stop_reason") == k for r in records) for k in STOP_REASONS}
    agree = [a for r in records for a in (r.get("agrees_with_upper_bound") or [])]
    out["agreement"] = float(np.mean(agree)) if agree else float("nan")
    out["agreement_steps"] = len(agree)
    secs = [x for r in records for x in r.get("plan_seconds", [])]
    out["plan_seconds_median"] = float(np.median(secs)) if secs else float("nan")
    out["steps_mean"] = float(np.mean([r["steps"] for r in records])) if records else float("nan")
    return out


def _f(x, nd=2) -> str:
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{nd}f}"


def _pm(m, s) -> str:
    return "–" if m is None or math.isnan(m) else f"{m:.2f} ± {s:.2f}"


def _succ(s: dict) -> str:
    return f"{s['successes']}/{s['trials']} ({100 * s['success']:.0f} %) [{100 * s['success_lo']:.0f}, {100 * s['success_hi']:.0f}]"


ROW_ORDER = ("DiffusiveGRAIN", "GRAIN", "simulator", "random")
ROW_LABELS = {"simulator": "upper bound (simulator as world model)", "random": "floor (random actions)"}


def _row_methods(records: list[dict]) -> list[str]:
    seen = {r["method"] for r in records}
    return [m for m in ROW_ORDER if m in seen] + sorted(seen - set(ROW_ORDER))


def _paper(p: dict) -> dict:
    return {"paper_success": p.get("success"), "paper_mae_cm": p.get("mae_cm"),
            "paper_mae_std_cm": p.get("mae_std_cm"), "paper_trials": p.get("trials")}


def table1_rows(records: list[dict]) -> list[dict]:
    paper = {(r["task"], r["method"]): r for r in paper_reference()["table1"]["rows"]}
    rows = []
    for task in ("manipulation", "locomotion", "loco_manipulation"):
        for method in _row_methods(records):
            recs = [r for r in records if r["task"] == task and r["method"] == method]
            if not recs:
                continue
            rows.append({"task": task, "method": ROW_LABELS.get(method, method), **summarise(recs),
                         **_paper(paper.get((task, method), {}))})
    return rows


def table2_rows(records: list[dict]) -> list[dict]:
    paper = {r["slope_deg"]: r for r in paper_reference()["table2"]["rows"]}
    rows = []
    for slope in sorted({r["slope_deg"] for r in records}):
        for method in _row_methods(records):
            recs = [r for r in records if r["slope_deg"] == slope and r["method"] == method]
            if not recs:
                continue
            p = paper.get(int(round(slope)), {}) if method == "DiffusiveGRAIN" else {}
            rows.append({"slope_deg": slope, "method": ROW_LABELS.get(method, method), **summarise(recs), **_paper(p)})
    return rows


COLUMNS = [("success (ours, Wilson 95 %)", _succ),
           ("success (paper)", lambda r: "–" if r["paper_success"] is None else f"{100 * r['paper_success']:.0f} % of {r['paper_trials']}"),
           ("MAE cm (ours)", lambda r: _pm(r["mae_cm"], r["mae_std_cm"])),
           ("MAE cm (paper)", lambda r: "–" if r["paper_mae_cm"] is None else _pm(r["paper_mae_cm"], r["paper_mae_std_cm"])),
           ("robot cm", lambda r: _pm(r["robot_cm"], r["robot_std_cm"])),
           ("obstacles cm", lambda r: _pm(r["obstacle_cm"], r["obstacle_std_cm"])),
           ("flips/stalls/out", lambda r: "/".join(str(r["failures"][f]) for f in ("flip", "stall", "out_of_tank"))),
           ("stops: step limit / planner", lambda r: f"{r['stop_reasons']['step_limit']}/{r['stop_reasons']['no_improvement']}"),
           ("first action = upper bound's", lambda r: "–" if math.isnan(r["agreement"])
            else f"{100 * r['agreement']:.0f} % of {r['agreement_steps']}"),
           ("GT check: success, MAE cm", lambda r: f"{_f(100 * r['gt_success'], 0)} %, {_pm(r['gt_mae_cm'], r['gt_mae_std_cm'])}")]


def write_table(rows: list[dict], keys: list[str], title: str, out_stem: Path, notes: tuple[str, ...] = (),
                stage=None) -> list[Path]:
    """``out_stem``.md / .csv / .tex, each written atomically; ``notes`` go under the title. ``stage``:
    a ``utils.atomic.staged_outputs`` stager, to land them with the stage's other outputs."""
    heads = keys + [c for c, _ in COLUMNS]
    cells = [[str(r[k]) for k in keys] + [fn(r) for _, fn in COLUMNS] for r in rows]
    md = [f"# {title}", "", f"**{BANNER}**", "", *[f"- {n}" for n in notes], *([""] if notes else []),
          "| " + " | ".join(heads) + " |",
          "|" + "---|" * len(heads)] + ["| " + " | ".join(c) + " |" for c in cells]
    buf = io.StringIO()
    flat = [k for k in rows[0] if k not in ("failures", "stop_reasons")] if rows else []
    w = csv.writer(buf)
    w.writerow(flat + ["flips", "stalls", "out_of_tank"] + [f"stop_{k}" for k in STOP_REASONS] + ["label"])
    for r in rows:
        w.writerow([r[k] for k in flat] + [r["failures"][f] for f in ("flip", "stall", "out_of_tank")]
                   + [r["stop_reasons"][k] for k in STOP_REASONS] + ["SIMULATED"])
    esc = lambda t: t.replace("%", r"\%").replace("±", r"$\pm$").replace("_", r"\_").replace("–", "--")  # noqa: E731
    tex = [r"% " + BANNER, *[r"% " + esc(n) for n in notes], r"\begin{tabular}{" + "l" * len(heads) + "}", r"\hline",
           " & ".join(esc(h) for h in heads) + r" \\", r"\hline"]
    tex += [" & ".join(esc(c) for c in row) + r" \\" for row in cells]
    tex += [r"\hline", r"\end{tabular}", rf"% {esc(title)} (SIMULATED)"]
    out_stem.parent.mkdir(parents=True, exist_ok=True)
    paths = []
    for ext, text in ((".md", "\n".join(md) + "\n"), (".csv", buf.getvalue()), (".tex", "\n".join(tex) + "\n")):
        p = out_stem.with_suffix(ext)
        if stage is None:
            write_bytes_atomic(p, text.encode())
        else:
            stage(p).write_bytes(text.encode())
        paths.append(p)
    return paths


def write_stop_summary(records: dict[str, list[dict]], out: Path, stage=None) -> Path:
    """``policy_stops.md``: per batch (table, task, slope, row), how many trials ended for each
    reason, and how often the method's first action was the upper bound's on the same state.
    ``stage``: as for ``write_table``."""
    head = ["table", "task", "slope deg", "row", "trials", *STOP_REASONS, "first action = upper bound's"]
    lines = ["# Why each trial ended; first-action agreement with the upper bound", "", f"**{BANNER}**", "",
             "- a stop reason per trial, in the closed loop's order: a failure read from the images (flip, stall, "
             "out_of_tank), success, the step limit, else the planner stopped (no_improvement: GRAIN's greedy policy)",
             "- agreement: at the steps of a DiffusiveGRAIN or GRAIN trial named by `policy.agreement_steps` (every "
             "step when the upper bound has a row of its own) the upper bound planned on the same observed state; "
             "the share of those steps where both chose the same first action, of how many (low agreement with a "
             "successful upper bound puts a failure on the model, a failing upper bound on the task)", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, recs in records.items():
        if not recs:
            continue
        s, r0 = summarise(recs), recs[0]
        agree = "–" if math.isnan(s["agreement"]) else f"{100 * s['agreement']:.0f} % of {s['agreement_steps']}"
        lines.append("| " + " | ".join([name.split("-")[0], r0["task"], f"{r0['slope_deg']:g}",
                                        ROW_LABELS.get(r0["method"], r0["method"]), str(s["trials"]),
                                        *[str(s["stop_reasons"][k]) for k in STOP_REASONS], agree]) + " |")
    text = ("\n".join(lines) + "\n").encode()
    if stage is None:
        write_bytes_atomic(out, text)
    else:
        stage(out).write_bytes(text)
    return out
