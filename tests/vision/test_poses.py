"""Image-derived poses against the simulator's ground truth, on the vision grid and via poses_from_height."""
from __future__ import annotations

import json
import math

import cv2
import numpy as np

from diffusivegrain.datasets.action_image import ActionImageSpec, render_action
from diffusivegrain.raw import iter_trials
from diffusivegrain.vision import TankGrid, detect, height_map, poses_from_height
from diffusivegrain.vision.evaluate import PoseErrors, goals_met


def test_pose_errors_meet_goals(vision_raw):
    g4, g = TankGrid(400), TankGrid(200)
    robot_frames = true_obstacles = 0
    for proto, has_robot, has_obstacles in (("manipulator", False, True), ("robot", True, False),
                                            ("experiment", True, True)):
        pe = PoseErrors()
        for t in iter_trials(vision_raw, proto):
            for r in t.ground_truth:
                h = cv2.resize(height_map(t.frame(r["frame"]), t.calibration, g4), (200, 200), interpolation=cv2.INTER_AREA)
                pe.add(detect(h, g), r, t.trial_id)
        s = pe.summary()
        robot_frames += s["robot_frames"]
        true_obstacles += s["obstacles_true"]
        met = goals_met(s, has_robot, has_obstacles)
        # position and heading goals hold on the tiny capture; miss and false rates are reported, not asserted
        assert all(v for k, v in met.items() if "missed" not in k and "false" not in k), (proto, s)
        json.dumps(s, allow_nan=False)  # strict JSON
    assert robot_frames >= 6 and true_obstacles >= 6


def test_goals_not_met_when_missing():
    s = PoseErrors().summary()
    assert s["heading_p95_deg"] is None
    assert goals_met(s, has_robot=True, has_obstacles=True) == {k: False for k in goals_met(s, True, True)}
    assert "obstacle_false_per_true" not in goals_met(s, has_robot=False, has_obstacles=False)


def test_poses_from_height_any_resolution(vision_raw):
    t = next(iter_trials(vision_raw, "experiment"))
    r = t.ground_truth[0]
    for px in (96, 400):
        h = height_map(t.frame(r["frame"]), t.calibration, TankGrid(px))
        out = poses_from_height(h, 600.0 / px)
        x, y, phi = out["robot"]
        assert math.hypot(x - r["robot"][0], y - r["robot"][1]) < 10.0
        assert abs((phi - r["robot"][2] + math.pi) % (2 * math.pi) - math.pi) < math.radians(3)
        assert len(out["obstacles"]) >= 1


def test_action_image_geometry():
    g = TankGrid(400)  # 1.5 mm/px
    im = render_action(g, [(300.0, 300.0)], math.pi / 2, ActionImageSpec())
    cov = im.max(0).astype(float) / 255
    # gradient colours: blue at entry (ahead, up-slope = low rows), red at exit
    cols = np.flatnonzero(cov.sum(0) > 0)
    rows = np.flatnonzero(cov.sum(1) > 0)
    assert abs(len(rows) * 1.5 - 120.0) <= 3.0 and abs(len(cols) * 1.5 - 15.0) <= 3.0
    top, bottom = im[:, rows[1], 200], im[:, rows[-2], 200]
    assert top[2] > 200 and top[0] < 20 and bottom[0] > 200 and bottom[2] < 20
    assert im[1].max() == 0  # no green
    # entry 30 mm ahead of the hub (y = 330 -> row 179)
    assert abs(rows[0] - 179) <= 1


def test_an_obstacle_against_the_robots_front_is_read():
    """Ahead of the robot the keep-out zone is the body's rim only: an obstacle resting against
    the front face, where the robot meets obstacles, is found; the wide zone kept behind and
    beside the legs (their thrown sand) would hide it."""
    import dataclasses

    from diffusivegrain.rig import ObstacleSpec, TrialSetup
    from diffusivegrain.sim import SimConfig, SimRig
    from diffusivegrain.vision.poses import VisionConfig

    rig = SimRig(SimConfig())
    rig.connect()
    rig.reset(TrialSetup("robot", 20.0, (ObstacleSpec(300.0, 340.0),), 0.0, (300.0, 250.0), 3))
    gt = rig.ground_truth()
    ob = gt["obstacles"][0]
    assert ob["y"] - gt["robot"][1] < 75.0 + ob["radius"] + 6.0  # touching the front face
    g4, g = TankGrid(400), TankGrid(200)
    h = cv2.resize(height_map(rig.observe().depth, rig.calibration(), g4), (200, 200), interpolation=cv2.INTER_AREA)
    found = detect(h, g).obstacles
    assert len(found) == 1 and math.dist(found[0], (ob["x"], ob["y"])) < 6.0
    wide = dataclasses.replace(VisionConfig(), obstacle_front_pad_mm=VisionConfig().robot_pad_mm)
    assert not any(math.dist(f, (ob["x"], ob["y"])) < 6.0 for f in detect(h, g, wide).obstacles)


def test_keep_out_is_wide_behind_the_robot_and_narrow_ahead():
    """Behind the robot's centre the legs' thrown sand lands 20-40 mm outside the hind legs, so no
    obstacle is sought there; ahead of it obstacles resting 10 mm from the front face are."""
    from diffusivegrain.vision.poses import VisionConfig, _obstacle_keep_out

    g, cfg = TankGrid(200), VisionConfig()
    X, Y = g.xy_mm()
    robot = (300.0, 300.0, math.pi / 2)  # facing up-slope: +y ahead
    seeds = ((np.abs(X - 300.0) <= 75.0) & (np.abs(Y - 300.0) <= 75.0)).astype(np.uint8)  # 15 x 15 cm body
    zone = _obstacle_keep_out(seeds, robot, g, cfg)

    def at(x, y):
        c, r = g.to_px(x, y)
        return bool(zone[int(round(float(r))), int(round(float(c)))])

    assert at(300.0 + 75.0 + 25.0, 300.0 - 60.0) and at(300.0 - 75.0 - 25.0, 300.0 - 60.0)  # beside the hind legs
    assert at(300.0 + 75.0 + 37.0, 300.0 - 60.0)  # spoil farthest out
    assert not at(300.0 - 67.5, 300.0 + 75.0 + 10.0)  # ahead of the left front leg
    assert not at(300.0 + 75.0 + 25.0, 300.0 + 60.0)  # beside the front legs


def test_a_half_buried_obstacle_against_the_front_face_is_read():
    """An obstacle the robot stalls against sinks in the sand its legs dig: a 21 mm hemisphere
    showing its top 12 mm, touching the front face. The body's rim strip is one vision pixel and
    the keep-out may cut part of the cap, so it is still found; with a 5 mm rim it is not when
    slopes are read through a 4.5 mm blur (what remains of the cap shows no steep flank), nor when
    the minimum peak is raised to 12.5 mm."""
    import dataclasses

    from diffusivegrain.vision.poses import VisionConfig

    g = TankGrid(200)
    X, Y = g.xy_mm()
    h = np.zeros(g.shape, np.float32)
    h[(np.abs(X - 300.0) <= 75.0) & (np.abs(Y - 300.0) <= 75.0)] = 78.0  # chassis, facing +y
    h[(np.abs(X - 300.0) <= 25.0) & (np.abs(Y - 333.0) <= 15.0)] = 108.0  # electronics block
    ox, oy, radius, shown = 260.0, 396.0, 21.0, 12.0
    r2 = (X - ox) ** 2 + (Y - oy) ** 2
    cap = np.sqrt(np.clip(radius**2 - r2, 0.0, None)) - (radius - shown)
    h = np.maximum(h, np.where(r2 < radius**2, cap, 0.0)).astype(np.float32)
    found = detect(h, g).obstacles
    assert len(found) == 1 and math.dist(found[0], (ox, oy)) < 3.0, found
    for strict in (dict(body_rim_mm=5.0, flank_blur_mm=4.5), dict(body_rim_mm=5.0, obstacle_peak_mm=12.5)):
        assert detect(h, g, dataclasses.replace(VisionConfig(), **strict)).obstacles == [], strict


def test_a_low_sand_ridge_is_not_a_rock_but_a_low_round_cap_is():
    """Sand pushed ahead of a leg can stand as high as a half-buried rock. A core both elongated and
    flat is sand; a round one is a rock at any relief (the shallow cap of a large rock is flat)."""
    import dataclasses

    from diffusivegrain.vision.poses import VisionConfig

    g = TankGrid(200)
    X, Y = g.xy_mm()

    def mound(a_mm: float, b_mm: float) -> np.ndarray:  # 12 mm high, flat top, sides steeper than sand rests
        r = np.sqrt(((X - 300.0) / a_mm) ** 2 + ((Y - 300.0) / b_mm) ** 2)
        return (12.0 * np.clip((1.15 - r) / 0.3, 0.0, 1.0)).astype(np.float32)

    assert detect(mound(40.0, 20.0), g).obstacles == []  # 80 x 40 mm ridge
    no_test = dataclasses.replace(VisionConfig(), ridge_relief=0.0)
    assert len(detect(mound(40.0, 20.0), g, no_test).obstacles) == 1
    found = detect(mound(20.0, 20.0), g).obstacles  # round, relief 0.6
    assert len(found) == 1 and math.dist(found[0], (300.0, 300.0)) < 2.0, found


def test_a_missed_obstacle_under_a_leg_counts_as_occluded():
    """An obstacle sunk in a leg's pit with the leg resting on it cannot be seen: the surface over
    its centre stands above its top. The same miss with bare sand over it is 'next to the body'."""
    from diffusivegrain.vision.poses import SceneState

    g = TankGrid(200)
    robot = [300.0, 300.0, math.pi / 2]
    ob = {"x": 232.5, "y": 400.0, "radius": 25.0, "z_base": -10.0}  # 40 mm ahead of the left front hub, top at 15 mm
    gt = {"obstacles": [ob], "robot": robot}
    c, r = (int(round(float(v))) for v in g.to_px(ob["x"], ob["y"]))
    for seen_mm, reason in ((40.0, "occluded"), (20.0, "next_to_body")):
        rel = np.zeros(g.shape, np.float32)
        rel[r - 3:r + 4, c - 3:c + 4] = seen_mm
        state = SceneState(obstacles=[], rel=rel, sand_level=np.zeros(g.shape, np.float32),
                           body_mask=np.zeros(g.shape, bool))
        pe = PoseErrors()
        pe.add(state, gt)
        assert pe.missed[reason] == 1 and sum(pe.missed.values()) == 1, (seen_mm, pe.missed)


def test_a_robot_against_a_wall_keeps_its_pose():
    """Next to a wall the rim hides part of the chassis; a rectangle fitted to the seen part leans
    towards the wall's axis (10 deg off at a 100 deg heading, 80 mm from the left wall). The
    chassis' known rectangle placed on what is seen keeps heading and centre."""
    from diffusivegrain.geometry import wrap_angle
    from diffusivegrain.rig import TrialSetup
    from diffusivegrain.sim import SimConfig, SimRig

    rig = SimRig(SimConfig())
    rig.connect()
    g4, g = TankGrid(400), TankGrid(200)
    for x, y, turn in ((89.0, 333.0, 28.0), (85.0, 300.0, 10.0), (90.0, 300.0, -30.0), (300.0, 88.0, 60.0),
                       (510.0, 300.0, 20.0), (80.0, 300.0, 0.0)):
        rig.reset(TrialSetup("robot", 20.0, (), turn, (x, y), 3))
        gx, gy, gphi = rig.ground_truth()["robot"]
        h = cv2.resize(height_map(rig.observe().depth, rig.calibration(), g4), (200, 200), interpolation=cv2.INTER_AREA)
        rx, ry, rphi = detect(h, g).robot
        err_mm, err_deg = math.hypot(rx - gx, ry - gy), abs(math.degrees(wrap_angle(rphi - gphi)))
        assert err_mm < 4.5 and err_deg < 3.5, ((x, y, turn), err_mm, err_deg)


def test_sand_joined_to_the_chassis_at_a_wall_does_not_move_the_robot():
    """A robot pushed against the bottom wall with sand piled above the seed height beside it:
    the pile joins the chassis' seed pixels. Only the chassis above its top plateau is fitted."""
    import dataclasses

    from diffusivegrain.geometry import wrap_angle
    from diffusivegrain.vision.poses import VisionConfig

    g, cfg = TankGrid(200), VisionConfig()
    X, Y = g.xy_mm()
    x0, y0, phi = 360.0, 130.0, math.radians(105.0)
    c, s = math.cos(phi), math.sin(phi)
    along, across = (X - x0) * c + (Y - y0) * s, -(X - x0) * s + (Y - y0) * c
    h = np.zeros(g.shape, np.float32)
    h[(np.abs(along) <= cfg.chassis_length_mm / 2) & (np.abs(across) <= cfg.chassis_width_mm / 2)] = 78.0  # chassis top
    h[(np.abs(along - 33.0) <= 15.0) & (np.abs(across) <= 25.0)] = 108.0  # electronics block, ahead
    pile = (Y < 100.0) & (np.abs(X - 330.0) < 120.0) & (h == 0)  # sand against the wall and the robot's rear
    h[pile] = 60.0 + 10.0 * (100.0 - Y[pile]) / 100.0
    for config, ok in ((cfg, True), (dataclasses.replace(cfg, chassis_joined_frac=1.0), False)):
        x, y, p = detect(h, g, config).robot
        err_mm, err_deg = math.hypot(x - x0, y - y0), abs(math.degrees(wrap_angle(p - phi)))
        assert (err_mm < 3.0 and err_deg < 2.0) == ok, (config.chassis_joined_frac, err_mm, err_deg)


def test_a_flat_rock_is_read_by_its_rim():
    """An irregular rock may stand only 0.55-0.95 of its radius tall: a 21 mm half-ellipsoid 12 mm
    tall on flat sand. Its rim is steep only over a few millimetres, which the flank test sees
    through the 2.25 mm blur and not through 4.5 mm."""
    import dataclasses

    from diffusivegrain.vision.poses import VisionConfig

    g = TankGrid(200)
    X, Y = g.xy_mm()
    radius, tall = 21.0, 12.0
    r2 = (X - 300.0) ** 2 + (Y - 380.0) ** 2
    h = np.where(r2 < radius**2, tall * np.sqrt(np.clip(1.0 - r2 / radius**2, 0.0, None)), 0.0).astype(np.float32)
    found = detect(h, g).obstacles
    assert len(found) == 1 and math.dist(found[0], (300.0, 380.0)) < 3.0, found
    assert detect(h, g, dataclasses.replace(VisionConfig(), flank_blur_mm=4.5)).obstacles == []
