"""Named C-legs on an LSS bus: shared by the gantry manipulator (two legs) and the quadruped (four)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

from ..geometry import LEG_SPEED_RAD_S, LEGS
from .lss import BROADCAST_ID, LSSBus, LSSBusConfig, RotationReport, ServoHealth
from .transport import Clock, SerialLike


@dataclass(frozen=True)
class LegConfig:
    servo_id: int
    direction: int = 1  # sign of the wheel speed that turns this leg backward (mirrored mounts: -1)

    def __post_init__(self) -> None:
        if not 0 <= self.servo_id <= 250:
            raise ValueError(f"servo id {self.servo_id} outside 0..250 (254 is broadcast)")
        if self.direction not in (1, -1):
            raise ValueError(f"leg direction must be +1 or -1, got {self.direction}")


@dataclass(frozen=True)
class LegSetConfig:
    bus: LSSBusConfig = field(default_factory=LSSBusConfig)
    legs: dict[str, LegConfig] = field(default_factory=dict)
    speed_rad_s: float = LEG_SPEED_RAD_S  # paper Sec. 2: pi rad/s
    rotation_rad: float = 2 * math.pi  # one full backward turn per action

    def __post_init__(self) -> None:
        unknown = set(self.legs) - set(LEGS)
        if unknown:
            raise ValueError(f"unknown leg name(s) {sorted(unknown)}; legs are {LEGS}")
        ids = [l.servo_id for l in self.legs.values()]
        if len(set(ids)) != len(ids):
            raise ValueError(f"servo ids must be distinct, got {ids}")


class LegSet:
    def __init__(self, config: LegSetConfig, transport: SerialLike | None = None, clock: Clock | None = None):
        self.config = config
        self.bus = LSSBus(config.bus, transport=transport, clock=clock)

    @property
    def ids(self) -> list[int]:
        return [l.servo_id for l in self.config.legs.values()]

    def open(self) -> None:
        """Open the bus, wait for every servo to answer, refuse SafeMode, and hold."""
        self.bus.open()
        try:
            for sid in self.ids:
                self.bus.wait_ready(sid)
                self.bus.check_ready(sid)
                self.bus.halt(sid)
        except BaseException:
            self.bus.halt_all(self.ids, limp=True)
            self.bus.close()
            raise

    def close(self, limp: bool = True) -> None:
        if self.bus.is_open:
            self.bus.halt_all(self.ids, limp=limp)
            self.bus.close()

    def rotate(self, legs: tuple[str, ...], on_poll: Callable[[], None] | None = None) -> RotationReport:
        missing = [n for n in legs if n not in self.config.legs]
        if missing:
            raise ValueError(f"leg(s) {missing} not configured on {self.bus.device} {self.bus.port}")
        group = {self.config.legs[n].servo_id: self.config.legs[n].direction for n in legs}
        return self.bus.rotate(group, self.config.rotation_rad, self.config.speed_rad_s, on_poll=on_poll)

    def stop(self) -> list[str]:
        """Halt then limp every servo; never raises."""
        return self.bus.halt_all(self.ids, limp=True) if self.bus.is_open else []

    def health(self) -> dict[str, ServoHealth]:
        return {name: self.bus.health(l.servo_id) for name, l in self.config.legs.items()}

    def stop_bytes(self) -> tuple[bytes, bytes]:
        """What the dead-man guard writes: halt everything, then limp everything."""
        ids = [*self.ids, BROADCAST_ID]
        return (b"".join(f"#{i}H\r".encode() for i in ids), b"".join(f"#{i}L\r".encode() for i in ids))
