"""A whole emulated rig: servo buses, GRBL gantry and a synthetic RealSense recording.

``EmulatedBench(pty=True)`` serves every serial device on its own pty (the drivers open them with the
real ``serial.Serial``); ``pty=False`` wires them in-process (``bench.transports``). ``bench.config()``
is a :class:`RealRigConfig` pointing at them; ``check --emulate`` and the tests use it.
"""
from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path

from ..grbl import GrblConfig
from ..legs import LegConfig
from ..lss import LSSBusConfig
from ..manipulator import ManipulatorConfig
from ..real_rig import RealRigConfig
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
                 robot: bool = True, manipulator: bool = True, homing_s: float = 0.5):
        self.clock = clock or Clock()
        self.pty = pty
        self._tmp = None
        if db3 is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="dg-bench-")
            db3 = write_synthetic_db3(Path(self._tmp.name) / "synthetic.db3", n_frames=8)
        self.db3 = Path(db3)
        self.manip_bus = LSSBusEmulator([i for i, _ in MANIP_IDS.values()], clock=self.clock) if manipulator else None
        self.robot_bus = LSSBusEmulator([i for i, _ in ROBOT_IDS.values()], clock=self.clock) if robot else None
        self.grbl = GrblEmulator(clock=self.clock, homing_s=homing_s) if manipulator else None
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
                legs={n: LegConfig(i, d) for n, (i, d) in MANIP_IDS.items()})
        if self.robot_bus is not None:
            robot = RobotConfig(bus=LSSBusConfig(port=self.port("robot.bus")),
                                legs={n: LegConfig(i, d) for n, (i, d) in ROBOT_IDS.items()})
        cfg = RealRigConfig(camera=cam, manipulator=manip, robot=robot, settle_s=0.0)
        return dataclasses.replace(cfg, **overrides)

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
