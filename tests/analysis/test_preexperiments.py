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
