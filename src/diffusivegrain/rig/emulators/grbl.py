"""GRBL 1.1h emulator for a two-axis gantry, with the stock firmware's behaviour.

Serial interface (grbl ``doc/markdown/interface.md``): lines end at ``\\n`` *or* ``\\r``, so
``\\r\\n`` is a line and an empty line, each answered by ``ok`` (``protocol.c``,
``protocol_main_loop``). Every line gets exactly one ``ok`` or ``error:N``. Realtime bytes ``?``
``!`` ``~`` ``0x18`` ``0x85`` act at once. Push messages: ``<...>`` status reports, the
``Grbl 1.1h ['$' for help]`` banner after reset (and when the port is opened: the Arduino resets on
DTR), ``ALARM:N`` and ``[MSG:...]``. The serial receive buffer holds 127 bytes (``serial.h``
``RX_BUFFER_SIZE`` 128, one slot kept free); bytes beyond it are dropped (``serial.c`` RX ISR).

Behaviour copied from the 1.1h source, per file:

- ``defaults.h`` (DEFAULTS_GENERIC): ``$110``/``$111`` max rate 500 mm/min, ``$120``/``$121``
  acceleration 10 mm/s^2, ``$27`` homing pull-off 1.000 mm, ``$10=1`` (report MPos), ``$23=0``
  (home towards +). A commanded feed above the max rate is silently limited (``planner.c``).
- ``limits.c`` ``limits_go_home``: homing ends at the switches minus the pull-off and sets that point
  to ``-$27`` on each axis; ``HOMING_FORCE_SET_ORIGIN`` is commented out in ``config.h``. Machine
  space is therefore ``-$130..0`` (``-$131..0``); ``system.c`` ``system_check_travel_limits``
  raises the soft-limit alarm (``ALARM:2``, critical: only a reset is processed) for any target
  above 0 or below ``-max_travel``.
- ``protocol.c`` feed hold: ``!`` while moving gives ``Hold:1`` (decelerating at ``$120``), then
  ``Hold:0`` once stopped; ``!`` at Idle gives ``Hold:0`` at once; ``~`` resumes only from ``Hold:0``.
- ``motion_control.c`` ``mc_reset``: a reset while in a cycle, homing or an unfinished hold
  (``Run``, ``Jog``, ``Home``, ``Hold:1``) kills the steppers: ``ALARM:3`` (``ALARM:6`` during
  homing) and position is lost; at ``Hold:0`` or ``Idle`` position is kept and the state is Idle.
- ``gcode.c``: ``G90`` targets are work coordinates (machine = work + WCO, WCO = G54 offset + G92
  offset); ``G53`` makes one move in machine coordinates; ``G92``/``G92.1`` and ``G10 L2 P1`` set
  the offsets; ``$#`` prints them.
- ``report.c`` ``report_realtime_status``: ``MPos`` or ``WPos`` per ``$10``; ``WCO:`` only every 10
  reports when idle, every 30 when busy, and in the next report after an offset changes.

Motion runs on the shared clock: ``G0``/``G1`` queue in a 15-block planner and are acknowledged at
once; ``G4`` is acknowledged only when the planner is empty, ``$H`` only when homing ends. Boots in
Alarm when homing is enabled (``$22=1``). Accelerations other than the feed-hold ramp are not
modelled (moves start and end at the programmed rate).
"""
from __future__ import annotations

import math
import re
import threading
from collections import deque
from dataclasses import dataclass
from typing import Callable

from ..transport import Clock

BANNER = b"\r\nGrbl 1.1h ['$' for help]\r\n"
UNLOCK_MSG = b"[MSG:'$H'|'$X' to unlock]\r\n"
PLANNER_BLOCKS = 15
RX_BUFFER_BYTES = 127
WCO_REFRESH_IDLE, WCO_REFRESH_BUSY = 10, 30
_WORD = re.compile(r"([A-Z])(-?\d*\.?\d*)")


@dataclass
class _Move:
    start: tuple[float, float, float]
    target: tuple[float, float, float]
    feed: float  # mm/min
    done_mm: float = 0.0

    @property
    def length(self) -> float:
        return math.dist(self.start, self.target)


class GrblEmulator:
    def __init__(self, clock: Clock | None = None, homing_enabled: bool = True,
                 travel_mm: tuple[float, float, float] = (700.0, 700.0, 100.0), soft_limits: bool = True,
                 max_rate_mm_min: float = 500.0, acceleration_mm_s2: float = 10.0, homing_s: float = 1.0,
                 reset_on_open: bool = True):
        self.clock = clock or Clock()
        self.settings = {10: 1, 20: int(soft_limits), 21: 0, 22: int(homing_enabled), 23: 0, 27: 1.0,
                         110: max_rate_mm_min, 111: max_rate_mm_min, 112: max_rate_mm_min,
                         120: acceleration_mm_s2, 121: acceleration_mm_s2, 122: acceleration_mm_s2,
                         130: travel_mm[0], 131: travel_mm[1], 132: travel_mm[2]}
        self.homing_s = homing_s
        self.reset_on_open = reset_on_open  # an Arduino resets when the port asserts DTR
        self.emit: Callable[[bytes], None] = lambda b: None
        self.rx_lines: list[str] = []  # every line received, in order
        self.rx_realtime: list[bytes] = []  # every realtime byte received
        self.rx_dropped = 0  # bytes lost to a full receive buffer
        self.alarms: list[int] = []  # every ALARM:N raised
        self.mpos = [0.0, 0.0, 0.0]
        self.g54 = [0.0, 0.0, 0.0]
        self.g92 = [0.0, 0.0, 0.0]
        self.state = "Alarm" if homing_enabled else "Idle"
        self.critical = False
        self.homed = False
        self.absolute = True
        self.feed: float | None = None
        self.alarm_on_move: tuple[int, float] | None = None  # fault injection: (code, fraction of next move)
        self.silent = False  # fault injection: stop answering lines
        self.garbage: bytes | None = None  # fault injection: send this instead of the next ack
        self.noise: bytes | None = None  # fault injection: send this line before the next ack
        self._speed = 0.0  # mm/s along the current block
        self._planner: deque[_Move] = deque()
        self._lines: deque[str] = deque()
        self._rx = bytearray()
        self._generation = 0  # bumped by soft reset: abandons the line being executed
        self._wco_counter = 0
        self._cv = threading.Condition()
        self._stop = False
        self._t = self.clock.monotonic()
        self._threads = [threading.Thread(target=self._motion, daemon=True, name="grbl-motion"),
                         threading.Thread(target=self._executor, daemon=True, name="grbl-exec")]
        for t in self._threads:
            t.start()

    @property
    def wco(self) -> list[float]:
        return [a + b for a, b in zip(self.g54, self.g92)]

    def boot(self) -> None:
        """Power-on: banner (and the unlock hint when homing is enabled)."""
        self.emit(BANNER + (UNLOCK_MSG if self.state == "Alarm" else b""))

    def port_opened(self) -> None:
        """The host opened the port: DTR resets the board (position lost), then the banner."""
        if not self.reset_on_open:
            return
        with self._cv:
            self._planner.clear()
            self._lines.clear()
            self._rx.clear()
            self._generation += 1
            self.mpos, self.g92, self._speed = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 0.0
            self.critical, self.homed, self.feed, self.absolute = False, False, None, True
            self.state = "Alarm" if self.settings[22] else "Idle"
            self.boot()

    def close(self) -> None:
        with self._cv:
            self._stop = True
            self._cv.notify_all()
        for t in self._threads:
            t.join(timeout=1.0)

    # --- byte interface -----------------------------------------------------------------
    def receive(self, data: bytes) -> None:
        for b in data:
            c = bytes([b])
            if c in (b"?", b"!", b"~") or b >= 0x80 or b == 0x18:
                self.rx_realtime.append(c)
                self._realtime(c)
                continue
            with self._cv:
                if len(self._rx) + sum(len(l) + 1 for l in self._lines) >= RX_BUFFER_BYTES:
                    self.rx_dropped += 1
                    continue
                if c in (b"\n", b"\r"):
                    line = self._rx.decode(errors="replace").strip()
                    self._rx.clear()
                    self.rx_lines.append(line)
                    if not self.critical:
                        self._lines.append(line)
                        self._cv.notify_all()
                else:
                    self._rx += c

    def _realtime(self, c: bytes) -> None:
        with self._cv:
            if c == b"?":
                if not self.critical:
                    self._report()
            elif c == b"!":
                if self.state in ("Run", "Jog"):
                    self.state = "Hold:1"
                elif self.state == "Idle":
                    self.state = "Hold:0"
            elif c == b"~":
                if self.state == "Hold:0":
                    self.state = "Run" if self._planner else "Idle"
            elif c == b"\x18":
                self._soft_reset()
            elif c == b"\x85":
                if self.state == "Jog":
                    self._planner.clear()
                    self.state = "Idle"
            self._cv.notify_all()

    def _soft_reset(self) -> None:
        lost = self.state in ("Run", "Jog", "Home", "Hold:1")
        if lost:
            self._raise(6 if self.state == "Home" else 3)
        self._planner.clear()
        self._lines.clear()
        self._rx.clear()
        self._generation += 1
        self._speed = 0.0
        self.critical = False
        self.feed = None
        self.absolute = True
        if lost or self.state == "Alarm" or (self.settings[22] and not self.homed):
            self.state = "Alarm"
            self.homed = self.homed and not lost
        else:
            self.state = "Idle"
        self.emit(BANNER + (UNLOCK_MSG if self.state == "Alarm" else b""))

    def _report(self) -> None:
        wpos = not (int(self.settings[10]) & 1)
        pos = [m - w for m, w in zip(self.mpos, self.wco)] if wpos else self.mpos
        feed = self._speed * 60.0 if self.state in ("Run", "Hold:1") else 0
        fields = [self.state, f"{'WPos' if wpos else 'MPos'}:{pos[0]:.3f},{pos[1]:.3f},{pos[2]:.3f}",
                  f"FS:{feed:.0f},0"]
        if self._wco_counter > 0:
            self._wco_counter -= 1
        else:
            busy = self.state in ("Run", "Home", "Jog") or self.state.startswith("Hold")
            self._wco_counter = (WCO_REFRESH_BUSY if busy else WCO_REFRESH_IDLE) - 1
            fields.append("WCO:" + ",".join(f"{v:.3f}" for v in self.wco))
        if self.critical:
            fields.append("Pn:X")
        self.emit(("<" + "|".join(fields) + ">\r\n").encode())

    def _raise(self, code: int) -> None:
        self.alarms.append(code)
        self.emit(f"ALARM:{code}\r\n".encode())

    def _alarm(self, code: int, critical: bool) -> None:
        self._planner.clear()
        self._lines.clear()
        self._generation += 1
        self._speed = 0.0
        self.state, self.homed = "Alarm", False
        self.critical = critical
        self._raise(code)
        if critical:
            self.emit(b"[MSG:Reset to continue]\r\n")

    # --- threads ------------------------------------------------------------------------
    def _motion(self) -> None:
        while True:
            with self._cv:
                if self._stop:
                    return
                now = self.clock.monotonic()
                dt, self._t = now - self._t, now
                if self.state in ("Run", "Hold:1") and self._planner:
                    self._step(dt)
                elif self.state == "Hold:1":
                    self.state, self._speed = "Hold:0", 0.0
                self._cv.wait(0.002)

    def _step(self, dt: float) -> None:
        m = self._planner[0]
        if self.state == "Run":
            self._speed = m.feed / 60.0
        else:  # feed hold: decelerate at the slowest axis acceleration, then Hold:0
            self._speed = max(0.0, self._speed - min(self.settings[120], self.settings[121]) * dt)
            if self._speed == 0.0:
                self.state = "Hold:0"
                return
        m.done_mm = min(m.length, m.done_mm + self._speed * dt)
        f = m.done_mm / m.length if m.length else 1.0
        self.mpos = [a + (b - a) * f for a, b in zip(m.start, m.target)]
        if self.alarm_on_move and f >= self.alarm_on_move[1]:
            code, _ = self.alarm_on_move
            self.alarm_on_move = None
            self._alarm(code, critical=code in (1, 2))
            return
        if f >= 1.0:
            self._planner.popleft()
            if not self._planner:
                self._speed = 0.0
                self.state = "Idle" if self.state == "Run" else "Hold:0"
        self._cv.notify_all()

    def _executor(self) -> None:
        while True:
            with self._cv:
                while not self._lines and not self._stop:
                    self._cv.wait()
                if self._stop:
                    return
                line = self._lines.popleft()
                gen = self._generation
                reply = self._execute(line, gen)
                if reply is None or gen != self._generation or self.silent:
                    continue  # abandoned by reset or alarm
                if self.garbage is not None:
                    reply, self.garbage = self.garbage, None
                if self.noise is not None:
                    reply, self.noise = self.noise + reply, None
                self.emit(reply)

    def _wait(self, pred: Callable[[], bool], gen: int, timeout: float | None = None) -> bool:
        """Wait (holding the condition) until ``pred``; False if a reset/alarm intervened."""
        t_end = None if timeout is None else self.clock.monotonic() + timeout
        while gen == self._generation and not self._stop:
            if pred():
                return True
            if t_end is not None and self.clock.monotonic() >= t_end:
                return True
            self._cv.wait(0.002)
        return False

    # --- line execution -------------------------------------------------------------------
    def _execute(self, line: str, gen: int) -> bytes | None:
        s = line.upper().replace(" ", "")
        if s == "":
            return b"ok\r\n"
        if s.startswith("$"):
            return self._dollar(s, gen)
        if self.state == "Alarm":
            return b"error:9\r\n"
        return self._gcode(s, gen)

    def _dollar(self, s: str, gen: int) -> bytes | None:
        if s == "$H":
            if not self.settings[22]:
                return b"error:5\r\n"
            self.state = "Home"
            t0 = self.clock.monotonic()
            if not self._wait(lambda: self.clock.monotonic() - t0 >= self.homing_s, gen):
                return None
            pull_off = float(self.settings[27])
            self.mpos = [-pull_off] * 3  # limits_go_home: the pulled-off point is -$27 (homing towards +)
            self.state, self.homed = "Idle", True
            return b"ok\r\n"
        if s == "$X":
            if self.state == "Alarm":
                self.state = "Idle"
                return b"[MSG:Caution: Unlocked]\r\nok\r\n"
            return b"ok\r\n"
        if s == "$I":
            return b"[VER:1.1h.20190825:]\r\n[OPT:V,15,128]\r\nok\r\n"
        if s == "$$":
            body = "".join(f"${k}={v:.3f}\r\n" if isinstance(v, float) else f"${k}={v}\r\n"
                           for k, v in sorted(self.settings.items()))
            return body.encode() + b"ok\r\n"
        if s == "$#":
            fmt = lambda v: ",".join(f"{x:.3f}" for x in v)  # noqa: E731
            zero = [0.0, 0.0, 0.0]
            body = (f"[G54:{fmt(self.g54)}]\r\n" + "".join(f"[G{n}:{fmt(zero)}]\r\n" for n in (55, 56, 57, 58, 59, 28, 30))
                    + f"[G92:{fmt(self.g92)}]\r\n[TLO:0.000]\r\n[PRB:{fmt(zero)}:0]\r\n")
            return body.encode() + b"ok\r\n"
        if s == "$G":
            return f"[GC:G0 G54 G17 G21 {'G90' if self.absolute else 'G91'} G94 M5 M9 T0 F{self.feed or 0:.0f} S0]\r\nok\r\n".encode()
        m = re.fullmatch(r"\$(\d+)=(-?\d+\.?\d*)", s)
        if m:
            if self.state not in ("Idle", "Alarm"):
                return b"error:8\r\n"
            k, v = int(m.group(1)), float(m.group(2))
            self.settings[k] = v if k >= 100 or k == 27 else int(v)
            return b"ok\r\n"
        return b"error:3\r\n"

    def _gcode(self, s: str, gen: int) -> bytes | None:
        if _WORD.sub("", s):
            return b"error:1\r\n"
        words: dict[str, list[float]] = {}
        for letter, num in _WORD.findall(s):
            if num in ("", "-", ".", "-."):
                return b"error:2\r\n"
            words.setdefault(letter, []).append(float(num))
        motion = None
        dwell = machine = False
        offset = None  # "G92", "G92.1", "G10"
        for g in words.get("G", []):
            if g in (90.0, 91.0):
                self.absolute = g == 90.0
            elif g in (21.0, 17.0, 94.0, 54.0):
                pass
            elif g in (0.0, 1.0):
                motion = int(g)
            elif g == 4.0:
                dwell = True
            elif g == 53.0:
                machine = True
            elif g in (92.0, 92.1, 10.0):
                offset = {92.0: "G92", 92.1: "G92.1", 10.0: "G10"}[g]
            else:
                return b"error:20\r\n"
        if "F" in words:
            self.feed = words["F"][-1]
        axes = [words[a][-1] if a in words else None for a in "XYZ"]
        start = tuple(self._planner[-1].target) if self._planner else tuple(self.mpos)
        if offset == "G92.1":
            self.g92, self._wco_counter = [0.0, 0.0, 0.0], 0
            return b"ok\r\n"
        if offset == "G92":  # the current position gets the given work coordinates
            for i, v in enumerate(axes):
                if v is not None:
                    self.g92[i] = start[i] - self.g54[i] - v
            self._wco_counter = 0
            return b"ok\r\n"
        if offset == "G10":
            if words.get("L", [None])[-1] != 2.0 or words.get("P", [1.0])[-1] not in (0.0, 1.0):
                return b"error:20\r\n"  # only G10 L2 P1 (G54) is modelled
            for i, v in enumerate(axes):
                if v is not None:
                    self.g54[i] = v
            self._wco_counter = 0
            return b"ok\r\n"
        if dwell:
            p = words.get("P", [0.0])[-1]
            # sync point: wait for the planner to drain (not while held), then dwell
            if not self._wait(lambda: not self._planner and self.state == "Idle", gen):
                return None
            t0 = self.clock.monotonic()
            if not self._wait(lambda: self.clock.monotonic() - t0 >= p, gen):
                return None
            return b"ok\r\n"
        if all(v is None for v in axes):
            return b"ok\r\n"
        if machine and motion is None and self.feed is None:
            motion = 0
        if motion is None:
            motion = 1 if self.feed else 0
        if motion == 1 and not self.feed:
            return b"error:22\r\n"
        if machine:
            target = tuple(start[i] if v is None else v for i, v in enumerate(axes))
        elif self.absolute:
            wco = self.wco
            target = tuple(start[i] if v is None else v + wco[i] for i, v in enumerate(axes))
        else:
            target = tuple(start[i] + (v or 0.0) for i, v in enumerate(axes))
        if self.settings[20] and any(t > 0.0 or t < -self.settings[130 + i] for i, t in enumerate(target)):
            self._alarm(2, critical=True)
            return None
        moving = [i for i in range(3) if target[i] != start[i]]
        length = math.dist(start, target)
        cap = min(self.settings[110 + i] * length / abs(target[i] - start[i]) for i in moving) if moving else 0.0
        feed = cap if motion == 0 else min(self.feed, cap)  # planner.c: each axis stays under its max rate
        if not self._wait(lambda: len(self._planner) < PLANNER_BLOCKS, gen):
            return None
        self._planner.append(_Move(start, target, feed))
        if not self.state.startswith("Hold"):
            self.state = "Run"
        return b"ok\r\n"
