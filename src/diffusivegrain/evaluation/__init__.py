"""Dataset evaluation of the world models (paper Table 3, appendix "Additional Baselines")."""
from .dataset_eval import EvalSample, MethodScores, evaluate_method, load_samples, score_predictions

__all__ = ["EvalSample", "MethodScores", "evaluate_method", "load_samples", "score_predictions"]
