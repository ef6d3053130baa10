"""A whole emulated rig: servo buses, GRBL gantry and a synthetic RealSense recording.

``EmulatedBench(pty=True)`` serves every serial device on its own pty (the drivers open them with the
real ``serial.Serial``); ``pty=False`` wires them in-process (``bench.transports``). ``bench.config()``
is a :class:`RealRigConfig` pointing at them. :meth:`EmulatedBench.for_params` builds a bench with the
servo ids of a ``rig.real`` params section and :meth:`params_config` is that section with only its
ports and camera pointed at the bench; ``check --emulate`` uses both. The GRBL controller has the
stock 1.1h settings except those a gantry must set (``$22=1`` homing, ``$130``/``$131`` = 700 mm
travel); ``grbl_settings`` overrides them (tests use faster rates).
"""
from __future__ import annotations

import copy
import dataclasses
import tempfile
from pathlib import Path

from ..grbl import GrblConfig
from ..legs import LegConfig
from ..lss import LSSBusConfig
from ..manipulator import ManipulatorConfig
from ..real_rig import RealRigConfig, real_rig_config_from_params
from ..realsense import HoleFillingConfig, RealSenseConfig
from ..robot import RobotConfig
from ..transport import Clock
from .grbl import GrblEmulator
from .lss_bus import LSSBusEmulator
from .pty_bridge import PtyBridge, in_process
from .realsense_synth import write_synthetic_db3

MANIP_IDS = {"LF": (1, 1), "RF": (2, -1)}
ROBOT_IDS = {"LF": (11, 1), "RF": (12, -1), "LH": (13, 1), "RH": (14, -1)}


class EmulatedBench:
    def __init__(self, pty: bool = True, clock: Clock | None = None, db3: str | Path | None = None,
                 robot: bool = True, manipulator: bool = True, homing_s: float = 0.5,
                 manip_ids: dict[str, tuple[int, int]] = MANIP_IDS, robot_ids: dict[str, tuple[int, int]] = ROBOT_IDS,
                 grbl_settings: dict[int, float] | None = None):
        self.clock = clock or Clock()
        self.pty = pty
        self._tmp = None
        if db3 is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="dg-bench-")
            db3 = write_synthetic_db3(Path(self._tmp.name) / "synthetic.db3", n_frames=8)
        self.db3 = Path(db3)
        self.manip_ids, self.robot_ids = dict(manip_ids), dict(robot_ids)
        self.manip_bus = LSSBusEmulator([i for i, _ in manip_ids.values()], clock=self.clock) if manipulator else None
        self.robot_bus = LSSBusEmulator([i for i, _ in robot_ids.values()], clock=self.clock) if robot else None
        self.grbl = GrblEmulator(clock=self.clock, homing_s=homing_s) if manipulator else None
        if self.grbl is not None:
            self.grbl.settings.update(grbl_settings or {})
        self.bridges: dict[str, PtyBridge] = {}
        self.transports: dict = {}
        for key, dev in (("manipulator.bus", self.manip_bus), ("manipulator.gantry", self.grbl),
                         ("robot.bus", self.robot_bus)):
            if dev is None:
                continue
            if pty:
                self.bridges[key] = PtyBridge(dev)
            else:
                self.transports[key] = in_process(dev, port=f"inproc://{key}")

    def port(self, key: str) -> str:
        return self.bridges[key].port if self.pty else f"inproc://{key}"

    def config(self, **overrides) -> RealRigConfig:
        cam = RealSenseConfig(source="file", file=str(self.db3), loop=True, warmup_frames=2,
                              frames_per_observation=1, frame_timeout_ms=500,
                              hole_filling=HoleFillingConfig(enabled=True))
        manip = robot = None
        if self.grbl is not None:
            manip = ManipulatorConfig(
                gantry=GrblConfig(port=self.port("manipulator.gantry"), boot_wait_s=0.05, banner_timeout_s=1.0),
                bus=LSSBusConfig(port=self.port("manipulator.bus")),
                legs={n: LegConfig(i, d) for n, (i, d) in self.manip_ids.items()})
        if self.robot_bus is not None:
            robot = RobotConfig(bus=LSSBusConfig(port=self.port("robot.bus")),
                                legs={n: LegConfig(i, d) for n, (i, d) in self.robot_ids.items()})
        cfg = RealRigConfig(camera=cam, manipulator=manip, robot=robot, settle_s=0.0)
        return dataclasses.replace(cfg, **overrides)

    @classmethod
    def for_params(cls, section: dict, **kw) -> "EmulatedBench":
        """A bench with the devices and servo ids that a ``rig.real`` params section names."""
        def ids(dev):
            return {n: (leg["servo_id"], leg.get("direction", 1)) for n, leg in (dev or {}).get("legs", {}).items()}
        man, rob = section.get("manipulator"), section.get("robot")
        return cls(manipulator=man is not None, robot=rob is not None,
                   manip_ids=ids(man) or MANIP_IDS, robot_ids=ids(rob) or ROBOT_IDS, **kw)

    def params_config(self, section: dict) -> RealRigConfig:
        """``section`` (rig.real params) with its serial ports and camera pointed at this bench; all else as given."""
        s = copy.deepcopy(section)
        s["camera"] = {**s.get("camera", {}), "source": "file", "file": str(self.db3), "loop": True}
        for key in ("manipulator.gantry", "manipulator.bus", "robot.bus"):
            dev, part = key.split(".")
            if s.get(dev) is not None and (key in self.transports or key in self.bridges):
                s[dev][part] = {**s[dev].get(part, {}), "port": self.port(key)}
        return real_rig_config_from_params(s)

    def boot(self) -> None:
        """Power-on banner of the GRBL controller (drivers soft-reset anyway if they miss it)."""
        if self.grbl is not None:
            self.grbl.boot()

    def all_servos(self):
        for bus in (self.manip_bus, self.robot_bus):
            if bus is not None:
                yield from bus.servos.values()

    def close(self) -> None:
        for b in self.bridges.values():
            b.close()
        if self.grbl is not None:
            self.grbl.close()
        if self._tmp is not None:
            self._tmp.cleanup()

    def __enter__(self) -> "EmulatedBench":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
