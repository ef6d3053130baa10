"""Fig. 3 analysis from images: interference along the slope, robot state change per action."""
import pytest

from diffusivegrain.analysis.preexperiments import robot_state_changes, spacing_displacements, spacing_table
from diffusivegrain.capture import build_plan, run_capture
from diffusivegrain.sim import SimConfig, SimRig
from diffusivegrain.vision import TankGrid


@pytest.fixture(scope="module")
def raw(tmp_path_factory):
    root = tmp_path_factory.mktemp("raw")
    plan = build_plan({"seed": 0, "slope_deg": 20.0, "protocols": {
        "pre_spacing": {"repeats": 2, "lone_trials": 2, "gaps_cm": [0, 8], "radius_mm": 25.0,
                        "leg_offset_mm": 40.0, "directions": ["fore_aft", "lateral"]},
        "pre_robot": {"trials_per_action": 1, "steps": 1},
    }})
    rig = SimRig(SimConfig())
    rig.connect()
    run_capture(rig, plan, root, "test", progress=False)
    return root


def test_image_derived_displacements_match_ground_truth(raw):
    results = spacing_displacements(raw, TankGrid(400))
    assert len(results) == 2 + 2 * 2 * 2
    for r in results:
        assert r.displacement_mm == pytest.approx(r.gt_displacement_mm, abs=2.5)


def test_a_neighbour_in_the_path_cuts_displacement_lateral_matters_less(raw):
    t = spacing_table(spacing_displacements(raw, TankGrid(400)))
    assert t["lone_displacement_mm"] > 20.0  # several cm near the leg
    fa, lat = t["directions"]["fore_aft"], t["directions"]["lateral"]
    assert fa["0"]["ratio"] < fa["8"]["ratio"]
    assert fa["8"]["ratio"] == pytest.approx(1.0, abs=0.05)
    assert abs(lat["0"]["ratio"] - 1.0) < abs(fa["0"]["ratio"] - 1.0)


def test_robot_state_change_per_action_from_images(raw):
    t = robot_state_changes(raw, TankGrid(400))
    assert set(t) == {"LFE", "RFE", "LP", "RP", "FP", "AF"}
    assert max(t, key=lambda a: t[a]["fore_aft_mm"]) == "AF"
    for a, row in t.items():
        # vision reads a robot pose to ~1.5 mm median (convert report); a long AF step to ~10 %
        assert row["fore_aft_mm"] == pytest.approx(row["fore_aft_mm_gt"], abs=1.5, rel=0.1)


def test_a_configuration_without_trials_is_marked_missing(raw, tmp_path):
    """Every fore-aft 8 cm trial lost: the cell stays in the JSON (null ratio) and the figure marks it."""
    import json
    import shutil

    from diffusivegrain.analysis.preexperiments import figure, missing_trials
    from diffusivegrain.raw import iter_trials, load_manifest

    copy = tmp_path / "raw"
    shutil.copytree(raw, copy)
    gone = [t for t in iter_trials(copy, "pre_spacing") if t.meta["labels"]["direction"] == "fore_aft"
            and t.meta["labels"]["gap_cm"] == 8.0]
    assert len(gone) == 2
    for t in gone:
        shutil.rmtree(t.path)
    ids = load_manifest(copy)["protocols"]["pre_spacing"]
    grid = TankGrid(200)
    t = spacing_table(spacing_displacements(copy, grid, ids),
                      expected={"repeats": 2, "gaps_cm": [0, 8], "directions": ["fore_aft", "lateral"]},
                      missing=missing_trials(copy, "pre_spacing", ids))
    cell = t["directions"]["fore_aft"]["8"]
    assert cell["missing"] and cell["n"] == 0 and cell["ratio"] is None and cell["n_missing"] == 2
    assert not t["directions"]["fore_aft"]["0"]["missing"] and t["directions"]["lateral"]["8"]["n"] == 2
    assert t["missing_trials"] == sorted(g.trial_id for g in gone)
    json.dumps(t, allow_nan=False)  # strict JSON
    figure(t, robot_state_changes(copy, grid), tmp_path / "fig3.png")
    assert (tmp_path / "fig3.png").stat().st_size > 10_000


def test_intervals_bracket_the_means_and_the_table_shows_the_paper_beside_ours(raw):
    import json

    from diffusivegrain.analysis.preexperiments import PAPER_FORE_AFT_RATIO, table_markdown

    grid = TankGrid(400)
    spacing = spacing_table(spacing_displacements(raw, grid))
    robot = robot_state_changes(raw, grid)
    for rows in spacing["directions"].values():
        for row in rows.values():
            lo, hi = row["ratio_ci95"]
            assert lo <= row["ratio"] <= hi
    for a, row in robot.items():
        assert row["n_trials"] == 1 and row["fore_aft_mm_ci95"] is None  # one trial per action: no interval
        assert row["fore_aft_over_paper"] == pytest.approx(row["fore_aft_mm"] / row["paper_fore_aft_mm"])
    json.dumps({"spacing": spacing, "robot": robot}, allow_nan=False)
    md = table_markdown(spacing, robot, simulated=True)
    assert "SIMULATED" in md and f"| {PAPER_FORE_AFT_RATIO[0]:.2f} |" in md
    fa0 = spacing["directions"]["fore_aft"]["0"]
    assert f"| 0 | {fa0['ratio']:.2f} [{fa0['ratio_ci95'][0]:.2f}, {fa0['ratio_ci95'][1]:.2f}] (2) |" in md
    af = robot["AF"]
    assert f"| AF | {af['fore_aft_mm']:.2f} | {af['paper_fore_aft_mm']:.1f} |" in md


def test_the_spacing_interval_widens_with_the_spread_of_the_repeats():
    from diffusivegrain.analysis.preexperiments import SpacingResult

    lone = [SpacingResult("lone", None, r, 40.0, None) for r in range(4)]
    tight = spacing_table(lone + [SpacingResult("fore_aft", 0.0, r, 20.0 + 0.1 * r, None) for r in range(4)])
    loose = spacing_table(lone + [SpacingResult("fore_aft", 0.0, r, 20.0 + 8.0 * (-1) ** r, None) for r in range(4)])
    (tl, th), (ll, lh) = tight["directions"]["fore_aft"]["0"]["ratio_ci95"], loose["directions"]["fore_aft"]["0"]["ratio_ci95"]
    assert th - tl < 0.02 < lh - ll
    one = spacing_table(lone[:1] + [SpacingResult("fore_aft", 0.0, 0, 20.0, None)])
    assert one["directions"]["fore_aft"]["0"]["ratio_ci95"] is None  # one repeat: no interval


def test_a_missing_trial_is_named_and_its_row_says_no_trials(raw, tmp_path):
    """One fore-aft 8 cm configuration gone, and a gap no trial was captured at: the table says
    "no trials" in those cells and names the missing trial ids; the CSV leaves them empty."""
    import shutil

    from diffusivegrain.analysis.preexperiments import missing_trials, table_markdown
    from diffusivegrain.raw import iter_trials, load_manifest
    from diffusivegrain.reporting.page import ratio_vs_gap_csv

    copy = tmp_path / "raw"
    shutil.copytree(raw, copy)
    gone = [t for t in iter_trials(copy, "pre_spacing") if t.meta["labels"]["direction"] == "fore_aft"
            and t.meta["labels"]["gap_cm"] == 8.0]
    for t in gone:
        shutil.rmtree(t.path)
    ids = load_manifest(copy)["protocols"]["pre_spacing"]
    grid = TankGrid(200)
    t = spacing_table(spacing_displacements(copy, grid, ids),
                      expected={"repeats": 2, "gaps_cm": [0, 4, 8], "directions": ["fore_aft", "lateral"]},
                      missing=missing_trials(copy, "pre_spacing", ids))
    md = table_markdown(t, robot_state_changes(copy, grid))
    row8 = next(line for line in md.splitlines() if line.startswith("| 8 |"))
    row4 = next(line for line in md.splitlines() if line.startswith("| 4 |"))
    assert "no trials" in row8.split("|")[2] and row4.count("no trials") == 2
    assert all(g.trial_id in md for g in gone)
    csv = ratio_vs_gap_csv(t).splitlines()
    assert csv[0] == "gap_cm,fore_aft,lateral,paper_fore_aft"
    assert next(line for line in csv if line.startswith("8,")).split(",")[1] == ""


def test_the_stage_writes_its_four_outputs_together_or_not_at_all(raw, tmp_path, monkeypatch):
    """pipeline/preexperiments.py with a trial removed: a failure while building the figure leaves the
    previous run's JSON, CSV, table and figure as they were; the next run writes all four, the
    missing configuration as "no trials"."""
    import contextlib
    import importlib.util
    import shutil
    from pathlib import Path

    from diffusivegrain.raw import iter_trials

    spec = importlib.util.spec_from_file_location(
        "preexperiments_stage", Path(__file__).parents[2] / "pipeline" / "preexperiments.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    copy = tmp_path / "raw"
    shutil.copytree(raw, copy)
    params = {"size": "test", "preexperiments": {"analysis_px": 200},
              "capture": {"raw_dir": str(copy), "protocols": {"pre_spacing": {
                  "repeats": 2, "gaps_cm": [0, 8], "directions": ["fore_aft", "lateral"]}}}}
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(mod, "load_params", lambda path: params)
    monkeypatch.setattr(mod, "stage_run", lambda *a, **k: contextlib.nullcontext(
        type("NoRun", (), {"log_metric": lambda *a: None, "log_metrics": lambda *a: None,
                           "log_artifact": lambda *a: None})()))
    assert mod.main([]) == 0
    reports = tmp_path / "reports" / "test"
    names = ["fig3_pre_experiments.md", "fig3_pre_experiments.png", "fig3_ratio_vs_gap.csv", "pre_experiments.json"]
    before = {n: (reports / n).read_bytes() for n in names}
    for t in iter_trials(copy, "pre_spacing"):
        if t.meta["labels"]["direction"] == "fore_aft" and t.meta["labels"]["gap_cm"] == 8.0:
            shutil.rmtree(t.path)

    def broken_figure(*a, **k):
        raise RuntimeError("figure failed")

    real_figure = mod.figure
    monkeypatch.setattr(mod, "figure", broken_figure)
    with pytest.raises(RuntimeError):
        mod.main([])
    assert sorted(p.name for p in reports.iterdir()) == names  # no temp files left
    assert {n: (reports / n).read_bytes() for n in names} == before
    monkeypatch.setattr(mod, "figure", real_figure)
    assert mod.main([]) == 0
    assert "no trials" in (reports / "fig3_pre_experiments.md").read_text()
    assert all((reports / n).read_bytes() != before[n] for n in names)
