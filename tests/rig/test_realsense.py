"""RealSense path end to end: software_device -> .db3 -> rs.pipeline -> filters -> camera class."""
from __future__ import annotations

import numpy as np
import pytest

from diffusivegrain.rig.emulators.realsense_synth import FIRMWARE, SERIAL, synthetic_depth
from diffusivegrain.rig.errors import CameraTimeoutError, DevicePortError
from diffusivegrain.rig.realsense import HoleFillingConfig, RealSenseCamera, RealSenseConfig, SpatialFilterConfig, \
    TemporalFilterConfig

NO_FILTERS = dict(spatial=SpatialFilterConfig(enabled=False), temporal=TemporalFilterConfig(enabled=False),
                  hole_filling=HoleFillingConfig(enabled=False))


def _cam(path, **kw):
    kw.setdefault("warmup_frames", 2)
    kw.setdefault("frames_per_observation", 1)
    kw.setdefault("frame_timeout_ms", 300)
    return RealSenseCamera(RealSenseConfig(source="file", file=str(path), **kw))


def test_playback_exact_depth_and_metadata(db3):
    with _cam(db3, **NO_FILTERS) as cam:
        i = cam.info
        assert (i.serial, i.firmware, i.width, i.height) == (SERIAL, FIRMWARE, 848, 480)
        assert i.depth_scale_m == pytest.approx(0.001)
        assert (i.fx, i.cx, i.cy) == pytest.approx((427.0, 423.5, 239.5))
        f = cam.read()
        assert f.frame_number == 2  # two warm-up frames dropped
        assert f.depth.dtype == np.uint16 and f.depth.shape == (480, 848)
        np.testing.assert_array_equal(f.depth, synthetic_depth(848, 480, 2))
        f = cam.read()
        np.testing.assert_array_equal(f.depth, synthetic_depth(848, 480, 3))
        assert f.depth[0, 0] == 601 and f.depth[240, 424] == 551  # plane 600 - ramp 20 - disc 30 + odd frame 1


def test_authors_filters_keep_depth(db3):
    cam = _cam(db3, spatial=SpatialFilterConfig(True, 2, 0.5, 20), temporal=TemporalFilterConfig(True, 0.4, 20))
    with cam:
        for _ in range(3):
            f = cam.observe()
        exp = synthetic_depth(848, 480, f.frame_number).astype(int)
        err = np.abs(f.depth.astype(int) - exp)
        assert (f.depth > 0).all()  # hole filling leaves no zeros
        # measured: librealsense's spatial filter shifts the 1 mm staircase ramp by up to 2 mm (0 at the left edge)
        # (a frameset lost on playback changes the temporal history, hence max 3)
        assert np.median(err) <= 2 and err.max() <= 3


def test_end_of_recording_is_a_frame_timeout(db3):
    with _cam(db3, warmup_frames=0, frame_timeout_ms=200, **NO_FILTERS) as cam:
        n = 0
        with pytest.raises(CameraTimeoutError, match=r"RealSense camera on file .*synthetic.db3: no frame within 200 ms"):
            for n in range(20):
                cam.read()
    assert n >= 9  # one frameset may be lost on playback; 10 recorded


def test_playback_waits_for_its_reader_from_the_first_frame(db3, monkeypatch):
    """Real time is off before the stream starts. The process is made to stall for 1 s right after
    the pipeline starts, as a loaded machine may: a real-time playback would have played all 10
    frames (30 fps) meanwhile and the reader would find the first ones dropped."""
    import time

    import pyrealsense2 as rs

    class StallingPipeline(rs.pipeline):
        def start(self, *args):
            profile = super().start(*args)
            time.sleep(1.0)
            return profile

    monkeypatch.setattr(rs, "pipeline", StallingPipeline)
    with _cam(db3, warmup_frames=0, frame_timeout_ms=300, **NO_FILTERS) as cam:
        got = []
        with pytest.raises(CameraTimeoutError):
            for _ in range(20):
                got.append(cam.read().frame_number)
    assert got == list(range(10))


def test_loop_playback_and_aligned_color(db3_color):
    with _cam(db3_color, color=True, loop=True, **NO_FILTERS) as cam:
        for _ in range(8):  # more than recorded: loops
            f = cam.read()
        assert cam.last_color is not None and cam.last_color.shape == (480, 848, 3)
        np.testing.assert_array_equal(f.depth, synthetic_depth(848, 480, f.frame_number))


def test_bad_sources():
    with pytest.raises(DevicePortError, match="recording not found"):
        _cam("/nonexistent/x.db3").connect()
    with pytest.raises(ValueError, match="not one of"):
        RealSenseConfig(width=640, height=480)
    with pytest.raises(ValueError, match=".bag or .db3"):
        RealSenseConfig(source="file", file="x.mp4")
    c = RealSenseConfig.from_dict({"spatial": [2, 0.5, 20], "temporal": [0.4, 20]})
    assert (c.spatial.magnitude, c.spatial.smooth_alpha, c.temporal.smooth_alpha) == (2, 0.5, 0.4)


def test_missing_color_stream_is_named(db3):
    with pytest.raises(DevicePortError, match="cannot start the depth stream"):
        _cam(db3, color=True).connect()
