"""Intel RealSense depth camera (D435i, top-down) through pyrealsense2.

A z16 depth stream (848x480 or 1280x720) with optional colour aligned to depth, post-processed by
spatial -> temporal -> hole-filling filters. The authors used spatial (2, 0.5, 20) and temporal
(0.4, 20); on the synthetic recording of :mod:`.filter_study` those shift a tilted plane by about
+3 mm and flatten a 30 mm hemisphere's top by about 6 mm, so the defaults are one spatial pass at
alpha 0.65 (heights kept, noise 1.0 -> 0.6 mm) and no temporal filter (docs/rig.md). When the
temporal filter is enabled it starts afresh at every :meth:`RealSenseCamera.observe` (its history
never spans an action) and frames read during an action (``read(during_action=True)``) skip it.
``source="file"`` plays a ``.bag``/``.db3`` recording in place of the live camera; ``record_to``
records a live session to ``.db3`` so it can be replayed. Warm-up frames are dropped; a frame that
does not arrive within ``frame_timeout_ms`` raises :class:`CameraTimeoutError`.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .base import DepthFrame, DeviceAlreadyConnectedError, DeviceNotConnectedError
from .errors import CameraTimeoutError, DeviceError, DevicePortError

RESOLUTIONS = ((848, 480), (1280, 720))


@dataclass(frozen=True)
class SpatialFilterConfig:
    enabled: bool = True
    magnitude: int = 1  # passes; 2 (librealsense default) flattens obstacle tops (filter_study)
    smooth_alpha: float = 0.65
    smooth_delta: float = 20.0
    holes_fill: int = 0


@dataclass(frozen=True)
class TemporalFilterConfig:
    enabled: bool = False  # lags moving sand by ~1.3 px/frame and offsets depth ~1 mm (filter_study)
    smooth_alpha: float = 0.4
    smooth_delta: float = 20.0
    persistence: int = 3  # librealsense default ("valid in 2 of last 4")


@dataclass(frozen=True)
class HoleFillingConfig:
    enabled: bool = True
    mode: int = 1  # 0 fill from left, 1 farthest from around, 2 nearest from around


@dataclass(frozen=True)
class RealSenseConfig:
    source: str = "live"  # "live" | "file"
    serial: str = ""  # live: pick this camera ("" = the only one)
    file: str = ""  # file: a .bag or .db3 recording
    loop: bool = False  # file: repeat the recording
    record_to: str = ""  # live: also record the session to this .db3
    width: int = 848
    height: int = 480
    fps: int = 30
    color: bool = False  # also stream rgb8 colour, aligned to depth
    warmup_frames: int = 30
    frames_per_observation: int = 5  # observe() filters this many fresh frames and keeps the last
    frame_timeout_ms: int = 1000
    disparity_domain: bool = True  # spatial/temporal in disparity, as in the RealSense viewer
    spatial: SpatialFilterConfig = field(default_factory=SpatialFilterConfig)
    temporal: TemporalFilterConfig = field(default_factory=TemporalFilterConfig)
    hole_filling: HoleFillingConfig = field(default_factory=HoleFillingConfig)

    def __post_init__(self) -> None:
        if self.source not in ("live", "file"):
            raise ValueError(f"camera source must be 'live' or 'file', got {self.source!r}")
        if (self.width, self.height) not in RESOLUTIONS:
            raise ValueError(f"camera resolution {self.width}x{self.height} not one of {RESOLUTIONS}")
        if self.source == "file" and Path(self.file).suffix not in (".bag", ".db3"):
            raise ValueError(f"camera file must be a .bag or .db3 recording, got {self.file!r}")
        if self.record_to and (self.source != "live" or Path(self.record_to).suffix != ".db3"):
            raise ValueError("camera record_to needs source 'live' and a .db3 path (pyrealsense2 >= 2.58)")
        if self.frames_per_observation < 1 or self.warmup_frames < 0 or self.frame_timeout_ms <= 0:
            raise ValueError(f"invalid camera frame counts/timeout in {self}")

    @staticmethod
    def from_dict(d: dict) -> "RealSenseConfig":
        d = dict(d)
        for k, cls in (("spatial", SpatialFilterConfig), ("temporal", TemporalFilterConfig),
                       ("hole_filling", HoleFillingConfig)):
            if isinstance(d.get(k), dict):
                d[k] = cls(**d[k])
            elif isinstance(d.get(k), (list, tuple)):  # spatial: [magnitude, alpha, delta]; temporal: [alpha, delta]
                names = ("magnitude", "smooth_alpha", "smooth_delta") if k == "spatial" else ("smooth_alpha", "smooth_delta")
                d[k] = cls(enabled=True, **dict(zip(names, d[k])))
        return RealSenseConfig(**d)


@dataclass(frozen=True)
class CameraInfo:
    serial: str
    firmware: str
    name: str
    depth_scale_m: float
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple[float, ...]
    source: str


class RealSenseCamera:
    def __init__(self, config: RealSenseConfig):
        self.config = config
        self._pipe = None
        self._filters: list = []
        self._temporal = None
        self._rs = None
        self.info: CameraInfo | None = None
        self.last_color: np.ndarray | None = None
        self.last_meta: dict[str, Any] = {}
        self.frames_read = 0

    @property
    def device(self) -> str:
        return "RealSense camera"

    @property
    def port(self) -> str:
        c = self.config
        return f"file {c.file}" if c.source == "file" else (f"serial {c.serial}" if c.serial else "first USB camera")

    @property
    def is_connected(self) -> bool:
        return self._pipe is not None

    def _err(self, cls, msg: str) -> DeviceError:
        return cls(self.device, self.port, msg)

    def connect(self) -> None:
        if self._pipe is not None:
            raise DeviceAlreadyConnectedError(f"{self.device} on {self.port}: already connected")
        import pyrealsense2 as rs

        c = self.config
        cfg = rs.config()
        if c.source == "file":
            if not Path(c.file).is_file():
                raise self._err(DevicePortError, "recording not found")
            cfg.enable_device_from_file(str(c.file), repeat_playback=c.loop)
        else:
            if c.serial:
                rs.config.enable_device(cfg, c.serial)  # via the class, so tests can patch it
            if c.record_to:
                Path(c.record_to).parent.mkdir(parents=True, exist_ok=True)
                cfg.enable_record_to_file(str(c.record_to))
        cfg.enable_stream(rs.stream.depth, c.width, c.height, rs.format.z16, c.fps)
        if c.color:
            cfg.enable_stream(rs.stream.color, c.width, c.height, rs.format.rgb8, c.fps)
        pipe = rs.pipeline()
        try:
            if c.source == "file":
                # Frames as fast as they are read, set on the resolved device before the stream starts:
                # set after pipe.start, a playback running in real time meanwhile drops the first frames
                # when the reader is slow (measured: 0-4 of 10 lost with a 1.5 s pause, none this way).
                cfg.resolve(rs.pipeline_wrapper(pipe)).get_device().as_playback().set_real_time(False)
            profile = pipe.start(cfg)
        except RuntimeError as e:
            raise self._err(DevicePortError, f"cannot start the depth stream ({e})") from None
        try:
            dev = profile.get_device()
            info = lambda k: dev.get_info(k) if dev.supports(k) else ""  # noqa: E731
            dprof = profile.get_stream(rs.stream.depth).as_video_stream_profile()
            intr = dprof.get_intrinsics()
            self.info = CameraInfo(
                serial=info(rs.camera_info.serial_number), firmware=info(rs.camera_info.firmware_version),
                name=info(rs.camera_info.name), depth_scale_m=float(dev.first_depth_sensor().get_depth_scale()),
                width=intr.width, height=intr.height, fx=intr.fx, fy=intr.fy, cx=intr.ppx, cy=intr.ppy,
                distortion=tuple(float(v) for v in intr.coeffs), source=c.source,
            )
            self._rs = rs
            self._filters = self._make_filters(rs)
            self._align = rs.align(rs.stream.depth) if c.color else None
            self._pipe = pipe
            for _ in range(c.warmup_frames):
                self._next_frameset()
        except BaseException:
            self._pipe = None
            try:
                pipe.stop()
            except RuntimeError:
                pass
            raise

    def _make_filters(self, rs) -> list:
        c = self.config
        out: list = []
        use_disp = c.disparity_domain and (c.spatial.enabled or c.temporal.enabled)
        if use_disp:
            out.append(rs.disparity_transform(True))
        if c.spatial.enabled:
            f = rs.spatial_filter()
            f.set_option(rs.option.filter_magnitude, c.spatial.magnitude)
            f.set_option(rs.option.filter_smooth_alpha, c.spatial.smooth_alpha)
            f.set_option(rs.option.filter_smooth_delta, c.spatial.smooth_delta)
            f.set_option(rs.option.holes_fill, c.spatial.holes_fill)
            out.append(f)
        if c.temporal.enabled:
            self._temporal = self._new_temporal(rs)
            out.append(self._temporal)
        if use_disp:
            out.append(rs.disparity_transform(False))
        if c.hole_filling.enabled:
            f = rs.hole_filling_filter()
            f.set_option(rs.option.holes_fill, c.hole_filling.mode)
            out.append(f)
        return out

    def _new_temporal(self, rs):
        t = self.config.temporal
        f = rs.temporal_filter()  # stateful: its history is every frame it has seen
        f.set_option(rs.option.filter_smooth_alpha, t.smooth_alpha)
        f.set_option(rs.option.filter_smooth_delta, t.smooth_delta)
        f.set_option(rs.option.holes_fill, t.persistence)
        return f

    def _next_frameset(self):
        ok, fs = self._pipe.try_wait_for_frames(self.config.frame_timeout_ms)
        if not ok:
            raise self._err(CameraTimeoutError, f"no frame within {self.config.frame_timeout_ms} ms "
                                                f"(after {self.frames_read} frames; unplugged, or end of recording)")
        self.frames_read += 1
        return fs

    def read(self, during_action: bool = False) -> DepthFrame:
        """The next frame through the filters; ``during_action`` skips the temporal filter (moving sand)."""
        if self._pipe is None:
            raise DeviceNotConnectedError(f"{self.device} on {self.port}: not connected")
        fs = self._next_frameset()
        if self._align is not None:
            fs = self._align.process(fs)
            col = fs.get_color_frame()
            self.last_color = np.asanyarray(col.get_data()).copy() if col else None
        depth = fs.get_depth_frame()
        if not depth:
            raise self._err(DeviceError, "frameset without depth")
        self.last_meta = {"frame_number": int(depth.get_frame_number()), "device_timestamp_ms": depth.get_timestamp()}
        f = depth
        for flt in self._filters:
            if not (during_action and flt is self._temporal):
                f = flt.process(f)
        arr = np.asanyarray(f.get_data()).copy()
        if arr.dtype != np.uint16 or arr.shape != (self.info.height, self.info.width):
            raise self._err(DeviceError, f"filtered depth is {arr.dtype} {arr.shape}, expected uint16 "
                                         f"{(self.info.height, self.info.width)}")
        return DepthFrame(depth=arr, timestamp=time.time(), frame_number=self.last_meta["frame_number"])

    def observe(self) -> DepthFrame:
        """A settled frame: drop queued frames (live), filter ``frames_per_observation`` and keep the last."""
        if self._pipe is None:
            raise DeviceNotConnectedError(f"{self.device} on {self.port}: not connected")
        if self.config.source == "live":
            while self._pipe.poll_for_frames():
                pass
        if self._temporal is not None:  # history from this observation's frames only
            fresh = self._new_temporal(self._rs)
            self._filters[self._filters.index(self._temporal)] = fresh
            self._temporal = fresh
        frame = None
        for _ in range(self.config.frames_per_observation):
            frame = self.read()
        return frame

    def disconnect(self) -> None:
        if self._pipe is not None:
            pipe, self._pipe = self._pipe, None
            try:
                pipe.stop()  # also closes a recording (record_to)
            except RuntimeError:
                pass

    def __enter__(self) -> "RealSenseCamera":
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.disconnect()
