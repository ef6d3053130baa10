"""The upper bound (the simulator as world model), the random floor and lockstep trials."""
import threading
from pathlib import Path

import numpy as np
import pytest

from diffusivegrain.planning import CostWeights, RandomPolicy, TreeSearch
from diffusivegrain.raw import RawTrial
from diffusivegrain.rig.base import ActionCommand
from diffusivegrain.sim import SimConfig, SimRig
from diffusivegrain.tasks.closed_loop import Limits, Observer
from diffusivegrain.tasks.lockstep import LockstepModel
from diffusivegrain.tasks.policy import planner_factory
from diffusivegrain.tasks.rollouts import run_rollouts
from diffusivegrain.tasks.scoring import score_rollout, stop_reason
from diffusivegrain.tasks.trials import policy_trials
from diffusivegrain.worldmodels import SystemState, get
from diffusivegrain.worldmodels.simulator import WORLD_KEY, SimulatorWorldModel

from planning.doubles import KinematicModel

W = CostWeights()
P = {"target_half_mm": {"locomotion": 30.0, "loco_manipulation": 30.0}, "line_ahead_mm": 90.0, "line_tolerance_mm": 20.0}


def test_simulator_predicts_exactly_the_real_step():
    [pt] = policy_trials("manipulation", 1, 0, 20.0, "simulator", P, W)
    with SimRig(SimConfig()) as rig:
        rig.reset(pt.spec.setup)
        model = get("simulator")(lambda: rig.world)
        state = Observer()(rig.observe(), rig.calibration())
        before = rig.world.ground_truth()
        pred = model.step([state, state], ["AF", "LFE"])
        assert rig.world.ground_truth() == before  # the live world is untouched
        two = model.step([pred[0]], ["RP"])[0]  # rolled on from the predicted world
        rig.execute(ActionCommand("AF"))
        gt = rig.world.ground_truth()
        assert np.allclose(pred[0].robot, gt["robot"])
        assert np.allclose(pred[0].obstacles, [[o["x"], o["y"]] for o in gt["obstacles"]])
        rig.execute(ActionCommand("RP"))
        assert np.allclose(two.robot, rig.world.ground_truth()["robot"])
        assert not np.allclose(pred[1].robot, pred[0].robot)
    assert WORLD_KEY in pred[0].extras


def test_simulator_without_a_rig_says_so():
    with pytest.raises(ValueError, match="no live rig is bound"):
        SimulatorWorldModel().step([SystemState(robot=[300, 140, 1.57], obstacles=[])], ["AF"])


def test_random_floor_is_seeded_uniform_and_never_stops():
    a = [RandomPolicy([0, 1, 2]).plan(None).action for _ in range(1)]
    pa, pb = RandomPolicy([0, 1, 2]), RandomPolicy([0, 1, 2])
    xs = [pa.plan(None).action for _ in range(600)]
    assert xs == [pb.plan(None).action for _ in range(600)] and a[0] == xs[0]
    counts = {k: xs.count(k) for k in set(xs)}
    assert len(counts) == 6 and min(counts.values()) > 60  # each action about 100 of 600


def _method_trial_with_upper_bound(tmp_path, limits: Limits, **reference) -> Path:
    """One locomotion trial of a method (kinematic model) with the upper bound planning beside it."""
    [pt] = policy_trials("locomotion", 1, 0, 20.0, "DiffusiveGRAIN", P, W)
    pl = {"horizon": 1, "mode": "exhaustive"}
    with SimRig(SimConfig()) as rig:
        [path] = run_rollouts(rig, [pt], planner_factory("DiffusiveGRAIN", KinematicModel(), pl),
                              lambda kind: limits, tmp_path, progress=False,
                              make_reference=planner_factory("simulator", None, pl), **reference)
    return path


def test_upper_bound_on_a_method_trial_records_agreement_and_stop_reason(tmp_path):
    limits = Limits(max_steps=2)
    path = _method_trial_with_upper_bound(tmp_path, limits)
    steps = RawTrial(path).steps
    assert len(steps) == 2 and all(s["plan"]["reference"]["action"] in ("AF", "FP", "LP", "RP", "LFE", "RFE")
                                   for s in steps)
    rec = score_rollout(path, W, limits, 20.0)
    assert rec["stop_reason"] in ("step_limit", "success") and len(rec["agrees_with_upper_bound"]) == 2
    assert rec["agrees_with_upper_bound"] == [s["plan"]["action"] == s["plan"]["reference"]["action"] for s in steps]


def test_upper_bound_plans_only_at_the_agreement_steps(tmp_path):
    """With reference steps given, the upper bound plans on the method's state at those steps
    only, and agreement is scored over them."""
    limits = Limits(max_steps=3)
    path = _method_trial_with_upper_bound(tmp_path, limits, reference_steps=(0, 2))
    steps = RawTrial(path).steps
    assert len(steps) == 3 and ["reference" in s["plan"] for s in steps] == [True, False, True]
    rec = score_rollout(path, W, limits, 20.0)
    assert len(rec["agrees_with_upper_bound"]) == 2 and len(rec["upper_bound_actions"]) == 2


def test_stop_reason_order():
    lim = Limits(max_steps=2)
    two = [{"events": []}, {"events": []}]
    assert stop_reason(two, "flip", False, lim) == "flip"
    assert stop_reason(two, None, True, lim) == "success"
    assert stop_reason(two, None, False, lim) == "step_limit"
    assert stop_reason([{"events": ["out_of_tank"]}], None, False, lim) == "out_of_tank"
    assert stop_reason([], None, False, lim) == "no_improvement"


def test_lockstep_makes_one_call_per_level_and_the_same_rollouts(tmp_path):
    trials = policy_trials("locomotion", 3, 0, 20.0, "DiffusiveGRAIN", P, W)
    limits = Limits(max_steps=2)
    alone, shared = KinematicModel(), KinematicModel()
    pl = {"horizon": 2, "mode": "beam", "beam_width": 2}
    with SimRig(SimConfig()) as rig:
        seq = run_rollouts(rig, trials, planner_factory("DiffusiveGRAIN", alone, pl), lambda k: limits,
                           tmp_path / "seq", progress=False)
        lock = run_rollouts(rig, trials, planner_factory("DiffusiveGRAIN", shared, pl), lambda k: limits,
                            tmp_path / "lock", progress=False, lockstep=3, lockstep_model=shared)
    for a, b in zip(seq, lock):
        assert [s["action"] for s in RawTrial(a).steps] == [s["action"] for s in RawTrial(b).steps]
    assert sum(alone.calls) == sum(shared.calls)  # the same predictions...
    assert len(shared.calls) < len(alone.calls) and max(shared.calls) == 3 * 12  # ...in fewer, larger calls


def test_lockstep_waits_for_every_live_member_and_passes_errors():
    class Boom(KinematicModel):
        def step(self, states, actions):
            raise RuntimeError("boom")

    group = LockstepModel(Boom())
    for m in (0, 1):
        group.join(m)
    errors = []

    def call(m):
        try:
            group.for_member(m).step([SystemState(robot=[300.0, 140.0, 1.57], obstacles=[])], ["AF"])
        except RuntimeError as e:
            errors.append(str(e))

    t = threading.Thread(target=call, args=(0,))
    t.start()
    t.join(0.2)
    assert t.is_alive()  # member 1 has not called yet
    group.leave(1)  # it ended: member 0's call goes ahead alone
    t.join(2)
    assert not t.is_alive() and errors == ["boom"]


def test_summary_counts_stop_reasons_and_pools_agreement_over_steps():
    from diffusivegrain.tasks.tables import summarise

    base = {"success": False, "mae_cm": 1.0, "failure": None, "steps": 2, "plan_seconds": [0.5, 1.5]}
    recs = [{**base, "stop_reason": "step_limit", "agrees_with_upper_bound": [True, False]},
            {**base, "stop_reason": "no_improvement", "agrees_with_upper_bound": [True]}]
    s = summarise(recs)
    assert s["stop_reasons"]["step_limit"] == 1 and s["stop_reasons"]["no_improvement"] == 1
    assert abs(s["agreement"] - 2 / 3) < 1e-12 and s["agreement_steps"] == 3 and s["plan_seconds_median"] == 1.0
