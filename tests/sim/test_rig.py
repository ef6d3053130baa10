"""The simulated rig through the Rig interface: determinism, magnitudes, robot action ordering."""
import math
import pathlib

import numpy as np
import pytest

from diffusivegrain.rig import ActionCommand, ObstacleSpec, TrialSetup
from diffusivegrain.sim import SimConfig, SimRig


@pytest.fixture(scope="module")
def rig():
    r = SimRig(SimConfig())
    r.connect()
    return r


def run_manipulator(rig, seed, obstacles, hub=(300.0, 265.0), leg="left", steps=1):
    rig.reset(TrialSetup("manipulator", 20.0, tuple(obstacles), 0.0, (hub[0] + 75, hub[1]), seed))
    frames = [rig.observe().depth]
    for _ in range(steps):
        rig.execute(ActionCommand(leg, (hub[0] + 75, hub[1]), 0.0))
        frames.append(rig.observe().depth)
    return frames, rig.ground_truth()


def test_same_seed_gives_the_same_frames(rig):
    a, _ = run_manipulator(rig, 7, [ObstacleSpec(300, 330)], steps=2)
    b, _ = run_manipulator(rig, 7, [ObstacleSpec(300, 330)], steps=2)
    c, _ = run_manipulator(rig, 8, [ObstacleSpec(300, 330)], steps=2)
    for x, y in zip(a, b):
        assert x.tobytes() == y.tobytes()
    assert a[-1].tobytes() != c[-1].tobytes()


def test_signature_covers_settings_and_the_physics_version_not_the_source(monkeypatch):
    import diffusivegrain.sim.rig as simrig

    base = SimRig(SimConfig()).signature()
    assert SimRig(SimConfig.from_dict({"sand": {"relax": 0.3}})).signature() != base
    assert SimRig(SimConfig.from_dict({"sand": {"stop_rule": "outflow"}})).signature() != base
    monkeypatch.setattr(pathlib.Path, "read_bytes", lambda self: b"# an edited comment")
    assert SimRig(SimConfig()).signature() == base  # editing sim/ source alone keeps the trial ids
    monkeypatch.setattr(simrig, "PHYSICS_VERSION", simrig.PHYSICS_VERSION + 1)
    assert SimRig(SimConfig()).signature() != base  # a physics change gives new trial ids


def test_reset_clears_the_previous_trials_events(rig):
    rig.reset(TrialSetup("robot", 20.0, (ObstacleSpec(232.5, 285.0),), 0.0, (300.0, 200.0), 3))
    rig.execute(ActionCommand("AF"))
    assert any(e.startswith("leg_obstacle_contact") for e in rig.ground_truth()["events"])
    rig.reset(TrialSetup("robot", 20.0, (), 0.0, (300.0, 200.0), 3))
    assert rig.ground_truth()["events"] == []


def test_depth_frames_look_like_a_d435(rig):
    rig.reset(TrialSetup("robot", 20.0, (), 0.0, (300.0, 200.0), 1))
    d = rig.observe().depth
    cal = rig.calibration()
    assert d.dtype == np.uint16 and d.shape == (cal.height, cal.width) == (480, 848)
    centre = d[100:180, 480:600].astype(float)  # bare sand up-slope of the robot, ~600 mm away
    assert 590 < np.median(centre[centre > 0]) < 610
    assert 0.5 < centre[centre > 0].std() < 4.0  # stereo noise ~ z^2, 1 mm quantisation
    row = d[311]
    robot_cols = np.nonzero((row > 0) & (row < 540))[0]
    left = robot_cols.min()
    assert (row[left - 6 : left] == 0).any()  # stereo shadow beside the raised body


def test_a_manipulator_trial_starts_with_the_gantry_parked_out_of_view(rig):
    rig.reset(TrialSetup("manipulator", 20.0, (ObstacleSpec(300, 300),), 0.0, None, 1))
    tank = (slice(60, 420), slice(240, 610))  # inside the tank walls
    d = rig.observe().depth[tank].astype(float)
    assert d[d > 0].min() > 600 - 40  # nothing above the 22 mm obstacle: the 95 mm bar is out of view
    res = rig.execute(ActionCommand("left", (375.0, 250.0), 0.0))
    assert not res.commanded.get("parked")
    d = rig.observe().depth[tank].astype(float)
    assert d[d > 0].min() < 600 - 80  # the gantry stays over the tank without park_after
    with pytest.raises(ValueError, match="start_xy_mm"):
        rig.reset(TrialSetup("robot", 20.0, (), 0.0, None, 1))


def test_obstacle_near_the_leg_moves_centimetres(rig):
    _, gt = run_manipulator(rig, 1, [ObstacleSpec(300, 315)])  # 5 cm up-slope of the hub, no contact
    o = gt["obstacles"][0]
    assert 10 < math.hypot(o["x"] - 300, o["y"] - 315) < 120  # at least the untouched-move target


def test_terrain_memory_same_pose_same_action_different_outcome(rig):
    moves = []
    for seed in (1, 2, 3, 4, 5):  # five terrain histories, one obstacle pose the leg does not touch, one action
        _, gt = run_manipulator(rig, seed, [ObstacleSpec(300, 315)])
        o = gt["obstacles"][0]
        moves.append(math.hypot(o["x"] - 300, o["y"] - 315))
    assert min(moves) > 5.0
    assert np.std(moves) > 0.05 * np.mean(moves)  # terrain alone spreads the outcome


def robot_change(rig, action, seed):
    rig.reset(TrialSetup("robot", 20.0, (), 0.0, (300.0, 200.0), seed))
    x0, y0, p0 = rig.world.robot.as_list()
    rig.execute(ActionCommand(action))
    x1, y1, p1 = rig.world.robot.as_list()
    fwd = (x1 - x0) * math.cos(p0) + (y1 - y0) * math.sin(p0)
    lat = (x1 - x0) * math.sin(p0) - (y1 - y0) * math.cos(p0)
    return abs(fwd), abs(lat), abs(math.degrees(p1 - p0))


def test_robot_state_change_follows_the_paper_ordering(rig):
    actions = ("LFE", "RFE", "LP", "RP", "FP", "AF")
    ch = {a: np.mean([robot_change(rig, a, s) for s in (1, 2, 3)], axis=0) for a in actions}
    fwd = {a: ch[a][0] for a in actions}
    yaw = {a: ch[a][2] for a in actions}
    assert max(fwd, key=fwd.get) == "AF"
    assert 10.0 <= fwd["AF"] <= 100.0  # 1-10 cm per action
    assert sorted(yaw, key=yaw.get)[-2:] in (["LP", "RP"], ["RP", "LP"])
    for a in ("FP", "LFE", "RFE"):
        assert fwd[a] < 0.25 * fwd["AF"] and yaw[a] < 0.5 * min(yaw["LP"], yaw["RP"])
    for a in ("LP", "RP"):
        assert fwd[a] < 0.5 * fwd["AF"]
    # a pair pivots about the heavier (hind) planted leg, so the body also shifts sideways
    lat = {a: ch[a][1] for a in actions}
    assert sorted(lat, key=lat.get)[-2:] in (["LP", "RP"], ["RP", "LP"])


def test_slope_shifts_leg_load_down_slope():
    from diffusivegrain.sim.world import Pose, SimWorld

    flat = SimWorld(SimConfig(), 0.0, np.random.default_rng(0))
    assert all(v == pytest.approx(1.0) for v in flat.leg_loads(Pose(300, 300, math.pi / 2)).values())
    w = SimWorld(SimConfig(), 20.0, np.random.default_rng(0))
    up = w.leg_loads(Pose(300, 300, math.pi / 2))  # facing up-slope: the hind legs carry more
    assert sum(up.values()) == pytest.approx(4.0)
    assert up["LH"] == pytest.approx(up["RH"]) and up["LF"] == pytest.approx(up["RF"])
    shift = math.tan(math.radians(20.0)) * SimConfig().robot.com_height_mm / SimConfig().robot.leg_y_mm
    assert up["LH"] == pytest.approx(1.0 + shift) and up["LF"] == pytest.approx(1.0 - shift)


def test_planted_legs_hold_the_body_on_the_slope():
    """Static friction of a planted leg holds its share of the weight (tan 24 deg < mu): a robot
    with no leg turning stays put, and one front leg turning still gains ground up the slope."""
    from diffusivegrain.sim.world import BODY_LEG_OFFSETS, Pose, SimWorld

    w = SimWorld(SimConfig(), 24.0, np.random.default_rng(0))
    w.groom()
    pose = Pose(300.0, 250.0, math.pi / 2)
    R = w.cfg.robot
    legs = w.leg_positions(pose, tuple(BODY_LEG_OFFSETS), R.leg_x_mm, R.leg_y_mm)
    assert np.allclose(w._body_motion(pose, (), legs), 0.0)
    single = np.mean([w._body_motion(pose, ("LF",), legs)[1] for _ in range(20)])
    assert single > 0.0
    across = w.leg_loads(Pose(300, 300, 0.0))  # facing +x: the right side is down-hill
    assert across["RF"] > across["LF"] and across["RH"] > across["LH"]


def test_leg_on_an_obstacle_in_the_danger_zone_stalls_or_flips(rig):
    free = robot_change(rig, "AF", 1)[0]
    # a hemisphere right under the front-left leg's sweep, straight ahead of the heading
    rig.reset(TrialSetup("robot", 20.0, (ObstacleSpec(232.5, 280.0, radius_mm=22.0),), 0.0, (300.0, 200.0), 1))
    before = rig.world.robot.as_list()
    res = rig.execute(ActionCommand("AF"))
    assert any(e.startswith("leg_obstacle_contact:LF") for e in res.events)
    assert "stall" in res.events or "flip" in res.events
    moved = math.hypot(rig.world.robot.x - before[0], rig.world.robot.y - before[1])
    assert moved < 0.75 * free  # the stalled interaction does not advance the body


def test_robot_leaving_the_tank_is_an_event(rig):
    rig.reset(TrialSetup("robot", 20.0, (), 0.0, (300.0, 520.0), 1))
    events = []
    for _ in range(6):
        events += rig.execute(ActionCommand("AF")).events
    assert "out_of_tank" in events
