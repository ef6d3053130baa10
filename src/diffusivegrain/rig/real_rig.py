"""The physical rig: RealSense camera + gantry manipulator and/or quadruped, behind the Rig interface.

``rig: real`` in params.yaml selects it; the ``rig.real`` section configures it (paste and edit)::

    real:
      camera:
        source: live              # live | file (play a .bag/.db3 recording instead)
        serial: ""                # "" = the only connected camera
        file: ""                  # source: file
        loop: false
        record_to: ""             # live: also record the session to this .db3
        width: 848                # 848x480 or 1280x720
        height: 480
        fps: 30
        color: false              # also stream colour, aligned to depth
        warmup_frames: 30
        frames_per_observation: 5
        frame_timeout_ms: 1000
        spatial: {magnitude: 1, smooth_alpha: 0.65, smooth_delta: 20}   # keeps obstacle heights (docs/rig.md)
        temporal: {enabled: false, smooth_alpha: 0.4, smooth_delta: 20}  # never used during actions
        hole_filling: {mode: 1}
      calibration:
        height_above_sand_mm: 600.0   # camera centre above the groomed surface, along the tank normal
        tank_size_mm: [600.0, 600.0]
        offset_mm: [0.0, 0.0]
        yaw_deg: 0.0
        tank_from_camera: null        # or a measured 4x4 matrix (mm), overriding the three above
      manipulator:                    # null when the gantry is detached (robot sessions)
        gantry:
          port: /dev/ttyACM0
          baud: 115200
          x_limits_mm: [-610.0, -1.0] # soft limits, machine mm: stock GRBL space is -$130..0, home -$27
          y_limits_mm: [-610.0, -1.0] # (docs/rig.md: set them for your machine)
          feed_mm_min: 3000
          home_on_connect: true
        bus:
          port: /dev/ttyUSB0          # LSS adapter board
          baud: 115200
        legs:
          LF: {servo_id: 1, direction: 1}    # direction: wheel-speed sign that turns the leg backward
          RF: {servo_id: 2, direction: -1}
        tank_origin_in_machine_mm: [-605.0, -605.0]  # machine xy of the tank-frame origin
        axis_signs: [1, 1]
        park_xy_mm: [300.0, 560.0]    # tank frame; the operator works below it
      robot:                          # null when no quadruped is connected
        bus: {port: /dev/ttyUSB1, baud: 115200}
        legs:
          LF: {servo_id: 1, direction: 1}
          RF: {servo_id: 2, direction: -1}
          LH: {servo_id: 3, direction: 1}
          RH: {servo_id: 4, direction: -1}
      leg_speed_rad_s: 3.141592653589793   # paper Sec. 2
      settle_s: 0.5                  # after an action, before the settled frame
      frames_during: 0               # depth frames grabbed while the legs turn
      deadman: true                  # a guard process halts the legs if capture dies (kill -9)

Safety: on any exception, Ctrl-C or device fault inside :meth:`RealRig.execute` / :meth:`reset`, and
in :meth:`safe_stop`, every servo halts and then goes limp and the gantry feed-holds (then soft
reset). The capture runner's TrialWriter keeps the frames so far as an incomplete trial.
"""
from __future__ import annotations

import dataclasses
import math
import platform
import types
import typing
from dataclasses import dataclass, field
from typing import Any, Callable

from .. import __version__
from ..geometry import LEG_SPEED_RAD_S, MANIPULATOR_LEG_GROUPS, ROBOT_ACTIONS, legs_for
from .base import (
    ActionCommand, ActionResult, DepthFrame, DeviceAlreadyConnectedError, DeviceNotConnectedError, Rig, RigError,
    TrialSetup,
)
from .calibration import CameraCalibration, top_down_calibration
from .deadman import DeadmanGuard
from .errors import OperatorAbort
from .manipulator import Manipulator, ManipulatorConfig
from .realsense import RealSenseCamera, RealSenseConfig
from .robot import Robot, RobotConfig
from .transport import Clock, SerialLike


@dataclass(frozen=True)
class CalibrationConfig:
    height_above_sand_mm: float = 600.0
    tank_size_mm: tuple[float, float] = (600.0, 600.0)
    offset_mm: tuple[float, float] = (0.0, 0.0)
    yaw_deg: float = 0.0
    tank_from_camera: tuple[tuple[float, ...], ...] | None = None


@dataclass(frozen=True)
class RealRigConfig:
    camera: RealSenseConfig = field(default_factory=RealSenseConfig)
    calibration: CalibrationConfig = field(default_factory=CalibrationConfig)
    manipulator: ManipulatorConfig | None = field(default_factory=ManipulatorConfig)
    robot: RobotConfig | None = None
    leg_speed_rad_s: float = LEG_SPEED_RAD_S
    settle_s: float = 0.5
    frames_during: int = 0
    deadman: bool = True

    def __post_init__(self) -> None:
        if self.manipulator is None and self.robot is None:
            raise ValueError("rig.real: configure a manipulator, a robot, or both")
        if self.leg_speed_rad_s <= 0 or self.settle_s < 0 or self.frames_during < 0:
            raise ValueError("rig.real: leg_speed_rad_s must be > 0, settle_s and frames_during >= 0")


# --- params -> typed config ----------------------------------------------------------------
def _convert(tp: Any, value: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None:
            if type(None) in args:
                return None
            raise ValueError(f"{where}: must not be null")
        inner = [a for a in args if a is not type(None)]
        return _convert(inner[0], value, where)
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        if not isinstance(value, dict):
            raise ValueError(f"{where}: expected a mapping, got {type(value).__name__}")
        return build_config(tp, value, where)
    if origin is dict:
        kt, vt = typing.get_args(tp)
        if not isinstance(value, dict):
            raise ValueError(f"{where}: expected a mapping")
        return {k: _convert(vt, v, f"{where}.{k}") for k, v in value.items()}
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise ValueError(f"{where}: expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, f"{where}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ValueError(f"{where}: expected {len(args)} values, got {len(value)}")
        return tuple(_convert(a, v, f"{where}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{where}: expected a number, got {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{where}: expected an integer, got {value!r}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{where}: expected true/false, got {value!r}")
        return value
    if tp is str:
        return "" if value is None else str(value)
    return value


def build_config(cls, d: dict, where: str):
    """Build dataclass ``cls`` from a params mapping; unknown or mistyped keys name their path."""
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(d) - names
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {sorted(unknown)}; expected some of {sorted(names)}")
    kw = {k: _convert(hints[k], v, f"{where}.{k}") for k, v in d.items()}
    try:
        return cls(**kw)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{where}: {e}") from None


def real_rig_config_from_params(section: dict, where: str = "rig.real") -> RealRigConfig:
    section = dict(section or {})
    cam = section.get("camera")
    if isinstance(cam, dict):  # spatial: [2, 0.5, 20] / temporal: [0.4, 20] shorthands
        try:
            section["camera"] = RealSenseConfig.from_dict(cam)
        except (TypeError, ValueError) as e:
            raise ValueError(f"{where}.camera: {e}") from None
    return build_config(RealRigConfig, section, where)


def real_rig_from_params(section: dict, **kw) -> "RealRig":
    """Construct the physical rig from the ``rig.real`` params section (see the module docstring)."""
    return RealRig(real_rig_config_from_params(section), **kw)


# --- the rig -----------------------------------------------------------------------------
def _default_prompt(text: str) -> str:
    return input(text)


class RealRig(Rig):
    name = "real"

    def __init__(self, config: RealRigConfig, prompt: Callable[[str], str] | None = None,
                 say: Callable[[str], None] | None = None, transports: dict[str, SerialLike] | None = None,
                 clock: Clock | None = None):
        """``transports`` (tests, emulators): ``manipulator.bus``, ``manipulator.gantry``, ``robot.bus``."""
        self.config = config
        self.prompt = prompt or _default_prompt
        self.say = say or print
        t = transports or {}
        self.clock = clock or Clock()
        self.camera = RealSenseCamera(config.camera)
        self.manipulator = Manipulator(config.manipulator, t.get("manipulator.bus"), t.get("manipulator.gantry"),
                                       self.clock, speed_rad_s=config.leg_speed_rad_s) if config.manipulator else None
        self.robot = Robot(config.robot, t.get("robot.bus"), self.clock,
                           speed_rad_s=config.leg_speed_rad_s) if config.robot else None
        self._guard: DeadmanGuard | None = None
        self._connected = False
        self.setup: TrialSetup | None = None
        self.safety_log: list[str] = []

    # --- connection ---------------------------------------------------------------------
    @property
    def is_connected(self) -> bool:
        return self._connected

    def connect(self) -> None:
        if self._connected:
            raise DeviceAlreadyConnectedError("real rig: already connected")
        try:
            self.camera.connect()
            if self.robot:
                self.robot.open()
            if self.manipulator:
                self.manipulator.open()
            if self.config.deadman:
                plan = (self.manipulator.stop_plan() if self.manipulator else []) + \
                       (self.robot.stop_plan() if self.robot else [])
                self._guard = DeadmanGuard(plan)
                self._guard.arm()
        except BaseException:
            self.safe_stop()
            self._close_all()
            raise
        self._connected = True

    def _close_all(self) -> None:
        if self._guard is not None:
            self._guard.disarm()
            self._guard = None
        for dev in (self.manipulator, self.robot):
            if dev is not None:
                try:
                    dev.close()
                except Exception as e:  # noqa: BLE001
                    self.safety_log.append(f"close: {e}")
        self.camera.disconnect()

    def disconnect(self) -> None:
        """Legs halt and go limp, ports close, the camera stops (and closes a recording)."""
        self._close_all()
        self._connected = False

    def _require(self) -> None:
        if not self._connected:
            raise DeviceNotConnectedError("real rig: not connected")

    # --- Rig contract -------------------------------------------------------------------
    def calibration(self) -> CameraCalibration:
        info = self.camera.info
        if info is None:
            raise DeviceNotConnectedError("real rig: the camera is not connected")
        c = self.config.calibration
        slope = self.setup.slope_deg if self.setup else 20.0
        base = top_down_calibration(info.width, info.height, info.fx, info.fy, c.height_above_sand_mm,
                                    c.tank_size_mm, slope, c.offset_mm, c.yaw_deg, info.serial, info.name)
        T = c.tank_from_camera if c.tank_from_camera is not None else base.tank_from_camera
        cam = self.config.camera
        return dataclasses.replace(
            base, cx=info.cx, cy=info.cy, depth_scale_m=info.depth_scale_m, distortion=info.distortion,
            tank_from_camera=tuple(tuple(float(v) for v in r) for r in T),
            extra={"firmware": info.firmware, "source": info.source, "file": cam.file,
                   "filters": {"spatial": dataclasses.asdict(cam.spatial), "temporal": dataclasses.asdict(cam.temporal),
                               "hole_filling": dataclasses.asdict(cam.hole_filling),
                               "disparity_domain": cam.disparity_domain},
                   "fps": cam.fps, "color": cam.color},
        )

    def versions(self) -> dict[str, str]:
        import serial

        v = {"driver": f"diffusivegrain.rig {__version__}", "python": platform.python_version(),
             "pyserial": serial.VERSION}
        try:
            import pyrealsense2 as rs

            v["pyrealsense2"] = rs.__version__
        except ImportError:
            pass
        if self.camera.info:
            v["camera"] = f"{self.camera.info.name} serial {self.camera.info.serial} fw {self.camera.info.firmware}"
        if self.manipulator and self.manipulator.gantry.is_open:
            v["gantry"] = self.manipulator.gantry.version
        for label, dev in (("manipulator", self.manipulator), ("robot", self.robot)):
            if dev is not None and dev.legs.bus.is_open:
                try:
                    sid = dev.legs.ids[0]
                    v[f"{label}_servos"] = f"{dev.legs.bus.model(sid)} fw {dev.legs.bus.firmware(sid)}"
                except Exception as e:  # noqa: BLE001 - versions must not fail a trial
                    v[f"{label}_servos"] = f"unavailable ({e})"
        return v

    def reset(self, setup: TrialSetup) -> None:
        """Tell the operator how to set the trial up and wait for confirmation."""
        self._require()
        try:
            self._reset(setup)
        except BaseException:
            self.safe_stop()
            raise

    def _reset(self, setup: TrialSetup) -> None:
        if setup.kind == "manipulator" and self.manipulator is None:
            raise RigError("real rig: this trial needs the gantry manipulator, but rig.real.manipulator is null")
        if setup.kind == "robot" and self.robot is None:
            raise RigError("real rig: this trial needs the quadruped, but rig.real.robot is null")
        if setup.kind not in ("manipulator", "robot"):
            raise ValueError(f"setup.kind must be 'manipulator' or 'robot', got {setup.kind!r}")
        if setup.kind == "robot" and setup.start_xy_mm is None:
            raise ValueError("real rig: a robot trial needs setup.start_xy_mm")
        lines = [f"--- new {setup.kind} trial: tilt the tank to {setup.slope_deg:.1f} deg and groom the sand flat"]
        if setup.kind == "manipulator":
            self.manipulator.move_to(self.manipulator.config.park_xy_mm)
            lines.append(f"    gantry parked at {self._fmt(self.manipulator.config.park_xy_mm)} (tank frame)")
        lines.append(f"    place {len(setup.obstacles)} obstacle(s), centres in the tank frame "
                     "(x lateral from the left wall, y up-slope from the down-slope edge):")
        for i, ob in enumerate(setup.obstacles, 1):
            extra = f", rock shape #{ob.shape_seed}" if ob.kind == "rock" else ""
            lines.append(f"      {i}. {ob.kind} r={ob.radius_mm:.0f} mm at x={ob.x_mm:.1f} y={ob.y_mm:.1f} mm{extra}")
        if setup.kind == "manipulator":
            lines.append(f"    lock the manipulator at {setup.orientation_deg:+.1f} deg (0 = legs turning up-slope)")
        else:
            lines.append(f"    place the robot at x={setup.start_xy_mm[0]:.1f} y={setup.start_xy_mm[1]:.1f} mm, "
                         f"heading {setup.orientation_deg:+.1f} deg from up-slope")
        if setup.notes:
            lines.append(f"    note: {setup.notes}")
        self.say("\n".join(lines))
        answer = self.prompt("Press Enter when the setup is ready (q to stop): ").strip().lower()
        if answer in ("q", "quit", "n", "no", "stop"):
            raise OperatorAbort("real rig: the operator stopped at trial setup")
        self.setup = setup
        if setup.kind == "manipulator":
            self.manipulator.lock_orientation(setup.orientation_deg)
            if setup.start_xy_mm is not None:
                self.manipulator.move_to(setup.start_xy_mm)

    @staticmethod
    def _fmt(xy) -> str:
        return f"({xy[0]:.1f}, {xy[1]:.1f}) mm"

    def execute(self, command: ActionCommand) -> ActionResult:
        self._require()
        if self.setup is None:
            raise RigError("real rig: reset() must come before actions")
        try:
            return self._execute(command)
        except BaseException:
            self.safe_stop()
            raise

    def _execute(self, command: ActionCommand) -> ActionResult:
        res = ActionResult()
        frames: list[DepthFrame] = []
        n_during = self.config.frames_during
        t_start = self.clock.monotonic()
        duration = 2 * math.pi / self.config.leg_speed_rad_s

        def grab() -> None:  # frames during the action, evenly spaced in time
            if len(frames) < n_during and self.clock.monotonic() - t_start >= (len(frames) + 0.5) * duration / n_during:
                frames.append(self.camera.read(during_action=True))

        if self.setup.kind == "manipulator":
            m = self.manipulator
            if command.action not in MANIPULATOR_LEG_GROUPS:
                raise ValueError(f"real rig: manipulator leg group must be one of {list(MANIPULATOR_LEG_GROUPS)}, "
                                 f"got {command.action!r}")
            if command.orientation_deg is not None and abs(command.orientation_deg - (m.orientation_deg or 0.0)) > 0.05:
                self.say(f"    re-lock the manipulator at {command.orientation_deg:+.1f} deg "
                         f"(now {m.orientation_deg:+.1f})")
                if self.prompt("Press Enter when locked (q to stop): ").strip().lower() in ("q", "quit", "stop"):
                    raise OperatorAbort("real rig: the operator stopped at an orientation change")
                m.lock_orientation(command.orientation_deg)
            if command.gantry_xy_mm is not None:
                m.move_to(command.gantry_xy_mm)
            xy = m.position_tank()
            t_start = self.clock.monotonic()
            rep = m.rotate(command.action, grab if n_during else None)
            legs = m.legs
            res.commanded = {"action": command.action, "gantry_xy_mm": [round(xy[0], 3), round(xy[1], 3)],
                             "machine_xy_mm": list(m.to_machine(xy)), "orientation_deg": m.orientation_deg}
            if command.park_after:
                m.move_to(m.config.park_xy_mm)
                res.commanded["parked"] = True
        else:
            if command.action not in ROBOT_ACTIONS:
                raise ValueError(f"real rig: robot action must be one of {list(ROBOT_ACTIONS)}, got {command.action!r}")
            t_start = self.clock.monotonic()
            rep = self.robot.act(command.action, grab if n_during else None)
            legs = self.robot.legs
            res.commanded = {"action": command.action}
        names = {l.servo_id: n for n, l in legs.config.legs.items()}
        res.commanded.update({
            "legs": list(legs_for(command.action)),
            "servo_ids": {names[s]: s for s in rep.wheel_dds},
            "wheel_speed_0p1deg_s": {names[s]: v for s, v in rep.wheel_dds.items()},
            "duration_s": round(rep.duration_s, 4),
            "turned_deg": {names[s]: rep.turned_deg(s) for s in rep.wheel_dds},
        })
        res.events = [f"stall:{names[s]}" for s in rep.stalls] + (["stall"] if rep.stalls else [])
        res.frames = frames
        self.clock.sleep(self.config.settle_s)
        return res

    def observe(self) -> DepthFrame:
        self._require()
        try:
            return self.camera.observe()
        except BaseException:
            self.safe_stop()
            raise

    def safe_stop(self) -> None:
        """Every servo halts then goes limp; the gantry feed-holds then soft-resets. Never raises."""
        for label, dev in (("robot", self.robot), ("manipulator", self.manipulator)):
            if dev is None:
                continue
            try:
                problems = dev.stop()
            except Exception as e:  # noqa: BLE001
                problems = [str(e)]
            self.safety_log.append(f"{label}: stopped" + (f" ({'; '.join(problems)})" if problems else ""))
