"""Paper Sec. 3 / Fig. 3 (right): obstacle interference vs spacing, robot state change per action.

Every number here is read from the depth images through :mod:`diffusivegrain.vision`; simulator
ground truth (when present) is only reported beside it as a check of the vision.
"""
from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..geometry import ROBOT_ACTIONS, match, wrap_angle
from ..raw import RawTrial, iter_trials
from ..reporting import paper_reference
from ..stats import ratio_t_ci, t_ci_over_trials
from ..vision import TankGrid, detect, height_map

# Paper values shown beside ours (Sec. 3 text; per-action fore-aft from the authors' draft plot data).
_FIG3 = paper_reference()["fig3"]
PAPER_FORE_AFT_RATIO = {int(g): float(v) for g, v in _FIG3["fore_aft_ratio"]["by_gap_cm"].items()}
PAPER_ROBOT_FORE_AFT_CM = {a: float(_FIG3["robot_fore_aft_cm"][a]) for a in ROBOT_ACTIONS}
ACTIONS = tuple(ROBOT_ACTIONS)
MATCH_GATE_MM = 300.0
DIRECTION_LABELS = {"fore_aft": "fore-aft, neighbour down-slope", "lateral": "lateral",
                    "fore_aft_up": "fore-aft, neighbour up-slope"}


def _interval(lo: float, hi: float) -> list[float] | None:
    """[lo, hi], or None where there is no interval (too few trials; strict JSON)."""
    return None if math.isnan(lo) or math.isnan(hi) else [lo, hi]


def _states(trial: RawTrial, frame: int, grid: TankGrid):
    return detect(height_map(trial.frame(frame), trial.calibration, grid), grid)


def _match(before: list, after: list) -> dict[int, int]:
    """Identity of each obstacle across one action (gate wide enough for the lone displacement)."""
    return {i: j for i, j, _ in match(before, after, MATCH_GATE_MM)}


@dataclass
class SpacingResult:
    direction: str
    gap_cm: float | None
    repeat: int
    displacement_mm: float
    gt_displacement_mm: float | None


def spacing_displacements(raw_root: Path, grid: TankGrid, trial_ids: list[str] | None = None) -> list[SpacingResult]:
    out = []
    for tr in iter_trials(raw_root, "pre_spacing"):
        if trial_ids is not None and tr.trial_id not in trial_ids:
            continue
        step = tr.steps[0]
        ref_xy = tr.meta["setup"]["obstacles"][0]
        b = _states(tr, step["frame_before"], grid).obstacles
        a = _states(tr, step["frame_after"], grid).obstacles
        if not b:
            raise ValueError(f"{tr.path}: no obstacle found in frame {step['frame_before']}")
        ref = int(np.argmin([math.hypot(x - ref_xy["x_mm"], y - ref_xy["y_mm"]) for x, y in b]))
        m = _match(b, a)
        if ref not in m:
            raise ValueError(f"{tr.path}: reference obstacle not found after the action")
        d = math.hypot(a[m[ref]][0] - b[ref][0], a[m[ref]][1] - b[ref][1])
        gt = None
        if tr.ground_truth:
            g = {r["frame"]: r for r in tr.ground_truth}
            o0, o1 = g[step["frame_before"]]["obstacles"][0], g[step["frame_after"]]["obstacles"][0]
            gt = math.hypot(o1["x"] - o0["x"], o1["y"] - o0["y"])
        labels = tr.meta.get("labels", {})
        out.append(SpacingResult(labels.get("direction", "?"), labels.get("gap_cm"), int(labels.get("repeat", 0)), d, gt))
    return out


def missing_trials(raw_root: Path, protocol: str, trial_ids: list[str] | None) -> list[str]:
    """Trials the capture plan lists (raw/manifest.json) that have no complete folder."""
    found = {t.trial_id for t in iter_trials(raw_root, protocol)}
    return sorted(set(trial_ids or ()) - found)


def spacing_table(results: list[SpacingResult], expected: dict | None = None, missing: list[str] = ()) -> dict:
    """Mean displacement per configuration, and its ratio to the lone obstacle on the same terrains
    (repeat r of a configuration and lone trial r share a groomed surface).

    ``expected``: the protocol's params (``directions``, ``gaps_cm``, ``repeats``); a configuration
    without any trial is kept as ``{"n": 0, "missing": true, "ratio": null}`` instead of vanishing,
    and every cell says how many repeats it lacks. ``missing``: listed trial ids not found."""
    lone = {r.repeat: r for r in results if r.direction == "lone"}
    if not lone:
        raise ValueError("pre_spacing: no lone-obstacle trials to normalise by")
    base = float(np.mean([r.displacement_mm for r in lone.values()]))
    gts = [r.gt_displacement_mm for r in lone.values() if r.gt_displacement_mm is not None]
    table: dict = {"lone_displacement_mm": base, "lone_n": len(lone),
                   "lone_displacement_gt_mm": float(np.mean(gts)) if gts else None, "directions": {}}
    groups = defaultdict(list)
    for r in results:
        if r.direction != "lone":
            groups[(r.direction, r.gap_cm)].append(r)
    for (direction, gap), rs in sorted(groups.items()):
        paired = [r for r in rs if r.repeat in lone]
        d = [r.displacement_mm for r in rs]
        ref = np.mean([lone[r.repeat].displacement_mm for r in paired]) if paired else base
        gt = [r.gt_displacement_mm for r in paired if r.gt_displacement_mm is not None]
        gt_ref = [lone[r.repeat].gt_displacement_mm for r in paired if lone[r.repeat].gt_displacement_mm is not None]
        table["directions"].setdefault(direction, {})[f"{gap:g}"] = {
            "n": len(d), "n_paired": len(paired), "displacement_mm": float(np.mean(d)), "std_mm": float(np.std(d)),
            "ratio": float(np.mean([r.displacement_mm for r in paired]) / ref) if paired and ref > 0 else float(np.mean(d) / base),
            # 95 % Student-t over the repeats, each with its lone trial on the same terrain
            "ratio_ci95": _interval(*ratio_t_ci([r.displacement_mm for r in paired],
                                                [lone[r.repeat].displacement_mm for r in paired])),
            "ratio_gt": float(np.mean(gt) / np.mean(gt_ref)) if gt and gt_ref and np.mean(gt_ref) > 0 else None,
        }
    if expected is not None:
        repeats = int(expected.get("repeats", 1))
        for direction in expected.get("directions", ["fore_aft", "lateral"]):
            rows = table["directions"].setdefault(direction, {})
            for gap in expected.get("gaps_cm", [0, 2, 4, 6, 8]):
                row = rows.setdefault(f"{float(gap):g}", {"n": 0, "n_paired": 0, "displacement_mm": None,
                                                          "std_mm": None, "ratio": None, "ratio_ci95": None,
                                                          "ratio_gt": None})
                row["missing"] = row["n"] == 0
                row["n_missing"] = max(repeats - row["n"], 0)
            table["directions"][direction] = dict(sorted(rows.items(), key=lambda kv: float(kv[0])))
    table["missing_trials"] = list(missing)
    return table


def robot_state_changes(raw_root: Path, grid: TankGrid, trial_ids: list[str] | None = None) -> dict:
    """Per action: fore-aft and lateral displacement (along / across the heading before the step)
    and heading change, from the images; means of magnitudes with 95 % Student-t intervals over
    trials (``<key>_ci95``), and the fore-aft change over the authors' draft value."""
    per = defaultdict(lambda: defaultdict(list))
    for tr in iter_trials(raw_root, "pre_robot"):
        if trial_ids is not None and tr.trial_id not in trial_ids:
            continue
        gt = {r["frame"]: r for r in tr.ground_truth}
        for s in tr.steps:
            p0 = _states(tr, s["frame_before"], grid).robot
            p1 = _states(tr, s["frame_after"], grid).robot
            if p0 is None or p1 is None:
                raise ValueError(f"{tr.path}: robot not found in step {s['step']}")
            for tag, (a, b) in {"img": (p0, p1), "gt": (gt.get(s["frame_before"], {}).get("robot"),
                                                        gt.get(s["frame_after"], {}).get("robot"))}.items():
                if a is None or b is None:
                    continue
                dx, dy = b[0] - a[0], b[1] - a[1]
                c, sn = math.cos(a[2]), math.sin(a[2])
                dphi = math.degrees(wrap_angle(b[2] - a[2]))
                per[s["action"]][f"fore_aft_mm_{tag}"].append(dx * c + dy * sn)
                per[s["action"]][f"lateral_mm_{tag}"].append(dx * sn - dy * c)
                per[s["action"]][f"dphi_deg_{tag}"].append(dphi)
                per[s["action"]][f"dist_mm_{tag}"].append(math.hypot(dx, dy))
            per[s["action"]]["trial"].append(tr.trial_id)
    table = {}
    for action in ACTIONS:
        if action not in per:
            continue
        v = per[action]
        row = {"n": len(v["fore_aft_mm_img"]), "n_trials": len(set(v["trial"]))}
        for key in ("fore_aft_mm", "lateral_mm", "dphi_deg", "dist_mm"):
            x = np.abs(v[f"{key}_img"])
            row[key] = float(np.mean(x))
            row[f"{key}_std"] = float(np.std(x))
            ci = _interval(*t_ci_over_trials(x, np.asarray(v["trial"])))
            row[f"{key}_ci95"] = [max(ci[0], 0.0), ci[1]] if ci else None  # a magnitude's mean is >= 0
            if v.get(f"{key}_gt"):
                row[f"{key}_gt"] = float(np.mean(np.abs(v[f"{key}_gt"])))
        paper = PAPER_ROBOT_FORE_AFT_CM[action] * 10
        row["paper_fore_aft_mm"] = paper
        row["fore_aft_over_paper"] = row["fore_aft_mm"] / paper
        ci = row["fore_aft_mm_ci95"]
        row["fore_aft_over_paper_ci95"] = [ci[0] / paper, ci[1] / paper] if ci else None
        table[action] = row
    return table


def _yerr(values: list[float], cis: list, scale: float) -> np.ndarray:
    """matplotlib's asymmetric error bars (2, n) from 95 % intervals; 0 where there is none."""
    lo = [(v - c[0]) * scale if c else 0.0 for v, c in zip(values, cis)]
    hi = [(c[1] - v) * scale if c else 0.0 for v, c in zip(values, cis)]
    return np.maximum(np.array([lo, hi]), 0.0)


def _ci(v: float | None, ci: list[float] | None, digits: int) -> str:
    if v is None:
        return "MISSING"
    return f"{v:.{digits}f}" + (f" [{ci[0]:.{digits}f}, {ci[1]:.{digits}f}]" if ci else "")


def table_markdown(spacing: dict, robot: dict, simulated: bool = True) -> str:
    """Fig. 3's numbers beside the paper's, with 95 % intervals, as Markdown."""
    ours = "ours (SIMULATED)" if simulated else "ours"
    dirs = list(spacing["directions"])
    gaps = sorted({float(g) for rows in spacing["directions"].values() for g in rows})
    lines = [f"Reference obstacle's displacement over the lone obstacle's on the same terrains. Ours"
             f"{', SIMULATED' if simulated else ''}: ratio of means [95 % Student-t interval over the repeats] "
             f"(repeats); lone obstacle {spacing['lone_displacement_mm'] / 10:.2f} cm over {spacing['lone_n']} "
             "trials. Paper: its text.", "",
             "| gap (cm) | " + " | ".join(f"{DIRECTION_LABELS.get(d, d)}, {ours}" for d in dirs) + " | fore-aft, paper |",
             "|" + "---|" * (len(dirs) + 2)]
    for g in gaps:
        cells = []
        for d in dirs:
            row = spacing["directions"][d].get(f"{g:g}")
            cells.append("-" if row is None else "no trials" if not row["n"]
                         else f"{_ci(row['ratio'], row.get('ratio_ci95'), 2)} ({row['n']})")
        paper = PAPER_FORE_AFT_RATIO.get(int(g)) if float(g).is_integer() else None
        lines.append(f"| {g:g} | " + " | ".join(cells) + f" | {'-' if paper is None else f'{paper:.2f}'} |")
    empty = [f"{DIRECTION_LABELS.get(d, d)} {g} cm" for d, rows in spacing["directions"].items()
             for g, row in rows.items() if not row["n"]]
    if empty or spacing.get("missing_trials"):
        lines += ["", "Missing: " + "; ".join(
            ([f"no trials at {', '.join(empty)}"] if empty else [])
            + ([f"trial(s) listed in the manifest but not found: {', '.join(spacing['missing_trials'])}"]
               if spacing.get("missing_trials") else [])) + "."]
    lines += ["", f"Robot state change per action. Ours{', SIMULATED' if simulated else ''}: mean of magnitudes "
              "[95 % Student-t interval over trials]. Paper: the authors' draft plot data (fore-aft only).", "",
              f"| action | fore-aft (mm), {ours} | fore-aft (mm), paper | ours / paper | lateral (mm), {ours} | "
              f"heading (deg), {ours} | steps (trials) |", "|---|---|---|---|---|---|---|"]
    for a in ACTIONS:
        if a not in robot:
            continue
        r = robot[a]
        lines.append(f"| {a} | {_ci(r['fore_aft_mm'], r['fore_aft_mm_ci95'], 2)} | {r['paper_fore_aft_mm']:.1f} | "
                     f"{_ci(r['fore_aft_over_paper'], r['fore_aft_over_paper_ci95'], 2)} | "
                     f"{_ci(r['lateral_mm'], r['lateral_mm_ci95'], 2)} | {_ci(r['dphi_deg'], r['dphi_deg_ci95'], 2)} | "
                     f"{r['n']} ({r['n_trials']}) |")
    return "\n".join(lines) + "\n"


def figure(spacing: dict, robot: dict, path: Path, simulated: bool = True) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    ax = axes[0]
    for direction, style in (("fore_aft", "o-"), ("lateral", "s--"), ("fore_aft_up", "^:")):
        rows = spacing["directions"].get(direction, {})
        if not rows:
            continue
        gaps = sorted(float(g) for g in rows)
        have = [g for g in gaps if rows[f"{g:g}"]["ratio"] is not None]
        ratio = [rows[f"{g:g}"]["ratio"] * 100 for g in have]
        err = _yerr([rows[f"{g:g}"]["ratio"] for g in have], [rows[f"{g:g}"].get("ratio_ci95") for g in have], 100)
        label = DIRECTION_LABELS[direction]
        line = ax.errorbar(have, ratio, yerr=err, fmt=style, capsize=3, label=f"{label}, ours (sim)")
        lost = [g for g in gaps if rows[f"{g:g}"]["ratio"] is None]
        if lost:
            ax.plot(lost, [0.0] * len(lost), "x", ms=10, color=line[0].get_color(),
                    label=f"{label}: MISSING (no trial) at {', '.join(f'{g:g}' for g in lost)} cm")
    ax.axhline(100, color="r", ls=":", label="lone obstacle")
    pg = sorted(PAPER_FORE_AFT_RATIO)
    ax.plot(pg, [PAPER_FORE_AFT_RATIO[g] * 100 for g in pg], "k*", ms=12, label="paper, fore-aft (Sec. 3)")
    ax.set_xlabel("gap to second obstacle (cm)")
    ax.set_ylabel("reference obstacle displacement (% of lone)")
    ax.set_title(f"Obstacle interference (lone: {spacing['lone_displacement_mm'] / 10:.2f} cm); bars: 95 % CI")
    ax.legend(fontsize=8)
    ax = axes[1]
    acts = [a for a in ACTIONS if a in robot]
    x = np.arange(len(acts))
    w = 0.27
    def bars(key: str, scale: float):
        return ([robot[a][key] * scale for a in acts],
                _yerr([robot[a][key] for a in acts], [robot[a].get(f"{key}_ci95") for a in acts], scale))

    for off, key, label in ((-w, "fore_aft_mm", "|fore-aft| (cm)"), (0.0, "lateral_mm", "|lateral| (cm)")):
        h, e = bars(key, 0.1)
        ax.bar(x + off, h, w, yerr=e, label=label, capsize=2)
    ax2 = ax.twinx()
    h, e = bars("dphi_deg", 1.0)
    ax2.bar(x + w, h, w, color="tab:green", yerr=e, label="|heading| (deg)", capsize=2)
    ax.plot(x - w, [PAPER_ROBOT_FORE_AFT_CM[a] for a in acts], "k*", ms=10, label="paper fore-aft (draft data)")
    ax.set_xticks(x, acts)
    ax.set_ylabel("displacement per action (cm)")
    ax2.set_ylabel("heading change per action (deg)")
    ax.set_title("Robot state change per action; bars: 95 % CI")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=8, loc="upper left")
    if simulated:
        fig.suptitle("Pre-experiments (paper Fig. 3, right) on SIMULATED data; paper values marked with stars",
                     fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)
