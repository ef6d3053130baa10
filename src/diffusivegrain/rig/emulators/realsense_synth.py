"""Write a small RealSense recording from a synthetic ``rs.software_device`` (no camera needed).

The depth pattern is known exactly (:func:`synthetic_depth`), so a test can play the file back through
``rs.pipeline`` and the camera class and check the values. pyrealsense2 2.58+ records only ``.db3``.
"""
from __future__ import annotations

import gc
from pathlib import Path
from typing import Callable

import numpy as np

SERIAL = "000123456789"
FIRMWARE = "5.16.0.1"
NAME = "Intel RealSense D435I (synthetic)"


def synthetic_depth(width: int, height: int, k: int, base_mm: int = 600) -> np.ndarray:
    """Frame ``k``: a plane ``base_mm`` away, a ramp along x (0..40 mm) and a disc raised 30 mm at the centre."""
    u = np.arange(width)[None, :]
    v = np.arange(height)[:, None]
    d = base_mm - (40 * u // max(width - 1, 1)) + 0 * v
    disc = (u - width // 2) ** 2 + (v - height // 2) ** 2 < (min(width, height) // 6) ** 2
    d = np.where(disc, d - 30, d) + (k % 2)  # +1 mm on odd frames (so frames differ)
    return d.astype(np.uint16)


def write_synthetic_db3(path: str | Path, width: int = 848, height: int = 480, fps: int = 30, n_frames: int = 10,
                        color: bool = False, base_mm: int = 600,
                        depth_fn: Callable[[int], np.ndarray] | None = None) -> Path:
    """Record ``n_frames`` depth frames (z16, 1 mm units) and optionally rgb8 colour to ``path`` (.db3).

    Frame ``k`` is ``depth_fn(k)`` (a ``(height, width)`` uint16 array in mm), by default
    :func:`synthetic_depth`.
    """
    import pyrealsense2 as rs

    path = Path(path)
    if path.suffix != ".db3":
        raise ValueError(f"{path}: pyrealsense2 {rs.__version__} records only .db3")
    path.parent.mkdir(parents=True, exist_ok=True)
    dev = rs.software_device()
    dev.register_info(rs.camera_info.name, NAME)
    dev.register_info(rs.camera_info.serial_number, SERIAL)
    dev.register_info(rs.camera_info.firmware_version, FIRMWARE)
    dev.register_info(rs.camera_info.product_line, "D400")
    depth_sensor = dev.add_sensor("Stereo Module")
    intr = rs.intrinsics()
    intr.width, intr.height = width, height
    intr.fx = intr.fy = 427.0 * width / 848
    intr.ppx, intr.ppy = (width - 1) / 2, (height - 1) / 2
    intr.model = rs.distortion.brown_conrady
    intr.coeffs = [0.0] * 5
    vs = rs.video_stream()
    vs.type, vs.index, vs.uid = rs.stream.depth, 0, 0
    vs.width, vs.height, vs.fps, vs.bpp, vs.fmt = width, height, fps, 2, rs.format.z16
    vs.intrinsics = intr
    dprof = depth_sensor.add_video_stream(vs, True)
    depth_sensor.add_read_only_option(rs.option.depth_units, 0.001)
    sensors = [(depth_sensor, dprof, 2)]
    if color:
        color_sensor = dev.add_sensor("RGB Camera")
        cs = rs.video_stream()
        cs.type, cs.index, cs.uid = rs.stream.color, 0, 1
        cs.width, cs.height, cs.fps, cs.bpp, cs.fmt = width, height, fps, 3, rs.format.rgb8
        cs.intrinsics = intr
        cprof = color_sensor.add_video_stream(cs, True)
        dprof.register_extrinsics_to(cprof, rs.extrinsics())
        sensors.append((color_sensor, cprof, 3))
    dev.create_matcher(rs.matchers.default)
    rec = rs.recorder(str(path), dev)
    rec_sensors = rec.query_sensors()
    for rsens in rec_sensors:
        rsens.open(rsens.get_stream_profiles()[0])
        rsens.start(lambda f: None)
    for k in range(n_frames):
        ts = k * 1000.0 / fps
        for sensor, prof, bpp in sensors:
            if bpp == 2:
                img = synthetic_depth(width, height, k, base_mm) if depth_fn is None else depth_fn(k)
            else:
                img = np.full((height, width, 3), (k * 20) % 255, np.uint8)
            f = rs.software_video_frame()  # one per frame: reusing one segfaults
            f.pixels, f.bpp, f.stride = img, bpp, width * bpp
            f.timestamp, f.domain, f.frame_number = ts, rs.timestamp_domain.hardware_clock, k
            f.profile = prof.as_video_stream_profile()
            sensor.on_video_frame(f)
    for rsens in rec_sensors:
        rsens.stop()
        rsens.close()
    del rsens, rec_sensors, rec
    gc.collect()
    return path
