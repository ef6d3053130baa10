"""GRBL 1.1 client for the XY gantry (grbl/doc/markdown/interface.md).

One reader thread sorts every line from the controller: ``ok`` / ``error:N`` acknowledge the line in
flight, ``<...>`` are status reports, ``ALARM:N`` fails every wait at once, ``[...]`` and the banner
are messages; any other line is noise, logged and skipped as GRBL's own senders do. Lines go one at
a time (send, then wait for the ack).

Coordinates are GRBL machine millimetres throughout: moves are sent with ``G53`` (so G54/G92 work
offsets never shift them) and refused before sending if they leave the configured soft limits.
Stock GRBL 1.1h homes to ``-$27`` and its machine space is ``-$130..0`` x ``-$131..0``; at
connect the client reads ``$$`` (travel, max rates, acceleration) and ``$#`` (work offsets, so a
``WPos`` report converts to machine position although ``WCO`` comes only every 10-30 reports), and
refuses limits outside the machine space. After ``$H`` the position must lie inside the limits.
Move time-outs use the rate GRBL will really run at (the commanded feed capped by ``$110``/``$111``);
on a time-out the gantry is feed-held. ``abort()`` feed-holds, waits for ``Hold:0`` (bounded), then
soft-resets: a reset at ``Hold:0`` keeps the position, one while still braking raises ``ALARM:3``.
"""
from __future__ import annotations

import math
import queue
import threading
from dataclasses import dataclass, field

from .errors import (
    DeviceError, DeviceProtocolError, DeviceTimeoutError, GantryAlarmError, GantryCommandError, GantryLimitError,
)
from .transport import Clock, SerialLike, open_serial, reopen


@dataclass(frozen=True)
class GrblConfig:
    port: str = "/dev/ttyACM0"
    baud: int = 115200
    x_limits_mm: tuple[float, float] = (-610.0, -1.0)  # soft limits, machine mm (stock: -$130..0)
    y_limits_mm: tuple[float, float] = (-610.0, -1.0)
    feed_mm_min: float = 3000.0
    home_on_connect: bool = True
    boot_wait_s: float = 2.5  # Arduino boots after the DTR reset; then we soft-reset to get a banner
    banner_timeout_s: float = 3.0
    command_timeout_s: float = 2.0
    home_timeout_s: float = 60.0
    position_tolerance_mm: float = 0.05
    poll_s: float = 0.2  # status polling (GRBL recommends at most 5 Hz)

    def __post_init__(self) -> None:
        for name in ("x_limits_mm", "y_limits_mm"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise ValueError(f"gantry {name} must be (min, max) with min < max, got {(lo, hi)}")
        if self.feed_mm_min <= 0:
            raise ValueError("gantry feed_mm_min must be > 0")


@dataclass(frozen=True)
class GrblStatus:
    state: str  # Idle, Run, Hold:0, Hold:1, Jog, Alarm, Door:N, Check, Home, Sleep
    mpos: tuple[float, ...]
    fields: dict[str, str] = field(default_factory=dict)

    @property
    def xy(self) -> tuple[float, float]:
        return self.mpos[0], self.mpos[1]


def parse_status(line: str, wco: tuple[float, ...] | None = None) -> GrblStatus:
    """``<Idle|MPos:0.000,0.000,0.000|FS:0,0|WCO:...>`` -> GrblStatus in machine coordinates.

    A ``WPos`` report is converted with its own ``WCO`` field, else with ``wco`` (the last one seen:
    GRBL sends WCO only every 10-30 reports, report.c).
    """
    parts = line.strip()[1:-1].split("|")
    fields = dict(p.split(":", 1) for p in parts[1:] if ":" in p)
    if "MPos" in fields:
        pos = tuple(float(v) for v in fields["MPos"].split(","))
    elif "WPos" in fields:
        wpos = [float(v) for v in fields["WPos"].split(",")]
        if "WCO" in fields:
            wco = tuple(float(v) for v in fields["WCO"].split(","))
        if wco is None:
            raise ValueError(f"WPos report and no work offset known yet: {line!r}")
        pos = tuple(a + b for a, b in zip(wpos, wco))
    else:
        raise ValueError(f"status report without a position: {line!r}")
    return GrblStatus(parts[0], pos, fields)


class GrblClient:
    device = "GRBL gantry"

    def __init__(self, config: GrblConfig, transport: SerialLike | None = None, clock: Clock | None = None):
        self.config = config
        self.clock = clock or Clock()
        self._given = transport
        self.ser: SerialLike | None = None
        self.version = ""
        self.messages: list[str] = []
        self.unparsed: list[str] = []
        self.alarm: int | None = None
        self.tx_lines: list[str] = []
        self._acks: queue.Queue = queue.Queue()
        self._status: GrblStatus | None = None
        self._status_seq = 0
        self._banner_seq = 0
        self._cv = threading.Condition()
        self._reader: threading.Thread | None = None
        self._stop = threading.Event()
        self._desync = ""
        self._inflight = False
        self._wlock = threading.Lock()
        self.settings: dict[int, float] = {}  # $$ at connect
        self.wco: tuple[float, ...] | None = None  # work offset (G54 + G92), from $# and WCO fields

    @property
    def port(self) -> str:
        return getattr(self._given, "port", None) or self.config.port

    def _err(self, cls, msg: str) -> DeviceError:
        return cls(self.device, self.port, msg)

    def fileno(self) -> int | None:
        fd = getattr(self.ser, "fd", None)
        return fd if isinstance(fd, int) else None

    # --- connection ---------------------------------------------------------------------
    @property
    def is_open(self) -> bool:
        return self.ser is not None

    def open(self) -> None:
        """Open, wait for the banner (soft-reset once if none), read the version, home if configured."""
        if self.ser is not None:
            return
        seq = self._banner_seq  # the banner may arrive as soon as the port opens (DTR reset)
        self.ser = reopen(self._given) if self._given is not None else open_serial(
            self.config.port, self.config.baud, 0.05, self.device)
        self.ser.timeout = 0.05
        self._stop.clear()
        self._reader = threading.Thread(target=self._read_loop, daemon=True, name=f"grbl-reader-{self.port}")
        self._reader.start()
        try:
            if not self._wait_banner(seq, self.config.boot_wait_s):
                self._write_rt(b"\x18")
                if not self._wait_banner(seq, self.config.banner_timeout_s):
                    raise self._err(DeviceTimeoutError, "no 'Grbl' banner after soft reset; is it a GRBL controller?")
            self.alarm = None
            info = self.send("$I")
            self.version = next((m for m in info if m.startswith("[VER:")), "")
            self._read_settings()
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        self._stop.set()
        if self._reader is not None:
            self._reader.join(timeout=1.0)
            self._reader = None
        if self.ser is not None:
            try:
                self.ser.close()
            finally:
                self.ser = None

    def __enter__(self) -> "GrblClient":
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _read_settings(self) -> None:
        """``$$`` and ``$#``: machine space, rates, acceleration and work offsets; check the limits."""
        for m in self.send("$$", allow_in_alarm=True):
            k, _, v = m[1:].partition("=")
            try:
                self.settings[int(k)] = float(v)
            except ValueError:
                continue
        g54 = g92 = (0.0, 0.0, 0.0)
        for m in self.send("$#", allow_in_alarm=True):
            if m.startswith("[G54:") or m.startswith("[G92:"):
                vals = tuple(float(v) for v in m[5:-1].split(","))
                g54, g92 = (vals, g92) if m.startswith("[G54:") else (g54, vals)
        with self._cv:
            self.wco = tuple(a + b for a, b in zip(g54, g92))
        for name, key in (("x_limits_mm", 130), ("y_limits_mm", 131)):
            lo, hi = getattr(self.config, name)
            travel = self.settings.get(key)
            if travel is not None and not (-travel <= lo and hi <= 0.0):
                raise self._err(GantryLimitError, (
                    f"gantry {name} {(lo, hi)} leave GRBL machine space {-travel:.3f}..0 (${key}={travel:.3f}); "
                    f"set ${key} to the axis travel or narrow the limits (docs/rig.md)"))

    def max_rate_mm_min(self, dx: float, dy: float) -> float | None:
        """The rate GRBL caps a move along (dx, dy) at: each axis stays under its $110/$111."""
        caps = [(abs(d), self.settings.get(k)) for d, k in ((dx, 110), (dy, 111)) if d]
        if not caps or any(c is None for _, c in caps):
            return None
        length = math.hypot(dx, dy)
        return min(c * length / d for d, c in caps)

    @property
    def hold_timeout_s(self) -> float:
        """Bound on the feed-hold deceleration (clock s): top rate over the slowest acceleration, plus margin."""
        caps = [self.settings[k] for k in (110, 111) if k in self.settings]
        rate = min(self.config.feed_mm_min, max(caps, default=self.config.feed_mm_min)) / 60.0
        accel = min(self.settings.get(120, 10.0), self.settings.get(121, 10.0)) or 10.0
        return 1.5 * rate / accel + 0.5

    # --- reader -------------------------------------------------------------------------
    def _read_loop(self) -> None:
        buf = b""
        while not self._stop.is_set():
            try:
                chunk = self.ser.readline()
            except Exception as e:  # noqa: BLE001 - port vanished
                self._acks.put(("io", str(e)))
                return
            if not chunk:
                continue
            buf += chunk
            if not buf.endswith(b"\n"):
                continue
            line, buf = buf.decode("ascii", errors="replace").strip(), b""
            if line:
                self._sort(line)

    def _sort(self, line: str) -> None:
        with self._cv:
            if line == "ok":
                self._acks.put(("ok", None))
            elif line.startswith("error:") and line[6:].isdigit():
                self._acks.put(("error", int(line[6:])))
            elif line.startswith("<") and line.endswith(">"):
                try:
                    st = parse_status(line, self.wco)
                except ValueError:
                    self.unparsed.append(line)
                else:
                    if "WCO" in st.fields:
                        self.wco = tuple(float(v) for v in st.fields["WCO"].split(","))
                    self._status = st
                    self._status_seq += 1
            elif line.startswith("ALARM:"):
                try:
                    self.alarm = int(line[6:])
                except ValueError:
                    self.alarm = -1
                self._acks.put(("alarm", self.alarm))
            elif line.startswith("Grbl "):
                self.banner = line
                self._banner_seq += 1
                self._acks.put(("reset", None))
            elif line.startswith("[") or line.startswith("$") or line.startswith(">"):
                self.messages.append(line)
            else:  # line noise: logged, never taken for an ack
                self.unparsed.append(line)
            self._cv.notify_all()

    def _wait_banner(self, seq: int, timeout: float) -> bool:
        with self._cv:
            return self._cv.wait_for(lambda: self._banner_seq > seq, timeout)

    # --- lines --------------------------------------------------------------------------
    def _write_rt(self, b: bytes) -> None:
        with self._wlock:
            if self.ser is None:
                raise self._err(DeviceError, "not open")
            try:
                self.ser.write(b)
            except OSError as e:
                raise self._err(DeviceError, f"write failed ({e})") from None

    def send(self, line: str, timeout: float | None = None, allow_in_alarm: bool = False) -> list[str]:
        """Send one line and wait for its ack. Returns the messages that arrived with it."""
        if len(line) > 79:
            raise ValueError(f"GRBL line too long ({len(line)} chars): {line!r}")
        if self._desync:
            raise self._err(DeviceProtocolError, f"replies out of step since {self._desync}; soft reset needed")
        if self.alarm is not None and not allow_in_alarm:
            raise GantryAlarmError(self.device, self.port, self.alarm)
        timeout = self.config.command_timeout_s if timeout is None else timeout
        while not self._acks.empty():  # stale pushes (banner, alarm already recorded)
            self._acks.get_nowait()
        n_msgs = len(self.messages)
        self.tx_lines.append(line)
        self._inflight = True
        try:
            self._write_rt(line.encode("ascii") + b"\n")
            kind, val = self._acks.get(timeout=timeout)
        except queue.Empty:
            self._desync = f"{line!r} timed out"
            raise self._err(DeviceTimeoutError, f"no ok/error for {line!r} within {timeout:.1f} s") from None
        finally:
            self._inflight = False
        if kind == "ok":
            return self.messages[n_msgs:]
        if kind == "error":
            raise GantryCommandError(self.device, self.port, line, val)
        if kind == "alarm":
            raise GantryAlarmError(self.device, self.port, val, f"ALARM:{val} during {line!r}")
        if kind == "reset":
            raise self._err(DeviceError, f"controller reset while {line!r} was pending")
        raise self._err(DeviceError, f"port lost ({val})")

    def status(self, timeout: float = 1.0) -> GrblStatus:
        """Ask with ``?`` and wait for the next report."""
        with self._cv:
            seq = self._status_seq
        self._write_rt(b"?")
        with self._cv:
            if not self._cv.wait_for(lambda: self._status_seq > seq, timeout):
                raise self._err(DeviceTimeoutError, f"no status report within {timeout:.1f} s")
            return self._status

    # --- motion -------------------------------------------------------------------------
    def home(self) -> None:
        """``$H``; then the homed position must lie inside the configured limits."""
        if self.settings.get(22) == 0:
            raise self._err(DeviceError, "homing is disabled on the controller ($22=0); set $22=1 (docs/rig.md)")
        self.send("$H", timeout=self.config.home_timeout_s, allow_in_alarm=True)
        self.alarm = None
        x, y = self.status().xy
        (x0, x1), (y0, y1) = self.config.x_limits_mm, self.config.y_limits_mm
        tol = self.config.position_tolerance_mm
        if not (x0 - tol <= x <= x1 + tol and y0 - tol <= y <= y1 + tol):
            raise self._err(GantryLimitError, (
                f"after homing MPos ({x:.3f}, {y:.3f}) mm lies outside the configured limits x {(x0, x1)}, "
                f"y {(y0, y1)}; stock GRBL homes to -$27 in machine space -$130..0: set the limits, "
                f"tank origin and park position for this machine (docs/rig.md)"))

    def unlock(self) -> None:
        self.send("$X", allow_in_alarm=True)
        self.alarm = None

    def check_limits(self, x: float, y: float) -> None:
        (x0, x1), (y0, y1) = self.config.x_limits_mm, self.config.y_limits_mm
        if not (x0 <= x <= x1 and y0 <= y <= y1):
            raise self._err(GantryLimitError, f"target ({x:.1f}, {y:.1f}) mm is outside the soft limits "
                                              f"x {self.config.x_limits_mm}, y {self.config.y_limits_mm}")

    def move_to(self, x: float, y: float, feed_mm_min: float | None = None) -> GrblStatus:
        """Move in machine mm (``G53``); returns the status once motion has ended at the target."""
        self.check_limits(x, y)
        feed = feed_mm_min or self.config.feed_mm_min
        if self.alarm is not None:
            raise GantryAlarmError(self.device, self.port, self.alarm, f"ALARM:{self.alarm} pending; home or unlock first")
        here = self.status()
        if here.state == "Alarm" or self.alarm is not None:
            raise GantryAlarmError(self.device, self.port, self.alarm or 0, "in Alarm state; home or unlock first")
        dx, dy = x - here.xy[0], y - here.xy[1]
        rate = min(feed, self.max_rate_mm_min(dx, dy) or feed)
        accel = min(self.settings.get(120, 10.0), self.settings.get(121, 10.0)) or 10.0
        expected_s = math.hypot(dx, dy) / rate * 60.0 + rate / 60.0 / accel  # cruise + ramps
        self.send(f"G21 G53 G1 X{x:.3f} Y{y:.3f} F{feed:.0f}")
        st = self.wait_idle(timeout=self.clock.to_wall(expected_s * 1.5) + self.config.command_timeout_s)
        if math.dist(st.xy, (x, y)) > self.config.position_tolerance_mm:
            raise self._err(DeviceError, f"stopped at {st.xy}, target ({x:.3f}, {y:.3f})")
        return st

    def wait_idle(self, timeout: float) -> GrblStatus:
        """Sync point: ``G4 P0.01`` is acknowledged once the planner is empty (``timeout`` in wall
        seconds, like every wait on the port). A time-out feed-holds."""
        try:
            self.send("G4 P0.01", timeout=timeout)
        except DeviceTimeoutError as e:
            self.feed_hold()
            raise self._err(DeviceTimeoutError, f"{e.detail}; motion not finished, gantry feed-held") from None
        st = self.status()
        if st.state != "Idle":
            raise self._err(DeviceError, f"state {st.state} after motion, expected Idle")
        return st

    def feed_hold(self) -> None:
        self._write_rt(b"!")

    def resume(self) -> None:
        self._write_rt(b"~")

    def soft_reset(self, timeout: float = 2.0) -> bool:
        """Ctrl-X; waits for the banner. Clears the reply state. True if the banner came."""
        seq = self._banner_seq
        self._write_rt(b"\x18")
        ok = self._wait_banner(seq, timeout)
        self._desync = ""
        while not self._inflight and not self._acks.empty():  # a waiting sender takes its own failure
            self._acks.get_nowait()
        return ok

    def abort(self) -> list[str]:
        """Feed hold, wait (bounded) until stopped (``Hold:0``, Idle or Alarm), soft reset. Never raises.

        GRBL 1.1h ``mc_reset`` kills the steppers and raises ALARM:3 (position lost) for a reset while
        in a cycle or an unfinished hold; at ``Hold:0`` the position is kept.
        """
        problems = []
        try:
            self.feed_hold()
        except Exception as e:  # noqa: BLE001
            return [f"feed hold: {e}"]
        try:
            t_end = self.clock.monotonic() + self.hold_timeout_s
            while self.alarm is None:  # in alarm the steppers are already stopped
                st = self.status(timeout=0.3)
                if st.state not in ("Run", "Jog", "Hold:1", "Home"):
                    break
                if self.clock.monotonic() >= t_end:
                    problems.append(f"still {st.state} {self.hold_timeout_s:.1f} s after the feed hold; "
                                    "reset anyway (position lost: home again)")
                    break
                self.clock.sleep(0.01)
        except Exception as e:  # noqa: BLE001
            problems.append(f"status after hold: {e}")
        try:
            if not self.soft_reset():
                problems.append("no banner after soft reset")
        except Exception as e:  # noqa: BLE001
            problems.append(f"soft reset: {e}")
        return problems
