"""Lynxmotion LSS smart-servo bus driver (LSS-ST1 C-legs through an LSS adapter board).

Protocol (wiki "LSS communication protocol"): ``#<id><CMD>[value]\\r``; queries answer
``*<id><CMD><value>\\r``; actions answer nothing, so the driver confirms them with queries.
Every reply is checked to echo the queried id and command; a missing reply raises
:class:`DeviceTimeoutError`, a garbled one :class:`DeviceProtocolError` (after ``retries``).
"""
from __future__ import annotations

import math
from typing import Callable
from dataclasses import dataclass, field
from enum import IntEnum

from .errors import DeviceError, DeviceProtocolError, DeviceTimeoutError, ServoFaultError
from .transport import PORT_ERRORS, Clock, SerialLike, open_serial, reopen

BROADCAST_ID = 254


class LSSStatus(IntEnum):
    Unknown = 0
    Limp = 1
    FreeMoving = 2
    Accelerating = 3
    Traveling = 4
    Decelerating = 5
    Holding = 6
    OutsideLimits = 7
    Stuck = 8
    Blocked = 9
    SafeMode = 10


SAFE_MODE_REASONS = {0: "none", 1: "current limit", 2: "input voltage", 3: "temperature"}
FAULT_STATUSES = (LSSStatus.SafeMode, LSSStatus.OutsideLimits)
STALL_STATUSES = (LSSStatus.Stuck, LSSStatus.Blocked)


@dataclass(frozen=True)
class LSSBusConfig:
    port: str = "/dev/ttyUSB0"
    baud: int = 115200
    timeout_s: float = 0.1  # per query (library default 100 ms)
    retries: int = 1  # extra attempts of a query after a timeout or a garbled reply
    startup_timeout_s: float = 3.0  # servos ignore commands ~1.25 s after power-on or RESET
    poll_s: float = 0.1  # status polling while legs rotate
    min_voltage_v: float = 6.0  # below this the servo is reported unhealthy
    max_temperature_c: float = 70.0
    position_wrap_dd: int = 3600  # positions inside +-half of this may be wrapped (0: never unwrap)

    def __post_init__(self) -> None:
        if self.baud <= 0 or self.timeout_s <= 0 or self.retries < 0:
            raise ValueError(f"invalid LSS bus config {self}")


@dataclass
class ServoHealth:
    servo_id: int
    status: str = "?"
    voltage_v: float | None = None
    temperature_c: float | None = None
    model: str = ""
    firmware: str = ""
    safe_mode_reason: str = ""
    error: str = ""

    @property
    def ok(self) -> bool:
        return not self.error and self.status not in ("SafeMode", "OutsideLimits", "?")


@dataclass
class RotationReport:
    """What a group rotation commanded and what the servos reported."""

    wheel_dds: dict[int, int] = field(default_factory=dict)  # commanded 0.1 deg/s per servo
    duration_s: float = 0.0
    start_dd: dict[int, int] = field(default_factory=dict)
    end_dd: dict[int, int] = field(default_factory=dict)
    stalls: list[int] = field(default_factory=list)
    position_wrap_dd: int = 3600

    def turned_deg(self, sid: int) -> float | None:
        """End minus start position; a position the servo reports modulo one turn is unwrapped to the
        whole turns nearest the commanded speed x duration (a stall shows in ``stalls``, not here)."""
        if sid not in self.start_dd or sid not in self.end_dd:
            return None
        raw = self.end_dd[sid] - self.start_dd[sid]
        period = self.position_wrap_dd
        half = period // 2
        if period and all(-half <= p[sid] <= half for p in (self.start_dd, self.end_dd)):
            expected = self.wheel_dds.get(sid, 0) * self.duration_s
            raw += period * round((expected - raw) / period)
        return raw / 10.0


class LSSBus:
    """One serial bus of LSS servos. Use ``connect()`` / ``close()`` or a ``with`` block."""

    device = "LSS bus"

    def __init__(self, config: LSSBusConfig, transport: SerialLike | None = None, clock: Clock | None = None):
        self.config = config
        self.clock = clock or Clock()
        self._given = transport
        self.ser: SerialLike | None = None
        self.tx_log: list[bytes] = []
        self._heard = False  # any valid reply since open (a wrong baud rate gives none)

    # --- connection ---------------------------------------------------------------------
    @property
    def port(self) -> str:
        return getattr(self._given, "port", None) or self.config.port

    @property
    def is_open(self) -> bool:
        return self.ser is not None

    def open(self) -> None:
        if self.ser is not None:
            return
        self.ser = reopen(self._given) if self._given is not None else open_serial(
            self.config.port, self.config.baud, self.config.timeout_s, self.device)
        self.ser.timeout = self.config.timeout_s
        if getattr(self.ser, "baudrate", self.config.baud) != self.config.baud:
            self.ser.baudrate = self.config.baud
        self._heard = False
        self._io(self.ser.reset_input_buffer, "flush")

    def close(self) -> None:
        if self.ser is not None:
            try:
                self.ser.close()
            finally:
                self.ser = None

    def __enter__(self) -> "LSSBus":
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def fileno(self) -> int | None:
        """OS file descriptor of the port (for the dead-man guard), or None in-process."""
        fd = getattr(self.ser, "fd", None)
        return fd if isinstance(fd, int) else None

    # --- framing ------------------------------------------------------------------------
    def _err(self, cls, msg: str, **kw) -> DeviceError:
        return cls(self.device, self.port, msg, **kw)

    def send(self, servo_id: int, cmd: str, value: int | str | None = None) -> None:
        """An action or config command (no reply)."""
        if self.ser is None:
            raise self._err(DeviceError, "not open")
        frame = f"#{servo_id}{cmd}{'' if value is None else value}\r".encode()
        self.tx_log.append(frame)
        self._io(lambda: self.ser.write(frame), "write")

    def _io(self, op: Callable, what: str):
        """A port operation; a port that fails or vanished (pyserial raises OSError subclasses) names the bus."""
        try:
            return op()
        except PORT_ERRORS as e:
            raise self._err(DeviceError, f"{what} failed ({e}); was the adapter unplugged?") from None

    def query(self, servo_id: int, cmd: str, modifier: str = "") -> str:
        """Send a query and return the value string of its checked reply.

        The input is flushed before each attempt, and drained for one more time-out after a
        time-out, so a late reply is never taken for the answer to a later query.
        """
        if servo_id == BROADCAST_ID:
            raise ValueError("never query the broadcast id on a shared bus")
        last: DeviceError | None = None
        for _ in range(self.config.retries + 1):
            self._io(self.ser.reset_input_buffer, "flush")
            self.send(servo_id, cmd, modifier or None)
            try:
                value = self._read_reply(servo_id, cmd)
                self._heard = True
                return value
            except DeviceTimeoutError as e:
                last = e
                self._drain()
            except DeviceProtocolError as e:
                last = e
        assert last is not None
        raise last

    def _drain(self) -> None:
        """Read and drop whatever arrives within one time-out (a reply that came too late)."""
        for _ in range(64):
            if not self._io(lambda: self.ser.read_until(b"\r", 96), "read"):
                return

    def _read_reply(self, servo_id: int, cmd: str) -> str:
        raw = self._io(lambda: self.ser.read_until(b"\r", 96), "read")
        what = f"servo {servo_id} {cmd}"
        if not raw:
            hint = "" if self._heard else (
                f"; nothing has answered on this bus since it opened: check baud (bus.baud = {self.config.baud}, "
                f"LSS factory default 115200), power and servo ids")
            raise self._err(DeviceTimeoutError, f"{what}: no reply within {self.config.timeout_s * 1000:.0f} ms{hint}")
        if not raw.endswith(b"\r"):
            raise self._err(DeviceProtocolError, f"{what}: incomplete reply {raw!r}")
        star = raw.rfind(b"*")
        try:
            body = raw[star + 1:-1].decode("ascii") if star >= 0 else ""
        except UnicodeDecodeError:
            body = ""
        if star < 0 or not body:
            raise self._err(DeviceProtocolError, f"{what}: garbled reply {raw!r}")
        digits = len(body) - len(body.lstrip("0123456789"))
        if digits == 0 or not body[digits:].isprintable():
            raise self._err(DeviceProtocolError, f"{what}: garbled reply {raw!r}")
        rid, rest = int(body[:digits]), body[digits:]
        if rid != servo_id:
            raise self._err(DeviceProtocolError, f"{what}: reply from id {rid} ({raw!r})")
        if not rest.startswith(cmd):
            raise self._err(DeviceProtocolError, f"{what}: reply echoes {rest!r}, not {cmd} ({raw!r})")
        return rest[len(cmd):]

    def query_int(self, servo_id: int, cmd: str, modifier: str = "") -> int:
        v = self.query(servo_id, cmd, modifier)
        try:
            return int(v)
        except ValueError:
            raise self._err(DeviceProtocolError, f"servo {servo_id} {cmd}: non-numeric value {v!r}") from None

    # --- queries ------------------------------------------------------------------------
    def status(self, servo_id: int) -> LSSStatus:
        code = self.query_int(servo_id, "Q")
        try:
            return LSSStatus(code)
        except ValueError:
            raise self._err(DeviceProtocolError, f"servo {servo_id}: unknown status code {code}") from None

    def safe_mode_reason(self, servo_id: int) -> str:
        return SAFE_MODE_REASONS.get(self.query_int(servo_id, "Q", "1"), "unknown")

    def voltage_v(self, servo_id: int) -> float:
        return self.query_int(servo_id, "QV") / 1000.0

    def temperature_c(self, servo_id: int) -> float:
        return self.query_int(servo_id, "QT") / 10.0

    def current_a(self, servo_id: int) -> float:
        return self.query_int(servo_id, "QC") / 1000.0

    def position_dd(self, servo_id: int) -> int:
        return self.query_int(servo_id, "QD")

    def wheel_speed_dds(self, servo_id: int) -> int:
        return self.query_int(servo_id, "QWD")

    def model(self, servo_id: int) -> str:
        return self.query(servo_id, "QMS")

    def firmware(self, servo_id: int) -> str:
        return self.query(servo_id, "QF")

    def health(self, servo_id: int) -> ServoHealth:
        h = ServoHealth(servo_id)
        try:
            st = self.status(servo_id)
            h.status = st.name
            if st == LSSStatus.SafeMode:
                h.safe_mode_reason = self.safe_mode_reason(servo_id)
            h.voltage_v = self.voltage_v(servo_id)
            h.temperature_c = self.temperature_c(servo_id)
            h.model = self.model(servo_id)
            h.firmware = self.firmware(servo_id)
            if h.voltage_v < self.config.min_voltage_v:
                h.error = f"low voltage {h.voltage_v:.2f} V"
            elif h.temperature_c > self.config.max_temperature_c:
                h.error = f"hot {h.temperature_c:.1f} C"
        except DeviceError as e:
            h.error = e.detail
        return h

    # --- actions ------------------------------------------------------------------------
    def halt(self, servo_id: int) -> None:
        self.send(servo_id, "H")

    def limp(self, servo_id: int) -> None:
        self.send(servo_id, "L")

    def wheel(self, servo_id: int, dds: int) -> None:
        """Wheel mode at ``dds`` 0.1 deg/s (signed)."""
        self.send(servo_id, "WD", int(dds))

    def reset(self, servo_id: int) -> None:
        self.send(servo_id, "RESET")

    def wait_ready(self, servo_id: int, timeout_s: float | None = None) -> LSSStatus:
        """Poll ``Q`` until the servo answers (start-up after power-on or RESET)."""
        timeout_s = self.config.startup_timeout_s if timeout_s is None else timeout_s
        t_end = self.clock.monotonic() + timeout_s
        last: DeviceError | None = None
        while True:
            try:
                return self.status(servo_id)
            except (DeviceTimeoutError, DeviceProtocolError) as e:
                last = e
            if self.clock.monotonic() >= t_end:
                raise self._err(DeviceTimeoutError,
                                f"servo {servo_id} did not answer within {timeout_s:.2f} s of start-up ({last.detail})")
            self.clock.sleep(0.05)

    def check_ready(self, servo_id: int) -> LSSStatus:
        """Status, raising :class:`ServoFaultError` on SafeMode or OutsideLimits."""
        st = self.status(servo_id)
        if st in FAULT_STATUSES:
            reason = self.safe_mode_reason(servo_id) if st == LSSStatus.SafeMode else ""
            raise self._err(ServoFaultError, f"servo {servo_id} is in {st.name}"
                            + (f" ({reason}); RESET or power-cycle it" if reason else ""),
                            servo_id=servo_id, status=st.name, reason=reason)
        return st

    def halt_all(self, servo_ids, limp: bool = False) -> list[str]:
        """Best effort, never raises: H to each servo and to broadcast, then L if ``limp``. Returns failures."""
        failures = []
        for cmd in ("H", "L") if limp else ("H",):
            for sid in [*servo_ids, BROADCAST_ID]:
                try:
                    self.send(sid, cmd)
                except Exception as e:  # noqa: BLE001 - safety path must go on
                    failures.append(f"#{sid}{cmd}: {e}")
        return failures

    def rotate(self, legs: dict[int, int], angle_rad: float, speed_rad_s: float,
               on_poll: Callable[[], None] | None = None) -> RotationReport:
        """Turn each servo ``legs[id]`` (direction +1/-1) by ``angle_rad`` at ``speed_rad_s`` in wheel mode.

        All start together; the status is polled while they turn (SafeMode -> fault, Stuck/Blocked
        -> reported stall); all are halted at the end, or at once on any error. ``on_poll`` runs at
        every poll (the rig grabs frames during the action there).
        """
        if speed_rad_s <= 0 or angle_rad < 0:
            raise ValueError("speed must be > 0 and angle >= 0")
        rep = RotationReport(position_wrap_dd=self.config.position_wrap_dd)
        dds = int(round(math.degrees(speed_rad_s) * 10))
        ids = list(legs)
        try:
            for sid in ids:
                self.check_ready(sid)
                rep.start_dd[sid] = self.position_dd(sid)
            duration = angle_rad / speed_rad_s
            t0 = self.clock.monotonic()
            for sid in ids:
                rep.wheel_dds[sid] = dds * (1 if legs[sid] >= 0 else -1)
                self.wheel(sid, rep.wheel_dds[sid])
            poll_cost = 0.0  # how long one round of status queries takes
            while True:
                left = duration - (self.clock.monotonic() - t0)
                if left <= poll_cost:
                    if left > 0:
                        self.clock.sleep(left)
                    break
                self.clock.sleep(min(left - poll_cost, self.config.poll_s))
                if duration - (self.clock.monotonic() - t0) <= 1.5 * poll_cost:
                    continue  # too close to the end to poll without overshooting
                tp = self.clock.monotonic()
                for sid in ids:
                    st = self.check_ready(sid)
                    if st in STALL_STATUSES and sid not in rep.stalls:
                        rep.stalls.append(sid)
                if on_poll is not None:
                    on_poll()
                poll_cost = max(poll_cost, self.clock.monotonic() - tp)
            for sid in ids:
                self.halt(sid)
            rep.duration_s = self.clock.monotonic() - t0
            for sid in ids:
                rep.end_dd[sid] = self.position_dd(sid)
        except BaseException:
            self.halt_all(ids)
            raise
        return rep
