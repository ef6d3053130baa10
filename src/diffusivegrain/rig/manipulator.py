"""Gantry manipulator: a GRBL XY gantry carrying two C-legs (LF, RF) on LSS servos.

The leg pair's orientation is set by hand (a locking magic arm, -90..90 deg); the operator locks
it and the rig records the angle. Positions are tank-frame mm; the gantry works in machine mm:
``machine = origin + signs * tank``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from ..geometry import MANIPULATOR_LEG_GROUPS, legs_for
from .grbl import GrblClient, GrblConfig, GrblStatus
from .legs import LegConfig, LegSet, LegSetConfig
from .lss import LSSBusConfig, RotationReport
from .transport import Clock, SerialLike


def _default_manip_legs() -> dict[str, LegConfig]:
    return {"LF": LegConfig(1, 1), "RF": LegConfig(2, -1)}


@dataclass(frozen=True)
class ManipulatorConfig:
    gantry: GrblConfig = field(default_factory=GrblConfig)
    bus: LSSBusConfig = field(default_factory=LSSBusConfig)
    legs: dict[str, LegConfig] = field(default_factory=_default_manip_legs)
    tank_origin_in_machine_mm: tuple[float, float] = (-605.0, -605.0)  # machine xy of the tank-frame origin
    axis_signs: tuple[int, int] = (1, 1)  # machine axis direction per tank axis
    park_xy_mm: tuple[float, float] = (300.0, 560.0)  # tank frame; out of the way while the operator works
    orientation_range_deg: tuple[float, float] = (-90.0, 90.0)

    def __post_init__(self) -> None:
        if set(self.legs) != {"LF", "RF"}:
            raise ValueError(f"manipulator legs must be LF and RF, got {sorted(self.legs)}")
        if any(s not in (1, -1) for s in self.axis_signs):
            raise ValueError(f"manipulator axis_signs must be +1/-1, got {self.axis_signs}")


class Manipulator:
    def __init__(self, config: ManipulatorConfig, bus_transport: SerialLike | None = None,
                 gantry_transport: SerialLike | None = None, clock: Clock | None = None,
                 speed_rad_s: float | None = None, rotation_rad: float | None = None):
        self.config = config
        kw = {k: v for k, v in (("speed_rad_s", speed_rad_s), ("rotation_rad", rotation_rad)) if v is not None}
        self.legs = LegSet(LegSetConfig(bus=config.bus, legs=config.legs, **kw), bus_transport, clock)
        self.gantry = GrblClient(config.gantry, gantry_transport, clock)
        self.orientation_deg: float | None = None  # locked by the operator; recorded with every step

    # --- connection ---------------------------------------------------------------------
    def open(self, home: bool | None = None) -> None:
        self.legs.open()
        try:
            self.gantry.open()
            if self.config.gantry.home_on_connect if home is None else home:
                self.gantry.home()
        except BaseException:
            self.legs.close()
            raise

    def close(self) -> None:
        try:
            self.legs.close()
        finally:
            self.gantry.close()

    # --- frames -------------------------------------------------------------------------
    def to_machine(self, xy: tuple[float, float]) -> tuple[float, float]:
        (ox, oy), (sx, sy) = self.config.tank_origin_in_machine_mm, self.config.axis_signs
        return ox + sx * float(xy[0]), oy + sy * float(xy[1])

    def to_tank(self, mxy: tuple[float, float]) -> tuple[float, float]:
        (ox, oy), (sx, sy) = self.config.tank_origin_in_machine_mm, self.config.axis_signs
        return (mxy[0] - ox) * sx, (mxy[1] - oy) * sy

    # --- motion -------------------------------------------------------------------------
    def lock_orientation(self, deg: float) -> None:
        lo, hi = self.config.orientation_range_deg
        if not lo <= deg <= hi:
            raise ValueError(f"manipulator orientation {deg} deg outside the lock range {lo}..{hi}")
        self.orientation_deg = float(deg)

    def move_to(self, xy_tank: tuple[float, float]) -> GrblStatus:
        """Centre the leg pair over ``xy_tank`` (legs hold while the gantry moves)."""
        return self.gantry.move_to(*self.to_machine(xy_tank))

    def position_tank(self) -> tuple[float, float]:
        return self.to_tank(self.gantry.status().xy)

    def rotate(self, group: str, on_poll: Callable[[], None] | None = None) -> RotationReport:
        if group not in MANIPULATOR_LEG_GROUPS:
            raise ValueError(f"manipulator leg group must be one of {list(MANIPULATOR_LEG_GROUPS)}, got {group!r}")
        return self.legs.rotate(legs_for(group), on_poll)

    def stop(self) -> list[str]:
        """Legs halt then go limp; the gantry feed-holds and soft-resets. Never raises."""
        problems = self.legs.stop()
        if self.gantry.is_open:
            problems += self.gantry.abort()
        return problems

    def stop_plan(self) -> list[tuple[int | None, bytes, bytes]]:
        h, l = self.legs.stop_bytes()
        return [(self.legs.bus.fileno(), h, l), (self.gantry.fileno(), b"!", b"")]
