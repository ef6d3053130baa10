import pytest

from diffusivegrain.capture import build_plan
from diffusivegrain.config import ParamsError, load_params


def load_params_size(size):
    return load_params("params.yaml", size=size)


def test_paper_size_has_the_papers_trial_counts():
    plan = build_plan(load_params_size("paper")["capture"])
    assert len(plan["pre_spacing"]) + len(plan["pre_robot"]) == 75  # Sec. 3
    assert len(plan["manipulator"]) == 240  # 60 x 3 + 10 x 3 x 2
    assert len(plan["robot"]) == 60  # 5 x 3 AF + 3 x 3 x 5
    both = [s for s in plan["manipulator"] if s.labels["legs"] == "both"]
    assert len(both) == 180 and {s.labels["orientation_deg"] for s in both} == {0.0, 15.0, 30.0}
    af = [s for s in plan["robot"] if s.labels["action"] == "AF"]
    assert len(af) == 15


def test_trial_ids_are_deterministic_and_seed_dependent():
    c = load_params_size("smoke")["capture"]
    a = [s.trial_id("sim:x") for specs in build_plan(c).values() for s in specs]
    b = [s.trial_id("sim:x") for specs in build_plan(c).values() for s in specs]
    c2 = dict(c, seed=1)
    d = [s.trial_id("sim:x") for specs in build_plan(c2).values() for s in specs]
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
    c = load_params_size("smoke")["capture"]
    mutate(c)
    with pytest.raises(ParamsError, match=needle.replace(".", r"\.")):
        build_plan(c)


def test_manipulator_actions_park_the_gantry_so_the_settled_frame_shows_the_obstacles():
    import numpy as np

    from diffusivegrain.sim import SimConfig, SimRig

    spec = build_plan(load_params_size("smoke")["capture"])["manipulator"][0]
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
