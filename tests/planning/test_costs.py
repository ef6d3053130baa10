"""Costs against values computed by hand from the paper's formulas (cm units, paper weights)."""
import math

import numpy as np
import pytest

from diffusivegrain.planning.costs import (
    CostWeights, ang_factor, line_targets, loco_manipulation_cost, locomotion_cost, manipulation_cost, risk_cost,
    target_cost,
)

W = CostWeights()
E_PI = 23.140692632779267  # exp(alpha * beta) = exp(4 * pi / 4)
ROBOT = np.array([[0.0, 0.0, 0.0]])  # at the origin facing +x
OBST = np.array([[[20.0, 0.0], [0.0, 30.0]]])  # dead ahead at 2 cm; 90 deg left at 3 cm
# C_rs = e^pi / 2 + 1 / 3
C_RS = E_PI / 2 + 1 / 3


def test_ang_factor_inside_edge_and_outside_the_cone():
    assert ang_factor(0.0, W) == pytest.approx(E_PI)
    assert ang_factor(math.pi / 4, W) == pytest.approx(1.0)  # |D| = beta: exp(0)
    assert ang_factor(-0.5, W) == pytest.approx(math.exp(4 * (math.pi / 4 - 0.5)))
    assert ang_factor(math.pi / 2, W) == 1.0
    assert ang_factor(2 * math.pi, W) == pytest.approx(E_PI)  # wrapped


def test_risk_cost_hand_values_and_mask():
    assert risk_cost(ROBOT, OBST, None, W) == pytest.approx([C_RS])
    extra = np.concatenate([OBST, [[[10.0, 0.0]]]], axis=1)
    assert risk_cost(ROBOT, extra, [[True, True, False]], W) == pytest.approx([C_RS])  # masked out
    assert risk_cost(ROBOT, extra, None, W) == pytest.approx([C_RS + E_PI / 1.0])


def test_risk_cost_wraps_heading_across_pi():
    robot = np.array([[0.0, 0.0, math.pi - 0.1]])  # facing almost -x
    obst = np.array([[[-20.0, 1e-9]]])  # atan2 = pi: D = 0.1 after wrapping, not 2 pi - 0.1
    assert risk_cost(robot, obst, None, W) == pytest.approx([math.exp(math.pi - 0.4) / 2])


def test_target_and_locomotion_cost():
    assert target_cost(ROBOT, [30.0, 40.0], W) == pytest.approx([5.0])
    assert locomotion_cost(ROBOT, OBST, None, [30.0, 40.0], W) == pytest.approx([0.6 * 5 + 0.4 * C_RS])


def test_line_targets_and_manipulation_cost():
    tgt = line_targets(OBST, 15.0)
    np.testing.assert_allclose(tgt, [[[20.0, 0.0], [0.0, 15.0]]])  # below stays; above projects onto y=15
    # placement: 0 + 1.5 cm
    assert manipulation_cost(ROBOT, OBST, None, tgt, W) == pytest.approx([0.8 * 1.5 + 0.2 * C_RS])


def test_loco_manipulation_cost_and_batch():
    c_l, c_m = 0.6 * 5 + 0.4 * C_RS, 0.8 * 1.5 + 0.2 * C_RS
    robots = np.array([[0.0, 0.0, 0.0], [30.0, 40.0, math.pi / 2]])
    obst = np.repeat(OBST, 2, axis=0)
    got = loco_manipulation_cost(robots, obst, None, [30.0, 40.0], line_targets(obst, 15.0), W)
    # second candidate: on target; obstacles at (-1, -4) and (-3, -1) cm, both outside the cone
    rs2 = 1 / math.hypot(1, 4) + 1 / math.hypot(3, 1)
    assert got == pytest.approx([0.4 * c_l + 0.6 * c_m, 0.4 * (0.4 * rs2) + 0.6 * (1.2 + 0.2 * rs2)])


def test_weights_from_params_refuse_unknown_and_non_numbers():
    assert CostWeights.from_params({"w1": 0.5}).w1 == 0.5
    with pytest.raises(ValueError, match=r"planning.costs: unknown key\(s\) \['w7'\]"):
        CostWeights.from_params({"w7": 1})
    with pytest.raises(ValueError, match="planning.costs.alpha must be a number"):
        CostWeights.from_params({"alpha": "four"})
