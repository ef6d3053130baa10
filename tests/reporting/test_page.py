"""The report page: every output listed, missing ones as "not produced", strict summary JSON."""
import json
from pathlib import Path

import pytest
import yaml

from diffusivegrain.config import load_params
from diffusivegrain.reporting import page

ROOT = Path(__file__).resolve().parents[2]


def _strict(text):
    def bad(c):
        raise ValueError(f"bare {c} in summary.json")
    return json.loads(text, parse_constant=bad)


@pytest.fixture
def params():
    return load_params(ROOT / "params.yaml")


@pytest.fixture
def ws(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "raw").mkdir()
    (tmp_path / "raw" / "manifest.json").write_text(json.dumps({"rig": {"type": "sim"}, "protocols": {}}))
    return tmp_path


def test_nothing_produced_is_listed_not_crashed(ws, params):
    s = page.write_report(params, Path("reports/x"), Path("raw"), "abc123")
    text = (ws / "reports/x/README.md").read_text()
    assert "size `" + params["size"] + "`, SIMULATED" in text.splitlines()[0]
    assert "| " + params["size"] + " | abc123 | SIMULATED |" in text
    for out in page.OUTPUTS:
        assert f"`{out.name}` (run `dvc repro {out.stage}`)" in text
    assert text.count("| not produced |") == len(page.OUTPUTS)
    assert _strict((ws / "reports/x/summary.json").read_text()) == s == {h.key: None for h in page.HEADLINES}
    assert "| DiffusiveGRAIN without EAA | 2.8 | 0.84 | 1.17 | 0.32 |" in text  # the paper's Table 3 beside


def test_produced_outputs_are_embedded_and_headlines_read(ws, params):
    rep = ws / "reports/x"
    rep.mkdir(parents=True)
    (rep / "table3.md").write_text("| method | obstacle_cm |\n|---|---|\n| DiffusiveGRAIN | 9.99 |\n")
    (rep / "table3.csv").write_text("method,obstacle_cm,robot_cm\nGRAIN,3.5,1.5\nDiffusiveGRAIN,2.25,nan\n")
    (rep / "fig_policy_filmstrips.png").write_bytes(b"png")
    env = ws / "models" / params["size"] / "env"  # the size's own model folder
    env.mkdir(parents=True)
    (env / "samples.png").write_bytes(b"f_e figure")
    (env / "metrics.json").write_text('{"val_obstacle_err_cm": NaN}')
    (ws / "models/env").mkdir()  # another layout's file is not taken
    (ws / "models/env/samples.png").write_bytes(b"not this size's")
    s = page.write_report(params, rep, Path("raw"), "abc123")
    text = (rep / "README.md").read_text()
    assert "| DiffusiveGRAIN | 9.99 |" in text and "Also: [table3.csv](table3.csv)" in text
    assert "![Trial filmstrips, one trial per task and method (Figs. 5, 12, 13)](fig_policy_filmstrips.png)" in text
    assert (rep / "fig13_env_predictions.png").read_bytes() == b"f_e figure"
    assert "*not produced*: `fig14_robot_predictions.png` (run `dvc repro train_robot`)" in text
    assert s["t3_obst_cm"] == 2.25
    assert s["t3_robot_cm"] is None and s["fe_obst_cm"] is None  # nan -> null
    assert _strict((rep / "summary.json").read_text()) == s


def test_real_data_source_and_unknown(ws, params):
    (ws / "raw/manifest.json").write_text(json.dumps({"rig": {"type": "real"}}))
    assert page.data_source(Path("raw")) == "REAL"
    assert page.data_source(Path("nowhere")).startswith("unknown (nowhere/manifest.json not produced")


def test_tables_4_and_5_come_from_the_params_used(params):
    params["train_env"]["unet"]["base_channels"] = 12
    params["train_robot"]["train"]["lr"] = 0.25
    env = {r[0]: r[1:] for r in page.hyperparameter_rows(params, "env")}
    robot = {r[0]: r[1:] for r in page.hyperparameter_rows(params, "robot")}
    assert env["base_channels"] == (64, 12)
    assert env["diffusion_steps"] == (150, params["train_env"]["diffusion"]["num_train_timesteps"])
    assert robot["lr"] == (1.0e-4, 0.25)
    assert env["resolution"] == (400, params["convert"]["resolution"])
    assert "time_emb_dim" in env and "time_emb_dim" not in robot


def test_a_new_output_is_one_entry(ws, params, monkeypatch):
    monkeypatch.setattr(page, "OUTPUTS", page.OUTPUTS + [page.Output("fig99.png", "Fig. 99", "extra", "figure")])
    page.write_report(params, Path("reports/x"), Path("raw"), "abc")
    assert "*not produced*: `fig99.png` (run `dvc repro extra`)" in (ws / "reports/x/README.md").read_text()


def test_report_stage_depends_on_every_output_of_an_existing_stage():
    stages = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]
    deps = set(stages["report"]["deps"])
    outs = {next(iter(o)) if isinstance(o, dict) else o for s in stages.values() for o in s.get("outs", [])}
    for out in page.OUTPUTS:
        if out.stage not in stages or out.stage == "report":
            continue
        name = str(Path(out.name).parent) if "*" in out.name else out.name  # a glob: its folder
        want = str(Path(out.source).parent) if out.source else f"reports/${{size}}/{name}"
        assert want in deps, f"report stage: add {want} (from {out.stage}) to its deps"
    for out in page.OUTPUTS:
        if out.source:
            assert f"reports/${{size}}/{out.name}" in outs, out.name


def test_dvc_metrics_show_fits_120_columns(tmp_path):
    import subprocess
    import sys

    env = {"PATH": f"{Path(sys.executable).parent}:/usr/bin:/bin", "DVC_NO_ANALYTICS": "1", "HOME": str(tmp_path)}
    for cmd in (["git", "init", "-q"], ["dvc", "init", "-q"]):
        subprocess.run(cmd, cwd=tmp_path, env=env, check=True)
    wide = {h.key: -12.3456 for h in page.HEADLINES}  # the widest value a rounded headline takes
    for size in ("default", "smoke"):
        (tmp_path / "reports" / size).mkdir(parents=True)
        (tmp_path / "reports" / size / "summary.json").write_text(json.dumps(wide))
    p = subprocess.run(["dvc", "metrics", "show", "reports/default/summary.json", "reports/smoke/summary.json"],
                       cwd=tmp_path, env=env, capture_output=True, text=True, check=True)
    lines = p.stdout.rstrip("\n").splitlines()
    assert len(lines) == 3 and "t3_obst_cm" in lines[0]
    assert max(len(line.rstrip()) for line in lines) <= 120, p.stdout


def test_fig3_ratio_csv_has_every_direction_and_the_papers_ratio():
    spacing = {"directions": {"fore_aft": {"0": {"ratio": 0.9}, "8": {"ratio": 1.0}},
                              "lateral": {"0": {"ratio": 1.02}}}}
    assert page.ratio_vs_gap_csv(spacing).splitlines() == [
        "gap_cm,fore_aft,lateral,paper_fore_aft", "0,0.9000,1.0200,0.42", "8,1.0000,,"]


def test_stage_wall_times_are_on_the_page_not_in_the_summary(ws, params):
    s = page.write_report(params, Path("reports/x"), Path("raw"), "abc", [("capture", 160.4), ("train_env", 780.0)])
    text = (ws / "reports/x/README.md").read_text()
    assert "| capture | 160 | 2.7 |" in text and "| train_env | 780 | 13.0 |" in text
    assert "| **total** | 940 | 15.7 |" in text
    assert not any("capture" in k or "seconds" in k for k in s)
    assert "Stage wall times" not in page.render(params, Path("reports/x"), Path("raw"), "abc")


def test_training_validation_table_reads_each_methods_own_split(ws, params):
    reports = ws / "reports" / "x"
    reports.mkdir(parents=True)
    (reports / "train_env_metrics.json").write_text(json.dumps({
        "val_obstacle_err_cm": 0.4, "val_obstacle_err_cm_nochange": 0.9, "val_obstacle_err_moving_cm": 1.2,
        "val_obstacle_err_moving_cm_nochange": 3.0, "val_obstacle_lost": 0.035, "val_obstacle_spurious": 0.0}))
    (reports / "train_robot_metrics.json").write_text(json.dumps({"val_robot_pos_err_cm": 0.15,
                                                                  "val_robot_pos_err_cm_nochange": 0.68}))
    (reports / "train_grain_metrics.json").write_text(json.dumps({
        "robot": {"val_err_cm": 0.9, "val_err_cm_nochange": 0.67},
        "obstacles": {"val_err_cm": 1.1, "val_err_cm_nochange": 0.9, "val_err_moving_cm": 2.0,
                      "val_err_moving_cm_nochange": 2.5}}))
    page.write_report(params, reports, ws / "raw", "abc123")
    text = (reports / "README.md").read_text().split("### Training validation")[1].split("\n## ")[0]
    assert "| DiffusiveGRAIN (f_e, f_r) | 0.40 (0.90) | 1.20 (3.00) | 0.40x | 0.15 (0.68) | 3.5 % | 0.0 % |" in text
    assert "| GRAIN | 1.10 (0.90) | 2.00 (2.50) | 0.80x | 0.90 (0.67) | - | - |" in text
    assert "| E2E-Diffusion |" not in text and "| Pose-Diffusion |" not in text  # not trained: no row
    # each training stage's metrics file is a dependency of the report
    stages = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]
    for f in {f for _, files in page.TRAINING_VALIDATION for f in files if f}:
        assert f"reports/${{size}}/{f}" in stages["report"]["deps"], f
