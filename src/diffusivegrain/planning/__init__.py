"""Planning: the paper's costs and receding-horizon search over a world model's action tree."""
from .costs import CostWeights, line_targets, loco_manipulation_cost, locomotion_cost, manipulation_cost, risk_cost
from .search import GreedySearch, Plan, RandomPolicy, TreeSearch, planner_from_params

__all__ = ["CostWeights", "GreedySearch", "Plan", "RandomPolicy", "TreeSearch", "line_targets", "loco_manipulation_cost",
           "locomotion_cost", "manipulation_cost", "planner_from_params", "risk_cost"]
