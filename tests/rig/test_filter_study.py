"""Filter defaults keep obstacle heights on the synthetic recording; the temporal filter lags moving sand
and is skipped for frames read during an action."""
from __future__ import annotations

import pytest

from diffusivegrain.rig.filter_study import SETTINGS, STILL_FRAMES, measure, write_recording

AUTHORS = "authors: spatial 2 passes a0.5 d20 + temporal a0.4 d20"


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    return write_recording(tmp_path_factory.mktemp("filters") / "filters.db3", n_frames=STILL_FRAMES + 12)


def test_default_filters_keep_heights(recording):
    m = measure(recording, SETTINGS["default (RealSenseConfig())"])
    assert abs(m["plane_bias_mm"]) < 0.5 and abs(m["hemisphere_top_mm"]) < 1.0
    assert m["plane_noise_mm"] < 0.8  # the raw noise is 1 mm: still smoothing
    assert abs(m["bump_lag_px"]) < 0.3


def test_authors_filters_flatten_and_lag(recording):
    m = measure(recording, SETTINGS[AUTHORS])
    assert m["plane_bias_mm"] > 1.5 and m["hemisphere_top_mm"] > 4.0 and m["bump_lag_px"] > 1.0
    during = measure(recording, {**SETTINGS[AUTHORS], "during_action": True})
    assert abs(during["bump_lag_px"]) < 0.3  # no temporal filter on frames taken while the legs turn
