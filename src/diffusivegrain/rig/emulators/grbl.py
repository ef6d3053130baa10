"""GRBL 1.1 emulator for a two-axis gantry.

Serial interface as in grbl/doc/markdown/interface.md: ``\\n``-terminated lines, each answered by
exactly one ``ok`` or ``error:N``; realtime bytes ``?`` ``!`` ``~`` ``0x18`` ``0x85`` acted on at
once; push messages ``<...>`` status reports, ``Grbl 1.1h ['$' for help]`` banner after reset,
``ALARM:N`` and ``[MSG:...]``. Motion runs on the shared clock: ``G0``/``G1`` queue in a 15-block
planner and are acknowledged at once, ``G4`` acknowledges only when the planner is empty, ``$H``
only when homing ends. Boots in Alarm when homing is enabled (``$22=1``). Hard/soft-limit alarms are
critical: nothing but a soft reset is processed until then.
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
                 max_rate_mm_min: float = 6000.0, homing_s: float = 1.0, tick_s: float = 0.002):
        self.clock = clock or Clock()
        self.settings = {10: 1, 20: int(soft_limits), 21: 0, 22: int(homing_enabled), 110: max_rate_mm_min,
                         111: max_rate_mm_min, 130: travel_mm[0], 131: travel_mm[1], 132: travel_mm[2]}
        self.homing_s = homing_s
        self.emit: Callable[[bytes], None] = lambda b: None
        self.rx_lines: list[str] = []  # every line received, in order
        self.rx_realtime: list[bytes] = []  # every realtime byte received
        self.mpos = [0.0, 0.0, 0.0]
        self.state = "Alarm" if homing_enabled else "Idle"
        self.critical = False
        self.homed = False
        self.absolute = True
        self.feed: float | None = None
        self.hold = False
        self.alarm_on_move: tuple[int, float] | None = None  # fault injection: (code, fraction of next move)
        self.silent = False  # fault injection: stop answering lines
        self.garbage: bytes | None = None  # fault injection: send this instead of the next ack
        self._planner: deque[_Move] = deque()
        self._lines: deque[str] = deque()
        self._rx = bytearray()
        self._generation = 0  # bumped by soft reset: abandons the line being executed
        self._n_reports = 0
        self._cv = threading.Condition()
        self._stop = False
        self._t = self.clock.monotonic()
        self._threads = [threading.Thread(target=self._motion, daemon=True, name="grbl-motion"),
                         threading.Thread(target=self._executor, daemon=True, name="grbl-exec")]
        for t in self._threads:
            t.start()

    def boot(self) -> None:
        """Power-on: banner (and the unlock hint when homing is enabled)."""
        self.emit(BANNER + (UNLOCK_MSG if self.state == "Alarm" else b""))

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
            elif c == b"\n":
                line = self._rx.decode(errors="replace").replace("\r", "").strip()
                self._rx.clear()
                with self._cv:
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
                    self.state, self.hold = "Hold:1", True  # decelerates within one tick here
            elif c == b"~":
                if self.state.startswith("Hold"):
                    self.hold = False
                    self.state = "Run" if self._planner else "Idle"
            elif c == b"\x18":
                self._soft_reset()
            elif c == b"\x85":
                if self.state == "Jog":
                    self._planner.clear()
                    self.state = "Idle"
            self._cv.notify_all()

    def _soft_reset(self) -> None:
        moving = self.state in ("Run", "Home", "Jog") or self.state.startswith("Hold")
        if moving:
            self.emit(b"ALARM:3\r\n")
        self._planner.clear()
        self._lines.clear()
        self._rx.clear()
        self._generation += 1
        self.hold = False
        self.critical = False
        self.feed = None
        self.absolute = True
        if moving or self.state == "Alarm" or (self.settings[22] and not self.homed):
            self.state = "Alarm"
            self.homed = self.homed and not moving
        else:
            self.state = "Idle"
        self.emit(BANNER + (UNLOCK_MSG if self.state == "Alarm" else b""))

    def _report(self) -> None:
        self._n_reports += 1
        x, y, z = self.mpos
        feed = self._planner[0].feed if self._planner and self.state == "Run" else 0
        fields = [self.state, f"MPos:{x:.3f},{y:.3f},{z:.3f}", f"FS:{feed:.0f},0"]
        if self._n_reports % 10 == 1:
            fields.append("WCO:0.000,0.000,0.000")
        if self.critical:
            fields.append("Pn:X")
        self.emit(("<" + "|".join(fields) + ">\r\n").encode())

    def _alarm(self, code: int, critical: bool) -> None:
        self._planner.clear()
        self._lines.clear()
        self._generation += 1
        self.state, self.hold, self.homed = "Alarm", False, False
        self.critical = critical
        self.emit(f"ALARM:{code}\r\n".encode())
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
                if self.state == "Run" and self._planner:
                    self._step(dt)
                self._cv.wait(0.002)

    def _step(self, dt: float) -> None:
        m = self._planner[0]
        m.done_mm = min(m.length, m.done_mm + m.feed / 60.0 * dt)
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
                self.state = "Idle"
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
            self.mpos, self.state, self.homed = [0.0, 0.0, 0.0], "Idle", True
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
        if s == "$G":
            return f"[GC:G0 G54 G17 G21 {'G90' if self.absolute else 'G91'} G94 M5 M9 T0 F{self.feed or 0:.0f} S0]\r\nok\r\n".encode()
        m = re.fullmatch(r"\$(\d+)=(-?\d+\.?\d*)", s)
        if m:
            if self.state not in ("Idle", "Alarm"):
                return b"error:8\r\n"
            k, v = int(m.group(1)), float(m.group(2))
            self.settings[k] = v if k >= 100 else int(v)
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
        dwell = False
        for g in words.get("G", []):
            if g in (90.0, 91.0):
                self.absolute = g == 90.0
            elif g in (21.0, 17.0, 94.0, 54.0):
                pass
            elif g in (0.0, 1.0):
                motion = int(g)
            elif g == 4.0:
                dwell = True
            else:
                return b"error:20\r\n"
        if "F" in words:
            self.feed = words["F"][-1]
        if dwell:
            p = words.get("P", [0.0])[-1]
            # sync point: wait for the planner to drain (not while held), then dwell
            if not self._wait(lambda: not self._planner and self.state == "Idle", gen):
                return None
            t0 = self.clock.monotonic()
            if not self._wait(lambda: self.clock.monotonic() - t0 >= p, gen):
                return None
            return b"ok\r\n"
        axes = [words[a][-1] if a in words else None for a in "XYZ"]
        if all(v is None for v in axes):
            return b"ok\r\n"
        if motion is None:
            motion = 1 if self.feed else 0
        if motion == 1 and not self.feed:
            return b"error:22\r\n"
        start = tuple(self._planner[-1].target) if self._planner else tuple(self.mpos)
        if self.absolute:
            target = tuple(start[i] if v is None else v for i, v in enumerate(axes))
        else:
            target = tuple(start[i] + (v or 0.0) for i, v in enumerate(axes))
        if self.settings[20] and any(t < 0 or t > self.settings[130 + i] for i, t in enumerate(target)):
            self._alarm(2, critical=True)
            return None
        feed = self.settings[110] if motion == 0 else min(self.feed, self.settings[110])
        if not self._wait(lambda: len(self._planner) < PLANNER_BLOCKS, gen):
            return None
        self._planner.append(_Move(start, target, feed))
        if not self.state.startswith("Hold"):
            self.state = "Run"
        return b"ok\r\n"
