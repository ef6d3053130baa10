"""Table 3 (dataset evaluation) as Markdown, CSV and LaTeX, the paper's numbers beside ours."""
from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from ..reporting import paper_reference
from ..utils.atomic import write_bytes_atomic
from .dataset_eval import MethodScores
from ..stats import paired_bootstrap_ci

LABELS = {"e2e_diffusion": "E2E-Diffusion", "pose_diffusion": "Pose-Diffusion", "grain": "GRAIN",
          "diffusivegrain": "DiffusiveGRAIN", "diffusivegrain_no_eaa": "DiffusiveGRAIN without EAA",
          "no_change": "no change"}
REFERENCE = "diffusivegrain"


def _f(v: float) -> str:
    return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.2f}"


def paired_differences(scores: dict[str, MethodScores], reference: str = REFERENCE, n_boot: int = 2000,
                       seed: int = 0) -> dict[str, dict[str, float]]:
    """Per method: mean error minus the reference's on the same observations (cm), with the 95 %
    paired bootstrap interval over trials; obstacles all / moved, robot position."""
    if reference not in scores:
        return {}
    ref = scores[reference]
    out = {}
    for name, s in scores.items():
        if name == reference:
            continue
        row = {}
        for key, m in (("obstacle", np.ones(len(ref.obstacle_err), bool)), ("obstacle_moved", ref.obstacle_moved)):
            d, lo, hi = paired_bootstrap_ci(s.obstacle_err[m], ref.obstacle_err[m], ref.obstacle_trial[m], n_boot, seed)
            row.update({f"{key}_diff_cm": d / 10, f"{key}_diff_lo_cm": lo / 10, f"{key}_diff_hi_cm": hi / 10})
        _, ia, ib = np.intersect1d(s.robot_key, ref.robot_key, return_indices=True)
        d, lo, hi = paired_bootstrap_ci(s.robot_err[ia], ref.robot_err[ib], ref.robot_trial[ib], n_boot, seed)
        row.update({"robot_diff_cm": d / 10, "robot_diff_lo_cm": lo / 10, "robot_diff_hi_cm": hi / 10})
        out[name] = row
    return out


def write_table3(out_dir: str | Path, summaries: dict[str, dict[str, float]], diffs: dict[str, dict[str, float]],
                 note: str, stage=None, val: dict[str, dict[str, float]] | None = None) -> list[Path]:
    """``table3.md``, ``.csv`` and ``.tex`` in ``out_dir``; rows in ``summaries``' order. ``stage``:
    a ``utils.atomic.staged_outputs`` stager, to land them with the stage's other outputs. ``val``:
    the validation split's summaries, shown in ``table3.md`` below the test table."""
    out_dir = Path(out_dir)
    paper = {r["method"]: r for r in paper_reference()["table3"]["rows"]}
    cols = ["method", "obstacle_cm", "obstacle_std_cm", "obstacle_ci_lo_cm", "obstacle_ci_hi_cm", "obstacle_n",
            "obstacle_moved_cm", "obstacle_moved_std_cm", "obstacle_moved_ci_lo_cm", "obstacle_moved_ci_hi_cm",
            "obstacle_moved_n", "robot_cm", "robot_std_cm", "robot_ci_lo_cm", "robot_ci_hi_cm", "robot_n",
            "paper_obstacle_cm", "paper_obstacle_std_cm", "paper_robot_cm", "paper_robot_std_cm"]
    rows = []
    for name, s in summaries.items():
        label = LABELS.get(name, name)
        p = paper.get(label, {})
        rows.append({"method": label, **{k: s.get(k) for k in cols[1:16]},
                     "paper_obstacle_cm": p.get("obstacle_cm"), "paper_obstacle_std_cm": p.get("obstacle_std_cm"),
                     "paper_robot_cm": p.get("robot_cm"), "paper_robot_std_cm": p.get("robot_std_cm")})
    buf = io.StringIO()
    w = csv.DictWriter(buf, cols, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if v is None else (f"{v:.4f}" if isinstance(v, float) else v)) for k, v in r.items()})

    def pm(r, k):
        return f"{_f(r[k])} ± {_f(r[k.replace('_cm', '_std_cm')])}" if r.get(k) is not None else "n/a"

    md = ["# Table 3: dataset evaluation (SIMULATED)", "", note, "",
          "MAE in cm, mean ± std over observations, [95 % bootstrap interval over trials]. "
          "Paper: the authors' robot experiments (real).", "",
          "| method | obstacles (ours, SIMULATED) | moved > 5 mm (ours) | robot position (ours) | obstacles (paper) | robot (paper) |",
          "|---|---|---|---|---|---|"]
    tex = [r"\begin{table}[t]\centering", r"\caption{Dataset evaluation, MAE (cm). Ours: SIMULATED; paper: real.}",
           r"\begin{tabular}{lccccc}\toprule",
           r"method & obstacles & moved $>$5\,mm & robot & paper obstacles & paper robot \\\midrule"]
    for r in rows:
        ci = lambda k: f"[{_f(r[k + '_ci_lo_cm'])}, {_f(r[k + '_ci_hi_cm'])}]"
        paper_o = pm(r, "paper_obstacle_cm") if r["paper_obstacle_cm"] is not None else "—"
        paper_r = pm(r, "paper_robot_cm") if r["paper_robot_cm"] is not None else "—"
        md.append(f"| {r['method']} | {pm(r, 'obstacle_cm')} {ci('obstacle')} (n={int(r['obstacle_n'] or 0)}) | "
                  f"{pm(r, 'obstacle_moved_cm')} {ci('obstacle_moved')} (n={int(r['obstacle_moved_n'] or 0)}) | "
                  f"{pm(r, 'robot_cm')} {ci('robot')} (n={int(r['robot_n'] or 0)}) | {paper_o} | {paper_r} |")
        tex.append(f"{r['method']} & {pm(r, 'obstacle_cm')} & {pm(r, 'obstacle_moved_cm')} & {pm(r, 'robot_cm')} & "
                   f"{paper_o} & {paper_r} \\\\".replace("±", r"$\pm$"))
    tex += [r"\bottomrule\end{tabular}\end{table}", ""]
    if diffs:
        md += ["", f"Paired differences to {LABELS[REFERENCE]} (method − {LABELS[REFERENCE]}, cm, "
               "[95 % paired bootstrap over trials]; an interval excluding 0 separates the two):", "",
               "| method | obstacles | moved > 5 mm | robot position |", "|---|---|---|---|"]
        for name, d in diffs.items():
            md.append(f"| {LABELS.get(name, name)} | " + " | ".join(
                f"{_f(d[k + '_diff_cm'])} [{_f(d[k + '_diff_lo_cm'])}, {_f(d[k + '_diff_hi_cm'])}]"
                for k in ("obstacle", "obstacle_moved", "robot")) + " |")
    if val:
        md += ["", "Validation split (the trials every method's choices were made on, never the test trials); "
               "MAE in cm, [95 % bootstrap interval over trials]:", "",
               "| method | obstacles | moved > 5 mm | robot position |", "|---|---|---|---|"]
        for name, v in val.items():
            md.append(f"| {LABELS.get(name, name)} | " + " | ".join(
                f"{_f(v.get(k + '_cm'))} [{_f(v.get(k + '_ci_lo_cm'))}, {_f(v.get(k + '_ci_hi_cm'))}]"
                if v.get(k + "_cm") is not None else "n/a" for k in ("obstacle", "obstacle_moved", "robot")) + " |")
    md.append("")
    paths = [out_dir / "table3.md", out_dir / "table3.csv", out_dir / "table3.tex"]
    for p, text in zip(paths, ["\n".join(md), buf.getvalue(), "\n".join(tex)]):
        if stage is None:
            write_bytes_atomic(p, text.encode())
        else:
            stage(p).write_bytes(text.encode())
    return paths
