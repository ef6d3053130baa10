import pytest

from diffusivegrain.capture import build_plan
from diffusivegrain.config import ParamsError, load_params


def load_params_size(size):
    return load_params("params.yaml", size=size)


def test_paper_size_has_the_papers_trial_counts():
    params = load_params_size("paper")
    plan = build_plan(params["capture"], params["policy"])
    assert len(plan["pre_spacing"]) + len(plan["pre_robot"]) == 75  # Sec. 3
    assert len(plan["manipulator"]) == 240  # 60 x 3 + 10 x 3 x 2
    assert len(plan["robot"]) == 60  # 5 x 3 AF + 3 x 3 x 5
    both = [s for s in plan["manipulator"] if s.labels["legs"] == "both"]
    assert len(both) == 180 and {s.labels["orientation_deg"] for s in both} == {0.0, 15.0, 30.0}
    af = [s for s in plan["robot"] if s.labels["action"] == "AF"]
    assert len(af) == 15


def test_trial_ids_are_deterministic_and_seed_dependent():
    params = load_params_size("smoke")
    c, policy = params["capture"], params["policy"]
    a = [s.trial_id("sim:x") for specs in build_plan(c, policy).values() for s in specs]
    b = [s.trial_id("sim:x") for specs in build_plan(c, policy).values() for s in specs]
    c2 = dict(c, seed=1)
    d = [s.trial_id("sim:x") for specs in build_plan(c2, policy).values() for s in specs]
    assert a == b and len(set(a)) == len(a)
    assert set(a).isdisjoint(d)


@pytest.mark.parametrize("mutate, needle", [
    (lambda c: c.update(seed="zero"), "capture.seed"),
    (lambda c: c.update(slope_deg=50), "capture.slope_deg"),
    (lambda c: c["protocols"].update(bogus={}), "bogus"),
    (lambda c: c["protocols"]["manipulator"].update(steps=0), "capture.protocols.manipulator.steps"),
    (lambda c: c["protocols"]["robot"].pop("af_per_orientation"), "capture.protocols.robot.af_per_orientation"),
    (lambda c: c["protocols"]["experiment"].update(obstacle_kind="boulder"), "obstacle_kind"),
])
def test_bad_params_name_the_key(mutate, needle):
    params = load_params_size("smoke")
    c = params["capture"]
    mutate(c)
    with pytest.raises(ParamsError, match=needle.replace(".", r"\.")):
        build_plan(c, params["policy"])


def test_manipulator_actions_park_the_gantry_so_the_settled_frame_shows_the_obstacles():
    import numpy as np

    from diffusivegrain.sim import SimConfig, SimRig

    params = load_params_size("smoke")
    spec = build_plan(params["capture"], params["policy"])["manipulator"][0]
    assert all(a.park_after for a in spec.actions)
    with SimRig(SimConfig()) as rig:
        rig.reset(spec.setup)
        cmd = spec.actions[0]
        parked = rig.execute(cmd)
        after_parked = rig.observe().depth
        rig.reset(spec.setup)
        rig.execute(type(cmd)(cmd.action, cmd.gantry_xy_mm, cmd.orientation_deg, park_after=False))
        after_in_view = rig.observe().depth
    assert parked.commanded["parked"]
    # the gantry bar is ~120 mm above the sand: nearer the camera, a large patch of smaller depth
    valid = (after_parked > 0) & (after_in_view > 0)
    assert np.sum(valid & (after_in_view < after_parked - 50)) > 500
    assert np.sum(valid & (after_parked < after_in_view - 50)) == 0


def test_the_experiment_set_starts_from_the_policy_tasks_layouts_but_not_their_trials():
    """Trial i takes task i % 3's layout from task_seed, with random actions; the policy stage's own
    trials (policy.seed) start elsewhere, and a task_seed equal to policy.seed is refused."""
    from diffusivegrain.capture.task_layouts import TASKS, task_layout

    params = load_params_size("default")
    c, policy = params["capture"], params["policy"]
    specs = build_plan(c, policy)["experiment"]
    p = c["protocols"]["experiment"]
    assert len(specs) == p["trials"] and {len(s.actions) for s in specs} == {p["steps"]}
    assert [s.labels["task"] for s in specs[:6]] == list(TASKS) * 2
    for i, s in enumerate(specs[:6]):
        setup, _, _ = task_layout(TASKS[i % 3], i // 3, p["task_seed"], 20.0, policy)
        assert s.setup.obstacles == setup.obstacles and s.setup.start_xy_mm == setup.start_xy_mm
        own, _, _ = task_layout(TASKS[i % 3], i // 3, policy["seed"], 20.0, policy)
        assert s.setup.start_xy_mm != own.start_xy_mm
    assert len({a.action for s in specs for a in s.actions}) == 6  # all six actions drawn
    c["protocols"]["experiment"]["task_seed"] = policy["seed"]
    with pytest.raises(ValueError, match=r"capture\.protocols\.experiment\.task_seed"):
        build_plan(c, policy)
    with pytest.raises(ValueError, match="needs the policy section"):
        build_plan(params["capture"])
