"""Lynxmotion LSS bus emulator: ASCII ``#<id><CMD>[value][modifiers]\\r`` in, ``*<id><CMD><value>\\r`` out.

Models, per servo: status codes (plain ``Q``), wheel-mode speed (``WD`` 0.1 deg/s, ``WR`` rpm),
position integrated over the shared clock (``QD``, 0.1 deg), halt/hold (``H``), limp (``L``),
voltage/temperature/current, model and firmware, ``RESET`` with a 1.25 s deaf start-up, SafeMode
(entered on demand; only ``RESET`` leaves it) and broadcast id 254 (acts, never answers).
Unknown commands are ignored, as the servos do. Every frame received is logged in ``rx_log``.

Line behaviour (LSS-ST1 manual, "LSS communication protocol" and "Configure baud rate (CB)"): the
servos listen at one baud rate (factory 115200); bytes sent at another rate arrive as framing
garbage and are never answered. ``reply_delay_s`` makes replies arrive late (a slow or busy bus),
and a servo may report its position modulo one turn (``position_wrap_dd``, 3600 = 0.1 deg units)
instead of the virtual multi-turn position; the ST1's wheel-mode reporting is unconfirmed on
hardware, so both are options. An unplugged adapter is the transport's ``vanish()``.
"""
from __future__ import annotations

import re
import threading
import time
from dataclasses import dataclass, field
from typing import Callable

from ..transport import Clock

BROADCAST = 254
STARTUP_S = 1.25

# status codes of the plain Q query
UNKNOWN, LIMP, FREE_MOVING, ACCELERATING, TRAVELING, DECELERATING, HOLDING, OUTSIDE_LIMITS, STUCK, BLOCKED, \
    SAFE_MODE = range(11)

# longest first so "QWD" is not read as "Q" + "WD"
_QUERIES = ("QMS", "QWD", "QWR", "QID", "QFD", "QV", "QT", "QC", "QD", "QF", "QN", "QB", "Q")
_ACTIONS = ("RESET", "MD", "WD", "WR", "D", "H", "L")
_FRAME = re.compile(rb"^#(\d+)([A-Z]+)(-?\d+)?((?:[A-Z]+-?\d+)*)$")


@dataclass
class ServoState:
    servo_id: int
    model: str = "LSS-ST1"
    firmware: int = 368
    serial_number: str = "12345678"
    voltage_mv: int = 11200
    temperature_dc: int = 301  # 0.1 degC
    current_ma: int = 40
    status: int = LIMP
    safe_mode_reason: int = 0  # 0 none, 1 current, 2 voltage, 3 temperature
    wheel_dds: float = 0.0  # wheel speed, 0.1 deg/s
    position_dd: float = 0.0  # 0.1 deg, not wrapped (virtual position)
    deaf_until: float = 0.0
    # fault injection
    silent: bool = False  # ignores everything (disconnected / wrong id)
    mute: bool = False  # acts on commands but never answers (broken reply line: read timeouts)
    garble: bool = False  # answers with line noise
    reply_as: int | None = None  # answers with another id
    reply_delay_s: float = 0.0  # answers this long after the query (clock seconds)
    position_wrap_dd: int = 0  # QD reports position modulo this (e.g. 3600), centred on 0; 0 = virtual
    commands: list[str] = field(default_factory=list)  # action commands received, e.g. "WD1800"


class LSSBusEmulator:
    """All servos on one bus. ``receive(bytes)`` in; output goes to ``emit`` (set by the transport)."""

    def __init__(self, servo_ids=(0,), clock: Clock | None = None, baud: int = 115200, **servo_kw):
        self.clock = clock or Clock()
        self.baud = baud
        self.line_baud = baud  # the rate the host sends at (set by the transport)
        self.servos: dict[int, ServoState] = {i: ServoState(i, **servo_kw) for i in servo_ids}
        self.emit: Callable[[bytes], None] = lambda b: None
        self.rx_log: list[bytes] = []
        self.noise: bytes = b""  # emitted once before the next reply (bus noise)
        self._rx = bytearray()
        self._t = self.clock.monotonic()
        self._lock = threading.RLock()

    # --- fault injection ----------------------------------------------------------------
    def enter_safe_mode(self, servo_id: int, reason: int = 3) -> None:
        with self._lock:
            s = self.servos[servo_id]
            self._advance()
            s.status, s.safe_mode_reason, s.wheel_dds = SAFE_MODE, reason, 0.0

    def power_cycle(self) -> None:
        with self._lock:
            now = self.clock.monotonic()
            for s in self.servos.values():
                self._reset(s, now)

    # --- byte interface -----------------------------------------------------------------
    def receive(self, data: bytes) -> None:
        with self._lock:
            if self.line_baud != self.baud:
                data = bytes((b * 7 + 0x55) & 0xFF for b in data if b != 0x0D)  # framing errors: never a frame
            self._rx += data
            while True:
                i = self._rx.find(b"\r")
                if i < 0:
                    return
                frame = bytes(self._rx[:i])
                del self._rx[: i + 1]
                j = frame.rfind(b"#")  # a frame starts at its last '#'; noise before it is dropped
                if j >= 0:
                    self._handle(frame[j:])

    # --- model --------------------------------------------------------------------------
    def _advance(self) -> None:
        now = self.clock.monotonic()
        dt = now - self._t
        self._t = now
        for s in self.servos.values():
            if s.wheel_dds:
                s.position_dd += s.wheel_dds * dt

    def _reset(self, s: ServoState, now: float) -> None:
        s.status, s.safe_mode_reason, s.wheel_dds = LIMP, 0, 0.0
        s.deaf_until = now + STARTUP_S

    def _handle(self, frame: bytes) -> None:
        self.rx_log.append(frame + b"\r")
        m = _FRAME.match(frame)
        if not m:
            return  # servos ignore malformed frames
        sid, word, value = int(m.group(1)), m.group(2).decode(), m.group(3)
        targets = list(self.servos.values()) if sid == BROADCAST else [self.servos[sid]] if sid in self.servos else []
        self._advance()
        now = self.clock.monotonic()
        for s in targets:
            if now < s.deaf_until or s.silent:
                continue
            if word in _QUERIES:
                if sid != BROADCAST and not s.mute:
                    self._query(s, word, value)
            elif word in _ACTIONS:
                self._action(s, word, int(value) if value else None, now)

    def _action(self, s: ServoState, cmd: str, value: int | None, now: float) -> None:
        s.commands.append(cmd + ("" if value is None else str(value)))
        if cmd == "RESET":
            self._reset(s, now)
            return
        if s.status == SAFE_MODE:
            return  # only RESET leaves SafeMode
        if cmd == "L":
            s.status, s.wheel_dds = LIMP, 0.0
        elif cmd == "H":
            s.status, s.wheel_dds = HOLDING, 0.0
        elif cmd == "WD" and value is not None:
            s.wheel_dds = float(value)
            s.status = TRAVELING if value else HOLDING
        elif cmd == "WR" and value is not None:
            s.wheel_dds = value * 3600.0 / 60.0  # rpm -> 0.1 deg/s
            s.status = TRAVELING if value else HOLDING
        elif cmd == "D" and value is not None:
            s.position_dd, s.wheel_dds, s.status = float(value), 0.0, HOLDING
        elif cmd == "MD" and value is not None:
            s.position_dd, s.wheel_dds, s.status = s.position_dd + value, 0.0, HOLDING

    def _query(self, s: ServoState, cmd: str, value: bytes | None) -> None:
        if cmd == "Q":
            v = str(s.safe_mode_reason) if value == b"1" else str(s.status)
        else:
            v = {
                "QV": str(s.voltage_mv), "QT": str(s.temperature_dc), "QC": str(s.current_ma),
                "QD": str(self._reported_position(s)), "QWD": str(int(round(s.wheel_dds))),
                "QWR": str(int(round(s.wheel_dds * 60 / 3600))), "QMS": s.model, "QF": str(s.firmware),
                "QN": s.serial_number, "QID": str(s.servo_id), "QB": str(self.baud), "QFD": "DIS",
            }[cmd]
        sid = s.servo_id if s.reply_as is None else s.reply_as
        reply = f"*{sid}{cmd}{v}\r".encode()
        if s.garble:
            reply = b"*\x8f\xf3" + bytes(reversed(reply[1:-1])) + b"\xfe\r"
        if self.noise:
            reply, self.noise = self.noise + reply, b""
        if s.reply_delay_s > 0:
            t_due = self.clock.monotonic() + s.reply_delay_s
            threading.Thread(target=self._emit_at, args=(t_due, reply), daemon=True).start()
        else:
            self.emit(reply)

    def _emit_at(self, t_due: float, reply: bytes) -> None:
        while self.clock.monotonic() < t_due:
            time.sleep(0.001)
        self.emit(reply)

    @staticmethod
    def _reported_position(s: ServoState) -> int:
        p = int(round(s.position_dd))
        if s.position_wrap_dd:
            half = s.position_wrap_dd // 2
            p = (p + half) % s.position_wrap_dd - half
        return p
