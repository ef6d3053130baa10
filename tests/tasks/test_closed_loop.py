"""Closed loop on the simulated rig: planner actions recorded as raw trials, scored from the images."""
import math

import numpy as np
import pytest

from diffusivegrain.planning import CostWeights, GreedySearch, TreeSearch
from diffusivegrain.raw import RawTrial
from diffusivegrain.rig.base import ObstacleSpec, TrialSetup
from diffusivegrain.capture.protocols import TrialSpec
from diffusivegrain.sim import SimConfig, SimRig
from diffusivegrain.tasks.closed_loop import Limits, image_events
from diffusivegrain.tasks.definitions import Task
from diffusivegrain.tasks.rollouts import run_rollouts
from diffusivegrain.tasks.scoring import score_rollout
from diffusivegrain.tasks.trials import PolicyTrial, policy_trials
from diffusivegrain.worldmodels import NoChange

from planning.doubles import KinematicModel

W = CostWeights()
LIMITS = Limits(max_steps=6)


def _locomotion_trial(target=(300.0, 215.0)):
    task = Task("locomotion", W, target, 30.0)
    setup = TrialSetup("robot", 20.0, (ObstacleSpec(450.0, 450.0),), 0.0, (300.0, 140.0), 3)
    labels = {"task": "locomotion", "method": "test", "target_xy_mm": list(target), "target_half_mm": 30.0,
              "line_y_mm": None, "slope_deg": 20.0, "obstacle_kind": "hemisphere"}
    return PolicyTrial(TrialSpec("locomotion", 0, 0, setup, (), labels, stop_on=("flip", "out_of_tank")), task)


def test_image_events():
    lim = Limits(max_steps=10, stall_steps=2, stall_mm=3.0, stall_deg=3.0, wall_margin_mm=40.0)
    assert image_events([(300, 300, 0.0), None], lim) == ["flip"]
    assert image_events([(300, 300, 0.0), (30, 300, 0.0)], lim) == ["out_of_tank"]
    assert image_events([(300, 300, 0.0), (301, 300, 0.01), (301, 301, 0.02)], lim) == ["stall"]
    assert image_events([(300, 300, 0.0), (301, 300, 0.01), (301, 301, 0.2)], lim) == []  # turned: not a stall
    assert image_events([(300, 300, 0.0), (310, 300, 0.0), (311, 300, 0.0)], lim) == []
    still = [(300, 300, 0.0), (301, 300, 0.01), (301, 301, 0.02)]
    assert image_events(still, lim, ["AF", "LP"]) == ["stall"]  # walked and did not move
    assert image_events(still, lim, ["LP", "LFE"]) == []  # excavating in place is not a stall
    assert image_events(still, lim, ["FP", "RFE"]) == []


def test_a_stall_ends_only_the_tasks_with_a_locomotion_goal():
    p = {"max_steps": {"manipulation": 12, "locomotion": 20}, "failure": {"stall_steps": 2, "stall_tasks": ["locomotion"]}}
    still = [(300, 300, 0.0), (301, 300, 0.01), (301, 301, 0.02)]
    assert image_events(still, Limits.from_params(p, "locomotion"), ["AF", "AF"]) == ["stall"]
    held = Limits.from_params(p, "manipulation")  # held by the obstacles it brought down, it still excavates
    assert held.stall_steps == 0 and image_events(still, held, ["AF", "AF"]) == [] and image_events(still, held) == []
    assert image_events([(300, 300, 0.0), None], held) == ["flip"]


def test_sim_rollout_records_plans_and_reaches_an_easy_target(tmp_path):
    rig = SimRig(SimConfig())
    pt = _locomotion_trial()
    with rig:
        paths = run_rollouts(rig, [pt], lambda task, *_: TreeSearch(KinematicModel(), task.cost, horizon=2),
                             lambda kind: LIMITS, tmp_path, progress=False)
        again = run_rollouts(rig, [pt], lambda task, *_: pytest.fail("a recorded trial is not rerun"),
                             lambda kind: LIMITS, tmp_path, progress=False)
    assert again == paths
    trial = RawTrial(paths[0])
    assert 1 <= len(trial.steps) <= LIMITS.max_steps
    for st in trial.steps:  # the plan beside the frames: the chosen action and its predicted poses
        assert st["plan"]["action"] == st["action"] and len(st["plan"]["predicted"]) == 2
        assert st["plan"]["model_steps"] == 6 + 36
    rec = score_rollout(paths[0], W, LIMITS, 20.0)
    assert rec["success"] and rec["gt_success"] and rec["failure"] is None
    assert rec["robot_cm"] < 3.0 and abs(rec["robot_cm"] - rec["gt_robot_cm"]) < 1.0


def test_greedy_stops_when_no_action_lowers_the_cost(tmp_path):
    rig = SimRig(SimConfig())
    pt = _locomotion_trial()
    with rig:
        [path] = run_rollouts(rig, [pt], lambda task, *_: GreedySearch(NoChange(), task.cost),
                              lambda kind: LIMITS, tmp_path, progress=False)
    assert len(RawTrial(path).steps) == 0  # every predicted cost equals the current one: stop
    assert not score_rollout(path, W, LIMITS, 20.0)["success"]


def test_an_obstacle_the_images_never_show_fails_the_score_and_does_not_end_the_trial(tmp_path):
    """Two obstacles placed: one below the line, and one above it that the vision cannot see (a
    9 mm cap, under its detection threshold). The tracks hold the first alone, below the line:
    without the placed count the loop would stop at once on a success the images cannot confirm;
    with it the trial goes on, and the score fails."""
    line_y = 400.0
    setup = TrialSetup("robot", 20.0, (ObstacleSpec(300.0, 300.0, radius_mm=25.0), ObstacleSpec(450.0, 470.0, radius_mm=9.0)),
                       0.0, (300.0, 140.0), 3)
    labels = {"task": "manipulation", "method": "test", "target_xy_mm": None, "target_half_mm": 30.0,
              "line_y_mm": line_y, "slope_deg": 20.0, "obstacle_kind": "hemisphere"}
    recs = {}
    for placed in (0, 2):
        task = Task("manipulation", W, None, 30.0, line_y, 20.0, placed=placed)
        pt = PolicyTrial(TrialSpec("manipulation", placed, 0, setup, (), labels, stop_on=("flip", "out_of_tank")), task)
        with SimRig(SimConfig()) as rig:
            [path] = run_rollouts(rig, [pt], lambda task, *_: TreeSearch(KinematicModel(), task.cost, horizon=1),
                                  lambda kind: Limits(max_steps=2), tmp_path, progress=False)
        recs[placed] = score_rollout(path, W, Limits(max_steps=2), 20.0)
    assert recs[0]["steps"] == 0 and recs[2]["steps"] == 2  # the placed count keeps the loop going
    for rec in recs.values():  # re-scored with the setup's count either way
        assert rec["obstacles_unseen"] == 1 and rec["obstacle_cm"] == 0.0  # the one it sees is below the line
        assert not rec["success"] and not rec["gt_success"]


def test_policy_trials_are_paired_across_methods():
    p = {"target_half_mm": {"locomotion": 30.0, "loco_manipulation": 30.0}, "line_ahead_mm": 90.0, "line_tolerance_mm": 20.0}
    for task in ("manipulation", "locomotion", "loco_manipulation"):
        a = policy_trials(task, 3, 0, 20.0, "GRAIN", p, W)
        b = policy_trials(task, 3, 0, 20.0, "DiffusiveGRAIN", p, W)
        assert [x.spec.setup for x in a] == [y.spec.setup for y in b]
        assert [x.task for x in a] == [y.task for y in b]
        assert len({x.spec.trial_id() for x in a + b}) == 6  # separate trials in the raw store
        for x in a:
            if task != "locomotion":
                assert len(x.spec.setup.obstacles) == 4
                assert all(o.y_mm > x.task.line_y_mm for o in x.spec.setup.obstacles)  # all start above
            assert not x.task.score((x.spec.setup.start_xy_mm[0], x.spec.setup.start_xy_mm[1], math.pi / 2),
                                    np.array([[o.x_mm, o.y_mm] for o in x.spec.setup.obstacles]))["success"]


def test_a_band_too_narrow_for_its_obstacles_is_an_error_naming_the_key():
    p = {"target_half_mm": {"locomotion": 30.0, "loco_manipulation": 30.0}, "line_ahead_mm": 90.0, "line_tolerance_mm": 20.0,
         "geometry": {"manipulation": {"obstacles": 4, "lateral_mm": 50.0, "above_line_mm": [25.0, 75.0]}}}
    with pytest.raises(ValueError, match=r"policy\.geometry\.manipulation.*only \d of its 4 obstacles"):
        policy_trials("manipulation", 3, 0, 20.0, "GRAIN", p, W)


def test_planner_aims_inside_the_success_band_and_scores_to_the_line():
    """With ``line_aim_mm`` the manipulation cost of an obstacle ends inside the success band (its
    target is the line raised by the aim), while success and MAE are still measured to the line."""
    robot = [300.0, 100.0, math.pi / 2]
    line = 300.0
    far = [[500.0, 500.0]]  # a second obstacle far from the robot: its risk term barely changes

    def cost(task, y):
        from diffusivegrain.worldmodels import SystemState
        return float(task.cost([SystemState(robot=robot, obstacles=[[300.0, y]] + far)])[0])

    flat = Task("manipulation", W, None, 30.0, line, 20.0)
    aimed = Task("manipulation", W, None, 30.0, line, 20.0, line_aim_mm=10.0)
    # 5 mm above the line: the line's target still pulls it down, the aimed one does not
    assert cost(flat, line + 5.0) > cost(flat, line - 5.0) + 0.3
    assert cost(aimed, line + 5.0) == pytest.approx(cost(aimed, line - 5.0), abs=0.02)
    # above the aim the aimed target pulls it down as the line's does, 1 cm less
    assert cost(aimed, line + 40.0) - cost(aimed, line + 15.0) == pytest.approx(
        cost(flat, line + 40.0) - cost(flat, line + 15.0), rel=0.05)
    # scored to the line whatever the aim
    assert aimed.score(None, [[300.0, line + 15.0]])["obstacle_cm"] == pytest.approx(1.5)
    assert aimed.score(None, [[300.0, line + 15.0]])["success"]
    assert not aimed.score(None, [[300.0, line + 25.0]])["success"]
    with pytest.raises(ValueError, match="line_aim_mm"):
        Task("manipulation", W, None, 30.0, line, 20.0, line_aim_mm=25.0)


def test_line_aim_is_checked_against_the_tolerance():
    from diffusivegrain.config import validate_section, load_params
    p = load_params()["policy"]
    validate_section("policy", p)
    with pytest.raises(ValueError, match="line_aim_mm"):
        validate_section("policy", {**p, "line_aim_mm": p["line_tolerance_mm"] + 1.0})
