"""The report page: ``reports/<size>/README.md`` and ``reports/<size>/summary.json``.

The page lists every output in ``OUTPUTS`` (one entry per table or figure; a missing one is shown as
"not produced" with the stage that makes it) beside the paper's numbers, generates Tables 4 and 5
from the params actually used, and says which size, git SHA, data source and seeds produced it.
``summary.json`` holds the few headline numbers of ``HEADLINES`` (strict JSON: a missing or
non-finite number is null), so ``dvc metrics show`` fits a terminal.
"""
from __future__ import annotations

import csv
import json
import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..utils.atomic import atomic_path, write_bytes_atomic, write_json_atomic
from ..utils.errors import ProjectError
from ..utils.repo import size_path
from . import paper_reference


@dataclass(frozen=True)
class Output:
    """One table or figure of the report, a file (or glob) in ``reports/<size>/``."""

    name: str            # file name or glob in reports/<size>/ (a glob's folder is the stage's output)
    title: str
    stage: str           # the DVC stage that produces it
    kind: str            # table | figure | data
    paper: str = ""      # paper_reference key shown beside it
    source: str = ""     # copied from here (a workspace path; ${size}: the size) into reports/<size>/name


OUTPUTS: list[Output] = [
    Output("table1.md", "Table 1: policy execution, success and MAE", "policy", "table", "table1"),
    Output("table2.md", "Table 2: out of distribution, real rocks at 16, 20, 24 deg", "policy", "table", "table2"),
    Output("policy_stops.md", "Tables 1-2: why each trial ended; first-action agreement with the upper bound",
           "policy", "table"),
    Output("table3.md", "Table 3: prediction error on the experiment dataset", "evaluate_dataset", "table", "table3"),
    Output("fig3_pre_experiments.md", "Fig. 3 numbers: obstacle interference and robot state change per action",
           "preexperiments", "table", "fig3"),
    Output("fig3_pre_experiments.png", "Fig. 3: pre-experiments", "preexperiments", "figure"),
    Output("fig10_error_vs_gap.png", "Fig. 10: prediction error against the gap between two obstacles",
           "fig10", "figure", "fig10"),
    Output("fig13_env_predictions.png", "Fig. 13: f_e predictions (validation)", "train_env", "figure",
           source="models/${size}/env/samples.png"),
    Output("fig14_robot_predictions.png", "Fig. 14: f_r predictions (validation)", "train_robot", "figure",
           source="models/${size}/robot/samples.png"),
    Output("fig_policy_filmstrips.png", "Trial filmstrips, one trial per task and method (Figs. 5, 12, 13)",
           "policy", "figure"),
    Output("fig_ood_filmstrips.png", "Out-of-distribution trial filmstrips (Fig. 6)", "policy", "figure"),
    Output("fig_augmentation.png", "Augmentation: obstacles stamped into robot frames", "augment", "figure"),
    Output("pre_experiments.json", "Pre-experiment numbers", "preexperiments", "data"),
    Output("fig3_ratio_vs_gap.csv", "Fig. 3 ratio against gap (`dvc plots show`)", "preexperiments", "data"),
    Output("convert_report.json", "Conversion report (poses read from images against the simulator)", "convert",
           "data"),
]


@dataclass(frozen=True)
class Headline:
    """One number of summary.json: ``field`` of a JSON file (dotted path) or a CSV column in the row ``where``."""

    key: str
    path: str            # "{reports}" is replaced by the report folder, "${size}" by the size
    field: str
    where: tuple[tuple[str, str], ...] = ()


# at most six short keys, so `dvc metrics show` of two size folders fits 120 columns (tested)
HEADLINES: list[Headline] = [
    Headline("t1_success", "{reports}/table1.csv", "success", (("task", "loco_manipulation"), ("method", "DiffusiveGRAIN"))),
    Headline("t3_obst_cm", "{reports}/table3.csv", "obstacle_cm", (("method", "DiffusiveGRAIN"),)),
    Headline("t3_robot_cm", "{reports}/table3.csv", "robot_cm", (("method", "DiffusiveGRAIN"),)),
    Headline("fe_obst_cm", "models/${size}/env/metrics.json", "val_obstacle_err_cm"),
    Headline("fr_pos_cm", "models/${size}/robot/metrics.json", "val_robot_pos_err_cm"),
    Headline("fig3_ratio", "{reports}/pre_experiments.json", "spacing.directions.fore_aft.0.ratio"),
]

MISSING = "not produced"
SOURCES = {"paper": "the paper's text", "draft": "the authors' public plot scripts, not in the paper's text"}


def _finite(v: Any) -> float | None:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return round(f, 4) if math.isfinite(f) else None


def read_headline(h: Headline, params: dict, reports: Path) -> float | None:
    """The headline's value, or None when its file, row or field is missing."""
    path = size_path(params, h.path.replace("{reports}", str(reports)))
    if not path.is_file():
        return None
    if path.suffix == ".csv":
        with open(path, newline="") as f:
            for row in csv.DictReader(f):
                if all(row.get(k) == v for k, v in h.where):
                    return _finite(row.get(h.field))
        return None
    node: Any = json.loads(path.read_text())
    for part in h.field.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return _finite(node)


def summary(params: dict, reports: Path) -> dict[str, float | None]:
    return {h.key: read_headline(h, params, reports) for h in HEADLINES}


class ReportInputError(ProjectError, ValueError):
    """An input of the report page cannot be read; names the file."""

    hint = "restore it (dvc checkout) or rerun the stage that writes it (dvc repro)"


def data_source(raw_dir: Path) -> str:
    """SIMULATED or REAL, from the raw manifest's rig type."""
    manifest = raw_dir / "manifest.json"
    if not manifest.is_file():
        return f"unknown ({manifest} {MISSING})"
    try:
        manifest_rig = json.loads(manifest.read_text()).get("rig")
    except (json.JSONDecodeError, UnicodeDecodeError, AttributeError) as e:
        raise ReportInputError(f"{manifest}: not a valid raw manifest ({e})") from None
    rig = manifest_rig.get("type") if isinstance(manifest_rig, dict) else None
    return "SIMULATED" if rig == "sim" else "REAL" if rig == "real" else f"unknown (rig type {rig!r})"


def _get(d: dict, dotted: str, default: Any = None) -> Any:
    for part in dotted.split("."):
        if not isinstance(d, dict) or part not in d:
            return default
        d = d[part]
    return d


def seeds(params: dict) -> dict[str, Any]:
    return {"capture": _get(params, "capture.seed"), "split": _get(params, "convert.split_seed"),
            "augment": _get(params, "augment.seed"), "f_e": _get(params, "train_env.train.seed"),
            "f_r": _get(params, "train_robot.train.seed")}


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, list):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return str(v)


def hyperparameter_rows(params: dict, kind: str) -> list[tuple[str, Any, Any]]:
    """(hyperparameter, paper, used) for Table 4 (``env``: f_e) or Table 5 (``robot``: f_r)."""
    paper = paper_reference()["table4" if kind == "env" else "table5"]
    sec = params["train_env" if kind == "env" else "train_robot"]
    unet, train = sec.get("unet", {}), sec.get("train", {})
    rows: list[tuple[str, Any, Any]] = []
    if kind == "env":
        d = sec.get("diffusion", {})
        rows += [("diffusion_steps", paper["diffusion_steps"], d.get("num_train_timesteps")),
                 ("beta_schedule", paper["beta_schedule"],
                  f"{d.get('beta_schedule')} ({_fmt(d.get('beta_start'))} -> {_fmt(d.get('beta_end'))})"),
                 ("sampler", paper["sampler"], str(d.get("sampler", "")).upper()),
                 ("prediction_type", None, d.get("prediction_type")),
                 ("loss", None, d.get("loss"))]
    else:
        rows.append(("loss", None, sec.get("loss")))
    rows += [("base_channels", paper["base_channels"], unet.get("base_channels")),
             ("channel_mults", paper["channel_mults"], unet.get("channel_mults")),
             ("num_res_blocks", paper["num_res_blocks"], unet.get("num_res_blocks")),
             ("dropout", paper["dropout"], unet.get("dropout"))]
    if kind == "env":
        rows.append(("time_emb_dim", paper["time_emb_dim"], unet.get("time_emb_dim")))
    rows += [("activation", paper["activation"], str(unet.get("activation", "")).replace("relu", "ReLU")),
             ("optimizer", paper["optimizer"], "AdamW"),
             ("lr", paper["lr"], train.get("lr")),
             ("lr_schedule", None, train.get("lr_schedule", "constant")),
             ("weight_decay", paper["weight_decay"], train.get("weight_decay")),
             ("batch_size", paper.get("batch_size"), train.get("batch_size")),
             ("epochs", None, train.get("epochs")),
             ("ema_decay", None, train.get("ema_decay")),
             ("resolution", paper.get("resolution"), _get(params, "convert.resolution")),
             ("normalization", paper.get("normalization"),
              "[-1, 1]" + (f", changes log-companded at {_fmt(c)} mm"
                           if (c := _get(sec, "normalizer.delta_compand_mm")) else ""))]
    return rows


def _md_table(header: list[str], rows: list[list[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_fmt(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def paper_table(key: str) -> str:
    """The paper's numbers for ``key`` as a Markdown table."""
    ref = paper_reference()[key]
    if "rows" in ref:
        cols = list(ref["rows"][0])
        return _md_table(cols, [[r.get(c) for c in cols] for r in ref["rows"]])
    if key == "fig10":
        return _md_table(["gap_cm", "GRAIN", "DiffusiveGRAIN"],
                         [list(r) for r in zip(ref["gaps_cm"], ref["GRAIN"], ref["DiffusiveGRAIN"])])
    rows = [[name, json.dumps({k: v for k, v in entry.items() if k != "source"})]
            for name, entry in ref.items() if isinstance(entry, dict)]
    return _md_table(["quantity", "paper"], rows)


def ratio_vs_gap_csv(spacing: dict) -> str:
    """Fig. 3's displacement ratio against gap: one column per direction, then the paper's fore-aft."""
    dirs = {d: {float(g): row["ratio"] for g, row in rows.items()} for d, rows in spacing["directions"].items()}
    paper = {float(g): r for g, r in paper_reference()["fig3"]["fore_aft_ratio"]["by_gap_cm"].items()}
    lines = [",".join(["gap_cm", *dirs, "paper_fore_aft"])]
    for g in sorted({g for rows in dirs.values() for g in rows}):
        cells = [f"{rows[g]:.4f}" if rows.get(g) is not None else "" for rows in dirs.values()]  # "": no trials
        lines.append(",".join([f"{g:g}", *cells, f"{paper[g]:g}" if g in paper else ""]))
    return "\n".join(lines) + "\n"


def collect(params: dict, reports: Path) -> None:
    """Copy the outputs that live outside reports/<size>/ (``Output.source``) into it."""
    for out in OUTPUTS:
        source = size_path(params, out.source)
        if out.source and source.is_file():
            with atomic_path(reports / out.name, suffix=Path(out.name).suffix) as tmp:
                shutil.copyfile(source, tmp)


def produced(out: Output, reports: Path) -> list[Path]:
    """The files of ``out`` in ``reports`` (none: not produced)."""
    return sorted(p for p in reports.glob(out.name) if p.is_file())


def _section(out: Output, reports: Path) -> str:
    files = produced(out, reports)
    lines = [f"### {out.title}", ""]
    if not files:
        lines.append(f"*{MISSING}*: `{out.name}` (run `dvc repro {out.stage}`)")
    for f in files:
        if out.kind == "table":
            lines.append(f.read_text().strip())
            others = [f.with_suffix(s).name for s in (".csv", ".tex") if f.with_suffix(s).is_file()]
            if others:
                lines += ["", "Also: " + ", ".join(f"[{n}]({n})" for n in others)]
        elif out.kind == "figure":
            lines.append(f"![{out.title}]({f.relative_to(reports).as_posix()})")
        else:
            lines.append(f"[{f.name}]({f.relative_to(reports).as_posix()})")
    if out.paper and (not files or out.kind == "figure"):
        src = paper_reference()[out.paper].get("source", "paper")
        lines += ["", f"The paper's numbers ({SOURCES.get(src, src)}):", "", paper_table(out.paper)]
    return "\n".join(lines)


def status(reports: Path) -> list[tuple[Output, bool]]:
    """Each output and whether it was produced."""
    return [(o, bool(produced(o, reports))) for o in OUTPUTS]


# (row, file in reports/<size>/, obstacle part or None, robot part or None): each model's final
# metrics on its own training data's validation split, written by its training stage
TRAINING_VALIDATION = [
    ("DiffusiveGRAIN (f_e, f_r)", ("train_env_metrics.json", "train_robot_metrics.json")),
    ("E2E-Diffusion", ("train_e2e_metrics.json", None)),
    ("GRAIN", ("train_grain_metrics.json", "train_grain_metrics.json")),
    ("Pose-Diffusion", ("train_pose_diffusion_metrics.json", "train_pose_diffusion_metrics.json")),
]


def _obstacle_cells(m: dict) -> tuple[Any, Any, Any, Any]:
    """(all, moved, no change all, no change moved) from an image model's or a pose model's metrics."""
    if "obstacles" in m:  # pose-output baselines: {robot: {...}, obstacles: {...}}
        o = m["obstacles"]
        return (o.get("val_err_cm"), o.get("val_err_moving_cm"), o.get("val_err_cm_nochange"),
                o.get("val_err_moving_cm_nochange"))
    return (m.get("val_obstacle_err_cm"), m.get("val_obstacle_err_moving_cm"), m.get("val_obstacle_err_cm_nochange"),
            m.get("val_obstacle_err_moving_cm_nochange"))


def _robot_cells(m: dict) -> tuple[Any, Any]:
    if "robot" in m:
        return m["robot"].get("val_err_cm"), m["robot"].get("val_err_cm_nochange")
    return m.get("val_robot_pos_err_cm"), m.get("val_robot_pos_err_cm_nochange")


def _pair(ours: Any, base: Any) -> str:
    ok = _finite(ours) is not None
    return f"{ours:.2f} ({base:.2f})" if ok and _finite(base) is not None else (f"{ours:.2f}" if ok else "-")


def training_validation_table(reports: Path) -> list[str]:
    """Every method's networks on their own training data's validation split (the split each was
    tuned on), beside no change on the same observations."""
    def load(name: str | None) -> dict | None:
        path = reports / name if name else None
        return json.loads(path.read_text()) if path and path.is_file() else None

    rows = []
    for name, (obst_file, robot_file) in TRAINING_VALIDATION:
        om, rm = load(obst_file), load(robot_file)
        if om is None and rm is None:
            continue
        a, mv, a0, mv0 = _obstacle_cells(om) if om else (None,) * 4
        r, r0 = _robot_cells(rm) if rm else (None, None)
        lost = om.get("val_obstacle_lost") if om and "obstacles" not in om else None
        spur = om.get("val_obstacle_spurious") if om and "obstacles" not in om else None
        ratio = mv / mv0 if _finite(mv) is not None and _finite(mv0) else None
        rows.append([name, _pair(a, a0), _pair(mv, mv0), "-" if ratio is None else f"{ratio:.2f}x", _pair(r, r0),
                     "-" if _finite(lost) is None else f"{100 * lost:.1f} %",
                     "-" if _finite(spur) is None else f"{100 * spur:.1f} %"])
    if not rows:
        return []
    return ["### Training validation: each method on its own validation split", "",
            "Each network's final figures on the validation split of the data it was trained on (manipulator "
            "trials for the obstacle models, E2E-Diffusion on manipulator and robot trials together, robot trials "
            "for the robot models), where its settings were chosen; cm, model (no change on the same "
            "observations). Lost / spurious: obstacles missing from, or added to, a predicted image.", "",
            _md_table(["method", "obstacles", "moved > 5 mm", "moved / no change", "robot position", "lost",
                       "spurious"], rows), ""]


def stage_times_table(times: list[tuple[str, float]]) -> list[str]:
    """The wall time of each stage this pipeline run ran (run-specific: on this page, never in
    hashed outputs)."""
    if not times:
        return []
    total = sum(sec for _, sec in times)
    rows = [[stage, f"{sec:.0f}", f"{sec / 60:.1f}"] for stage, sec in times + [("**total**", total)]]
    return ["## Stage wall times (this `dvc repro`, from MLflow)", "", _md_table(["stage", "s", "min"], rows),
            "", "Stages DVC found up to date did not run and are not listed.", ""]


def render(params: dict, reports: Path, raw_dir: Path, git_sha: str,
           stage_times: list[tuple[str, float]] | None = None) -> str:
    source = data_source(raw_dir)
    head = [f"# DiffusiveGRAIN reproduction report: size `{params['size']}`, {source}", "",
            _md_table(["size", "git SHA", "data", "seeds"],
                      [[params["size"], git_sha, source, ", ".join(f"{k} {_fmt(v)}" for k, v in seeds(params).items())]]),
            ""]
    if source == "SIMULATED":
        head += ["**SIMULATED**: every number of ours below comes from the simulated rig; the paper's numbers "
                 "beside them come from the physical rig.", ""]
    head += ["## Contents", "", _md_table(["output", "file", "stage", "status"],
                                          [[o.title, f"`{o.name}`", o.stage, "produced" if ok else MISSING]
                                           for o, ok in status(reports)]), ""]
    head += stage_times_table(stage_times or [])
    body = ["## Tables", ""] + [_section(o, reports) + "\n" for o in OUTPUTS if o.kind == "table"]
    body += training_validation_table(reports)
    for n, kind, what in ((4, "env", "f_e, conditional DDPM U-Net"), (5, "robot", "f_r, U-Net")):
        body += [f"### Table {n}: {what} hyperparameters (params used at size `{params['size']}`)", "",
                 _md_table(["hyperparameter", "paper", f"used ({params['size']})"],
                           [list(r) for r in hyperparameter_rows(params, kind)]), ""]
    body += ["## Figures", ""] + [_section(o, reports) + "\n" for o in OUTPUTS if o.kind == "figure"]
    body += ["## Data", ""] + [_section(o, reports) + "\n" for o in OUTPUTS if o.kind == "data"]
    body += ["## Summary (`summary.json`, a DVC metric)", "", "```json",
             json.dumps(summary(params, reports), indent=2, allow_nan=False), "```", ""]
    return "\n".join(head + body)


def write_report(params: dict, reports: Path, raw_dir: Path, git_sha: str,
                 stage_times: list[tuple[str, float]] | None = None) -> dict[str, float | None]:
    """Collect, then write README.md and summary.json into ``reports``; returns the summary."""
    reports.mkdir(parents=True, exist_ok=True)
    collect(params, reports)
    write_bytes_atomic(reports / "README.md", render(params, reports, raw_dir, git_sha, stage_times).encode())
    s = summary(params, reports)
    write_json_atomic(reports / "summary.json", s)
    return s
