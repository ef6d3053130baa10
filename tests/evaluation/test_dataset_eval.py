"""Scoring, bootstrap intervals and the Table 3 files."""
from __future__ import annotations

import numpy as np
import pytest

from diffusivegrain.evaluation import evaluate_method, load_samples
from diffusivegrain.stats import bootstrap_ci, paired_bootstrap_ci
from diffusivegrain.evaluation.table3 import paired_differences, write_table3
from diffusivegrain.reporting import paper_reference
from diffusivegrain.worldmodels import NoChange


def test_bootstrap_resamples_whole_trials():
    v = np.array([1.0, 1.0, 1.0, 5.0])
    lo, hi = bootstrap_ci(v, np.array([0, 0, 0, 0]))
    assert lo == hi == 2.0  # one trial: nothing to resample
    lo, hi = bootstrap_ci(v, np.array([0, 0, 0, 1]), n_boot=4000)
    assert lo == 1.0 and hi == 5.0  # two trials: either alone, or both
    d, lo, hi = paired_bootstrap_ci(v + 1.0, v, np.array([0, 1, 2, 3]))
    assert d == lo == hi == 1.0  # a constant difference is certain, however noisy the errors


def test_no_change_scores_the_label_displacement(processed):
    samples = load_samples(processed / "experiment.h5", None)
    scores, preds = evaluate_method(NoChange(), samples)
    disp = [np.hypot(*(r - l)) for s in samples for r, l in zip(s.state.obstacles, s.label_obstacles) if l is not None]
    assert len(scores.obstacle_err) == len(disp) > 0
    assert np.allclose(scores.obstacle_err, disp)
    assert (scores.obstacle_moved == (np.asarray(disp) > 5.0)).all()
    rob = [np.hypot(*(s.state.robot[:2] - s.label_robot[:2])) for s in samples
           if s.state.robot is not None and s.label_robot is not None]
    assert np.allclose(scores.robot_err, rob)


def test_table3_files_put_the_paper_beside_ours(processed, tmp_path):
    samples = load_samples(processed / "experiment.h5", None)
    a, _ = evaluate_method(NoChange(), samples)
    b, _ = evaluate_method(NoChange(), samples)
    b.obstacle_err = b.obstacle_err + 10.0  # 1 cm worse on every obstacle
    scores = {"diffusivegrain": a, "no_change": b}
    diffs = paired_differences(scores, n_boot=200)
    assert np.isclose(diffs["no_change"]["obstacle_diff_cm"], 1.0)
    assert np.isclose(diffs["no_change"]["obstacle_diff_lo_cm"], 1.0)
    summ = {k: v.summary(200) for k, v in scores.items()}
    paths = write_table3(tmp_path, summ, diffs, "note", val=summ)
    md = paths[0].read_text()
    assert "Validation split" in md and md.count("| no change |") == 3  # test, paired, validation
    assert "SIMULATED" in md and "no change" in md
    paper = next(r for r in paper_reference()["table3"]["rows"] if r["method"] == "DiffusiveGRAIN")
    assert f"{paper['obstacle_cm']:.2f} ± {paper['obstacle_std_cm']:.2f}" in md
    csv = paths[1].read_text().splitlines()
    assert csv[0].startswith("method,obstacle_cm") and len(csv) == 3
    assert r"\begin{tabular}" in paths[2].read_text()


def test_t_intervals_over_trials_and_of_a_ratio():
    from scipy.stats import t as student_t

    from diffusivegrain.stats import ratio_t_ci, t_ci_over_trials

    # trial means 1, 2, 3 (the second trial has two observations): mean of the 4 observations 2.0
    lo, hi = t_ci_over_trials([1.0, 2.0, 2.0, 3.0], ["a", "b", "b", "c"])
    half = student_t.ppf(0.975, 2) * 1.0 / np.sqrt(3)
    assert (lo, hi) == pytest.approx((2.0 - half, 2.0 + half))
    assert all(np.isnan(t_ci_over_trials([1.0, 2.0], ["a", "a"])))
    # num = R * den exactly: no spread around the ratio
    assert ratio_t_ci([1.0, 2.0, 3.0], [2.0, 4.0, 6.0]) == pytest.approx((0.5, 0.5))
    lo, hi = ratio_t_ci([1.0, 3.0, 2.0, 2.0], [4.0, 4.0, 4.0, 4.0])
    assert lo < 0.5 < hi
    assert all(np.isnan(ratio_t_ci([1.0], [2.0])))
