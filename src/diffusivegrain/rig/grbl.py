"""GRBL 1.1 client for the XY gantry (grbl/doc/markdown/interface.md).

One reader thread sorts every line from the controller: ``ok`` / ``error:N`` acknowledge the line in
flight, ``<...>`` are status reports, ``ALARM:N`` fails every wait at once, ``[...]`` and the banner
are messages. Lines go one at a time (send, then wait for the ack). Moves are absolute, in mm, and
refused before sending if they leave the configured soft limits. ``abort()`` feed-holds then
soft-resets; GRBL then needs homing (``ALARM:3``).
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
    x_limits_mm: tuple[float, float] = (0.0, 600.0)  # soft limits, machine coordinates
    y_limits_mm: tuple[float, float] = (0.0, 600.0)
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


def parse_status(line: str) -> GrblStatus:
    """``<Idle|MPos:0.000,0.000,0.000|FS:0,0|WCO:...>`` -> GrblStatus (MPos; WPos + WCO also handled)."""
    parts = line.strip()[1:-1].split("|")
    fields = dict(p.split(":", 1) for p in parts[1:] if ":" in p)
    if "MPos" in fields:
        pos = tuple(float(v) for v in fields["MPos"].split(","))
    elif "WPos" in fields:
        wpos = [float(v) for v in fields["WPos"].split(",")]
        wco = [float(v) for v in fields.get("WCO", ",".join("0" * len(wpos))).split(",")]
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
        self.ser = reopen(self._given) if self._given is not None else open_serial(
            self.config.port, self.config.baud, 0.05, self.device)
        self.ser.timeout = 0.05
        self._stop.clear()
        self._reader = threading.Thread(target=self._read_loop, daemon=True, name=f"grbl-reader-{self.port}")
        self._reader.start()
        try:
            seq = self._banner_seq
            if not self._wait_banner(seq, self.config.boot_wait_s):
                self._write_rt(b"\x18")
                if not self._wait_banner(seq, self.config.banner_timeout_s):
                    raise self._err(DeviceTimeoutError, "no 'Grbl' banner after soft reset; is it a GRBL controller?")
            self.alarm = None
            info = self.send("$I")
            self.version = next((m for m in info if m.startswith("[VER:")), "")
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
            elif line.startswith("error:"):
                try:
                    self._acks.put(("error", int(line[6:])))
                except ValueError:
                    self._acks.put(("garbage", line))
            elif line.startswith("<") and line.endswith(">"):
                try:
                    self._status = parse_status(line)
                    self._status_seq += 1
                except ValueError:
                    self.unparsed.append(line)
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
            else:
                self.unparsed.append(line)
                self._acks.put(("garbage", line))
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
        if kind == "io":
            raise self._err(DeviceError, f"port lost ({val})")
        self._desync = f"garbage {val!r}"
        raise self._err(DeviceProtocolError, f"garbled reply {val!r} to {line!r}")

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
        self.send("$H", timeout=self.config.home_timeout_s, allow_in_alarm=True)
        self.alarm = None

    def unlock(self) -> None:
        self.send("$X", allow_in_alarm=True)
        self.alarm = None

    def check_limits(self, x: float, y: float) -> None:
        (x0, x1), (y0, y1) = self.config.x_limits_mm, self.config.y_limits_mm
        if not (x0 <= x <= x1 and y0 <= y <= y1):
            raise self._err(GantryLimitError, f"target ({x:.1f}, {y:.1f}) mm is outside the soft limits "
                                              f"x {self.config.x_limits_mm}, y {self.config.y_limits_mm}")

    def move_to(self, x: float, y: float, feed_mm_min: float | None = None) -> GrblStatus:
        """Absolute move in machine mm; returns the status once motion has ended at the target."""
        self.check_limits(x, y)
        feed = feed_mm_min or self.config.feed_mm_min
        if self.alarm is not None:
            raise GantryAlarmError(self.device, self.port, self.alarm, f"ALARM:{self.alarm} pending; home or unlock first")
        here = self.status()
        if here.state == "Alarm" or self.alarm is not None:
            raise GantryAlarmError(self.device, self.port, self.alarm or 0, "in Alarm state; home or unlock first")
        dist = math.dist(here.xy, (x, y))
        self.send(f"G90 G21 G1 X{x:.3f} Y{y:.3f} F{feed:.0f}")
        st = self.wait_idle(timeout=dist / feed * 60.0 * 1.5 + self.config.command_timeout_s)
        if math.dist(st.xy, (x, y)) > self.config.position_tolerance_mm:
            raise self._err(DeviceError, f"stopped at {st.xy}, target ({x:.3f}, {y:.3f})")
        return st

    def wait_idle(self, timeout: float) -> GrblStatus:
        """Sync point: ``G4 P0.01`` is acknowledged once the planner is empty."""
        self.send("G4 P0.01", timeout=timeout)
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
        """Feed hold, wait (briefly) for the hold to complete, soft reset. Never raises."""
        problems = []
        try:
            self.feed_hold()
        except Exception as e:  # noqa: BLE001
            return [f"feed hold: {e}"]
        try:
            t_end = self.clock.monotonic() + (0.0 if self.alarm is not None else 1.0)  # alarmed: already stopped
            while self.clock.monotonic() < t_end:
                st = self.status(timeout=0.3)
                if st.state in ("Hold:0",) or st.state == "Run":
                    self.clock.sleep(0.05)
                    continue
                break
        except Exception as e:  # noqa: BLE001
            problems.append(f"status after hold: {e}")
        try:
            if not self.soft_reset():
                problems.append("no banner after soft reset")
        except Exception as e:  # noqa: BLE001
            problems.append(f"soft reset: {e}")
        return problems
