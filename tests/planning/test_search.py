"""Tree search against brute force on a world model with hand-checkable dynamics."""
import itertools
import math

import numpy as np
import pytest

from diffusivegrain.planning import CostWeights, GreedySearch, TreeSearch, planner_from_params
from diffusivegrain.planning.search import ACTIONS
from diffusivegrain.tasks.definitions import Task
from diffusivegrain.worldmodels import NoChange, SystemState

from .doubles import KinematicModel

TASK = Task("locomotion", CostWeights(), target_xy_mm=(360.0, 300.0))
START = SystemState(robot=[300.0, 200.0, math.pi / 2], obstacles=[[250.0, 400.0]])


def brute_force(model, task, state, horizon=4, gamma=0.8):
    best = (np.inf, None)
    for seq in itertools.product(ACTIONS, repeat=horizon):
        s, total = state, 0.0
        for t, a in enumerate(seq):
            s = model.predict(s, a)
            total += gamma ** t * task.cost([s])[0]
        best = min(best, (total, seq))
    return best


def test_exhaustive_rolls_level_by_level_and_finds_the_optimum():
    m = KinematicModel()
    plan = TreeSearch(m, TASK.cost, horizon=4, gamma=0.8, batch_size=10_000).plan(START)
    assert m.calls == [6, 36, 216, 1296] and plan.model_steps == 1554
    cost, seq = brute_force(KinematicModel(), TASK, START)
    assert plan.sequence == list(seq) and plan.cost == pytest.approx(cost)
    assert plan.action == seq[0] and len(plan.predicted) == 4
    s = START
    for a, p in zip(seq, plan.predicted):  # predicted poses are the model's along the chosen sequence
        s = KinematicModel().predict(s, a)
        np.testing.assert_allclose(p.robot, s.robot)
    assert plan.first_costs[plan.action] == pytest.approx(cost) == min(plan.first_costs.values())


def test_batches_are_capped_by_batch_size():
    m = KinematicModel()
    TreeSearch(m, TASK.cost, horizon=2, batch_size=8).plan(START)
    assert m.calls == [6, 8, 8, 8, 8, 4] and max(m.calls) <= 8


def test_beam_expands_k_per_level_and_equals_exhaustive_when_wide():
    m = KinematicModel()
    beam = TreeSearch(m, TASK.cost, horizon=4, beam_width=3, batch_size=10_000).plan(START)
    assert m.calls == [6, 18, 18, 18] and beam.model_steps == 60
    wide = TreeSearch(KinematicModel(), TASK.cost, beam_width=6 ** 3, batch_size=10_000).plan(START)
    full = TreeSearch(KinematicModel(), TASK.cost, batch_size=10_000).plan(START)
    assert wide.sequence == full.sequence and wide.cost == pytest.approx(full.cost)
    assert beam.cost >= full.cost - 1e-12  # a beam never beats the exhaustive optimum


def test_greedy_moves_toward_the_target_and_stops_when_nothing_lowers_the_cost():
    ahead = Task("locomotion", CostWeights(), target_xy_mm=(300.0, 400.0))
    plan = GreedySearch(KinematicModel(), ahead.cost).plan(START)
    assert plan.action == "AF" and plan.model_steps == 6
    stop = GreedySearch(NoChange(), ahead.cost).plan(START)
    assert stop.action is None and stop.sequence == []
    at_target = SystemState(robot=[300.0, 400.0, math.pi / 2], obstacles=[])
    assert GreedySearch(KinematicModel(), ahead.cost).plan(at_target).action is None  # every move leaves it


def test_planner_from_params_and_bad_settings():
    p = {"horizon": 4, "gamma": 0.8, "beam_width": 2, "batch_size": 64}
    assert planner_from_params(NoChange(), TASK.cost, p, "beam").beam_width == 2
    assert planner_from_params(NoChange(), TASK.cost, p, "exhaustive").beam_width is None
    assert isinstance(planner_from_params(NoChange(), TASK.cost, p, "greedy"), GreedySearch)
    with pytest.raises(ValueError, match="planning.mode must be"):
        planner_from_params(NoChange(), TASK.cost, p, "mcts")
    with pytest.raises(ValueError, match="gamma"):
        TreeSearch(NoChange(), TASK.cost, gamma=0.0)
