"""Fig. 10 on the spacing trials: pairs only, both obstacles, per direction and pooled."""
import numpy as np

from diffusivegrain.evaluation.fig10 import errors_by_gap, fig10_figure, spacing_samples


def test_errors_by_gap_counts_both_obstacles_of_each_pair(processed, tmp_path):
    samples = spacing_samples(processed / "spacing.h5", processed.parent / "raw")
    assert {s["direction"] for s in samples} == {"fore_aft", "lateral"}  # the lone trial is left out
    assert {s["gap_cm"] for s in samples} == {0.0, 8.0}
    assert all(len(s["obstacles"]) == 2 for s in samples)
    still = [s["obstacles"] for s in samples]  # "no change": the error is how far each obstacle moved
    res = errors_by_gap(samples, still)
    for g in (0.0, 8.0):
        moved = [np.hypot(*(o - l)) / 10 for s in samples if s["gap_cm"] == g
                 for o, l in zip(s["obstacles"], s["label"]) if l is not None]
        assert np.isclose(res["all"][g], np.mean(moved))
    assert set(res) == {"all", "fore_aft", "lateral"}
    path = fig10_figure({"GRAIN": res, "DiffusiveGRAIN": res}, tmp_path / "fig10.png")
    assert path.stat().st_size > 10_000
    res["fore_aft_up"] = dict(res["fore_aft"])  # the default size's third direction draws too
    assert fig10_figure({"GRAIN": res, "DiffusiveGRAIN": res}, tmp_path / "fig10b.png").stat().st_size > 10_000
