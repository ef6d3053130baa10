"""The shared conventions: body frame, pose deltas, action ids, and a pose drawn and read back."""
import math

import numpy as np
import pytest

from diffusivegrain.datasets.action_image import ActionImageSpec, action_image
from diffusivegrain.geometry import (ACTION_IDS, ACTION_NAMES, ROBOT_ACTIONS, TANK_MM, apply_pose_delta,
                                     body_to_tank, circular_mean, leg_hubs, match, pose_delta, wrap_angle)
from diffusivegrain.vision.grid import TankGrid


def test_body_frame_right_and_forward():
    # facing up-slope (phi = pi/2): forward is +y, right is +x
    assert body_to_tank((100.0, 200.0, math.pi / 2), 10.0, 0.0) == pytest.approx((110.0, 200.0))
    assert body_to_tank((100.0, 200.0, math.pi / 2), 0.0, 10.0) == pytest.approx((100.0, 210.0))
    lf, rf = leg_hubs("robot", (300.0, 300.0, math.pi / 2), "FP")
    assert lf[0] < 300.0 < rf[0] and lf[1] > 300.0


def test_pose_delta_round_trip_and_wrap():
    p0 = np.array([100.0, 50.0, 3.0])
    p1 = np.array([120.0, 40.0, -3.0])
    d = pose_delta(p0, p1)
    assert abs(d[2]) < 0.3  # across the +-pi seam, not 6 rad
    assert apply_pose_delta(p0, d) == pytest.approx(p1)
    assert wrap_angle(math.pi) == pytest.approx(-math.pi)
    assert circular_mean(3.0, -3.0) == pytest.approx(math.pi, abs=1e-9) or \
        circular_mean(3.0, -3.0) == pytest.approx(-math.pi, abs=1e-9)


def test_action_ids_are_the_papers_indicator():
    assert [ACTION_IDS[a] for a in ROBOT_ACTIONS] == list(range(6))
    assert ACTION_NAMES[ACTION_IDS["both"]] == "both"


def test_a_pose_drawn_into_the_action_image_reads_back():
    grid = TankGrid(200, TANK_MM)
    pose = (250.0, 320.0, math.radians(70.0))
    img = action_image(grid, "robot", pose, "LFE", ActionImageSpec())
    lit = img.max(axis=0) > 0
    rows, cols = np.nonzero(lit)
    xs, ys = grid.to_mm(cols, rows)
    w = img.max(axis=0)[rows, cols].astype(float)
    centre = np.array([np.average(xs, weights=w), np.average(ys, weights=w)])
    # the strip spans ahead_mm in front of the hub to 120 mm behind it: its centre is 30 mm behind
    hub = np.array(leg_hubs("robot", pose, "LFE")[0])
    fwd = np.array([math.cos(pose[2]), math.sin(pose[2])])
    expected = hub + fwd * (30.0 - 120.0 / 2)
    assert np.linalg.norm(centre - expected) < grid.mm_per_px
    # blue (entry) lies ahead of red (exit) along the heading
    blue = np.array(grid.to_mm(*np.nonzero(img[2].T > 200)))
    red = np.array(grid.to_mm(*np.nonzero(img[0].T > 200)))
    assert (blue.mean(axis=1) - red.mean(axis=1)) @ fwd > 60.0


def test_match_gates_far_pairs():
    pairs = match([(0.0, 0.0), (100.0, 0.0)], [(1.0, 0.0), (500.0, 0.0)], 40.0)
    assert pairs == [(0, 0, 1.0)]
