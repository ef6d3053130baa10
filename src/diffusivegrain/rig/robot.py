"""The quadruped: four C-legs (LF, RF, LH, RH) on LSS servos; the six actions of paper Sec. 2."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from ..geometry import LEGS, ROBOT_ACTIONS, legs_for
from .legs import LegConfig, LegSet, LegSetConfig
from .lss import LSSBusConfig, RotationReport
from .transport import Clock, SerialLike


def _default_robot_legs() -> dict[str, LegConfig]:
    return {"LF": LegConfig(1, 1), "RF": LegConfig(2, -1), "LH": LegConfig(3, 1), "RH": LegConfig(4, -1)}


@dataclass(frozen=True)
class RobotConfig:
    bus: LSSBusConfig = field(default_factory=lambda: LSSBusConfig(port="/dev/ttyUSB1"))
    legs: dict[str, LegConfig] = field(default_factory=_default_robot_legs)

    def __post_init__(self) -> None:
        if set(self.legs) != set(LEGS):
            raise ValueError(f"robot legs must be {LEGS}, got {sorted(self.legs)}")


class Robot:
    def __init__(self, config: RobotConfig, bus_transport: SerialLike | None = None, clock: Clock | None = None,
                 speed_rad_s: float | None = None, rotation_rad: float | None = None):
        self.config = config
        kw = {k: v for k, v in (("speed_rad_s", speed_rad_s), ("rotation_rad", rotation_rad)) if v is not None}
        self.legs = LegSet(LegSetConfig(bus=config.bus, legs=config.legs, **kw), bus_transport, clock)

    def open(self) -> None:
        self.legs.open()

    def close(self) -> None:
        self.legs.close()

    def act(self, action: str, on_poll: Callable[[], None] | None = None) -> RotationReport:
        """Rotate the action's leg group backward (one turn at pi rad/s), synchronously."""
        if action not in ROBOT_ACTIONS:
            raise ValueError(f"robot action must be one of {list(ROBOT_ACTIONS)}, got {action!r}")
        return self.legs.rotate(legs_for(action), on_poll)

    def stop(self) -> list[str]:
        return self.legs.stop()

    def stop_plan(self) -> list[tuple[int | None, bytes, bytes]]:
        h, l = self.legs.stop_bytes()
        return [(self.legs.bus.fileno(), h, l)]
