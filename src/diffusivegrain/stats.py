"""Bootstrap intervals over trials: samples of one trial are resampled together and Student-t
intervals for the few-trial pre-experiments."""
from __future__ import annotations

import numpy as np
from scipy.stats import t as student_t


def _trial_index(trials: np.ndarray) -> list[np.ndarray]:
    return [np.flatnonzero(trials == t) for t in np.unique(trials)]


def _resampled_means(values: np.ndarray, trials: np.ndarray, n_boot: int, seed: int) -> np.ndarray:
    groups = _trial_index(trials)
    sums = np.array([values[g].sum() for g in groups])
    counts = np.array([len(g) for g in groups], float)
    rng = np.random.default_rng(seed)
    pick = rng.integers(0, len(groups), size=(n_boot, len(groups)))
    return sums[pick].sum(1) / np.maximum(counts[pick].sum(1), 1)


def bootstrap_ci(values, trials, n_boot: int = 2000, seed: int = 0, level: float = 0.95) -> tuple[float, float]:
    """Percentile interval of the mean of ``values`` (one per observation) over trials resampled
    with replacement. NaN when there is nothing to resample."""
    v, t = np.asarray(values, float), np.asarray(trials)
    if len(v) == 0:
        return float("nan"), float("nan")
    m = _resampled_means(v, t, n_boot, seed)
    a = (1 - level) / 2
    return float(np.quantile(m, a)), float(np.quantile(m, 1 - a))


def paired_bootstrap_ci(a, b, trials, n_boot: int = 2000, seed: int = 0, level: float = 0.95) -> tuple[float, float, float]:
    """Mean of ``a - b`` over the same observations and its interval, trials resampled together:
    (difference, low, high). An interval that excludes 0 tells the two methods apart."""
    d = np.asarray(a, float) - np.asarray(b, float)
    if len(d) == 0:
        return float("nan"), float("nan"), float("nan")
    lo, hi = bootstrap_ci(d, trials, n_boot, seed, level)
    return float(d.mean()), lo, hi


def _t_quantile(k: int, level: float) -> float:
    """Two-sided Student-t quantile at ``level`` with k - 1 degrees of freedom."""
    return float(student_t.ppf(0.5 + level / 2, k - 1))


def t_ci_over_trials(values, trials, level: float = 0.95) -> tuple[float, float]:
    """Student-t interval of the mean of ``values`` with the trials as the units: the observation
    mean +- t(k - 1) * sd(trial means) / sqrt(k), k trials. For few trials (the pre-experiments' 3 per
    action), where a percentile bootstrap has a handful of distinct resamples and runs narrow. NaN
    with fewer than 2 trials."""
    v, tr = np.asarray(values, float), np.asarray(trials)
    groups = _trial_index(tr)
    if len(groups) < 2:
        return float("nan"), float("nan")
    means = np.array([v[g].mean() for g in groups])
    half = float(_t_quantile(len(groups), level) * means.std(ddof=1) / np.sqrt(len(groups)))
    return float(v.mean() - half), float(v.mean() + half)


def ratio_t_ci(num, den, level: float = 0.95) -> tuple[float, float]:
    """Student-t interval of R = mean(num) / mean(den) over k paired units, linearised (the ratio
    estimator's standard error, Cochran 1977, Sec. 6.3): se = sd(num - R den) / (sqrt(k) mean(den)).
    NaN with fewer than 2 pairs or a zero mean denominator."""
    n, d = np.asarray(num, float), np.asarray(den, float)
    if len(n) < 2 or len(n) != len(d) or d.mean() == 0:
        return float("nan"), float("nan")
    r = n.mean() / d.mean()
    se = (n - r * d).std(ddof=1) / (np.sqrt(len(n)) * d.mean())
    half = float(_t_quantile(len(n), level) * se)
    return float(r - half), float(r + half)
