"""Typed device errors of the physical rig. Every message names the device and its port."""
from __future__ import annotations

from .base import RigError


class DeviceError(RigError):
    """A fault on one device. ``device`` is e.g. ``"LSS bus"``, ``port`` the serial port or camera id."""

    def __init__(self, device: str, port: str, message: str):
        self.device, self.port, self.detail = device, port, message
        super().__init__(f"{device} on {port}: {message}")


class DevicePortError(DeviceError):
    """The port cannot be opened (missing, busy, no permission)."""


class DeviceTimeoutError(DeviceError):
    """A reply did not arrive in time."""


class DeviceProtocolError(DeviceError):
    """A reply was garbled, echoed the wrong id or command, or broke the protocol."""


class ServoFaultError(DeviceError):
    """A servo reported a fault status (SafeMode, OutsideLimits)."""

    def __init__(self, device: str, port: str, message: str, servo_id: int, status: str, reason: str = ""):
        self.servo_id, self.status, self.reason = servo_id, status, reason
        super().__init__(device, port, message)


class GantryAlarmError(DeviceError):
    """GRBL raised ``ALARM:N``; the gantry must be homed or unlocked before it moves again."""

    def __init__(self, device: str, port: str, code: int, message: str = ""):
        self.code = code
        super().__init__(device, port, message or f"ALARM:{code} ({GRBL_ALARMS.get(code, 'unknown alarm')})")


class GantryCommandError(DeviceError):
    """GRBL answered ``error:N`` to a line."""

    def __init__(self, device: str, port: str, line: str, code: int):
        self.line, self.code = line, code
        super().__init__(device, port, f"{line!r} -> error:{code} ({GRBL_ERRORS.get(code, 'unknown error')})")


class GantryLimitError(DeviceError):
    """A move target lies outside the configured soft limits; nothing was sent."""


class CameraTimeoutError(DeviceError):
    """No frame arrived within the frame timeout."""


class OperatorAbort(RigError):
    """The operator declined to start a trial."""

    hint = ""


GRBL_ALARMS = {
    1: "hard limit triggered", 2: "soft limit: target exceeds travel", 3: "reset while in motion",
    4: "probe fail", 5: "probe fail", 6: "homing fail: reset during cycle", 7: "homing fail: door opened",
    8: "homing fail: pull-off failed to clear limit switch", 9: "homing fail: limit switch not found",
    10: "homing fail: second dual-axis switch",
}
GRBL_ERRORS = {
    1: "expected command letter", 2: "bad number format", 3: "invalid $ statement",
    5: "homing not enabled ($22=0)", 8: "not idle",
    9: "G-code locked out during alarm or jog", 10: "soft limits need homing enabled", 15: "jog exceeds travel",
    20: "unsupported or invalid g-code command", 22: "feed rate not set", 24: "two g-codes need axis words",
    33: "invalid target",
}
