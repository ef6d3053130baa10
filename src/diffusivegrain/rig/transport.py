"""Serial transports and the clock shared by the drivers and the emulators.

Drivers talk to anything with the pyserial methods they use (:class:`SerialLike`): a real
``serial.Serial`` (a device path, a pty, or a pyserial URL) or :class:`InProcessTransport`, which
feeds bytes straight into an emulator. The :class:`Clock` lets tests run motion faster than real
time while drivers and emulators agree on how long a rotation took.
"""
from __future__ import annotations

import termios
import threading
import time
from typing import Callable, Protocol

from .errors import DevicePortError

# what a failing or vanished port raises: pyserial's SerialException is an OSError; its flush on a
# hung-up tty raises termios.error
PORT_ERRORS = (OSError, termios.error)


class SerialLike(Protocol):
    timeout: float | None

    def write(self, data: bytes) -> int | None: ...
    def read(self, size: int = 1) -> bytes: ...
    def read_until(self, expected: bytes = b"\n", size: int | None = None) -> bytes: ...
    def readline(self, size: int = -1) -> bytes: ...
    def reset_input_buffer(self) -> None: ...
    def close(self) -> None: ...


class Clock:
    """Real time. ``monotonic`` in seconds; ``sleep`` blocks."""

    def monotonic(self) -> float:
        return time.monotonic()

    def sleep(self, s: float) -> None:
        if s > 0:
            time.sleep(s)

    def to_wall(self, s: float) -> float:
        """Wall seconds that ``s`` clock seconds take (waits on queues and ports are in wall time)."""
        return s


class ScaledClock(Clock):
    """Time runs ``factor`` times faster than wall time (tests: a 2 s rotation takes 2/factor s)."""

    def __init__(self, factor: float):
        if factor <= 0:
            raise ValueError("factor must be > 0")
        self.factor = factor
        self._t0 = time.monotonic()

    def monotonic(self) -> float:
        return (time.monotonic() - self._t0) * self.factor

    def sleep(self, s: float) -> None:
        if s > 0:
            time.sleep(s / self.factor)

    def to_wall(self, s: float) -> float:
        return s / self.factor


def open_serial(port: str, baud: int, timeout: float, device: str):
    """Open a device path or pyserial URL; a failure names the device and the port."""
    import serial

    try:
        return serial.serial_for_url(port, baudrate=baud, timeout=timeout, write_timeout=max(timeout, 1.0))
    except (serial.SerialException, OSError, ValueError) as e:
        raise DevicePortError(device, port, f"cannot open port ({e})") from None


class InProcessTransport:
    """A pyserial-like endpoint whose other side is an emulator in the same process.

    ``write`` hands bytes to ``sink``; the emulator pushes its output with :meth:`feed` (from any
    thread). Reads block up to ``timeout`` like pyserial. ``on_open`` runs whenever the port is
    opened (a board that resets on DTR); with it the transport starts closed, as pyserial's
    ``do_not_open``. ``baudrate`` is what the driver set; :meth:`vanish` makes the port fail as an
    unplugged USB adapter does.
    """

    def __init__(self, sink: Callable[[bytes], None], timeout: float | None = 0.1, port: str = "inproc://",
                 on_open: Callable[[], None] | None = None, baudrate: int = 115200):
        self._sink = sink
        self.timeout = timeout
        self.port = port
        self.baudrate = baudrate
        self._on_open = on_open
        self._buf = bytearray()
        self._cv = threading.Condition()
        self.is_open = on_open is None
        self.vanished = False
        self.fd = None  # no OS file descriptor (the dead-man guard needs one)

    # emulator side
    def feed(self, data: bytes) -> None:
        with self._cv:
            self._buf += data
            self._cv.notify_all()

    # pyserial side
    @property
    def in_waiting(self) -> int:
        with self._cv:
            return len(self._buf)

    def vanish(self) -> None:
        """The device node disappears: reads and writes raise as pyserial's do."""
        with self._cv:
            self.vanished = True
            self._cv.notify_all()

    def _check(self, op: str = "read") -> None:
        if self.vanished:
            import serial

            raise serial.SerialException("write failed: [Errno 5] Input/output error" if op == "write" else
                                         "device reports readiness to read but returned no data "
                                         "(device disconnected or multiple access on port?)")

    def write(self, data: bytes) -> int:
        self._check("write")
        if not self.is_open:
            raise OSError(f"{self.port}: port is closed")
        self._sink(bytes(data))
        return len(data)

    def flush(self) -> None:
        pass

    def _take_until(self, pred: Callable[[bytearray], int]) -> bytes:
        deadline = None if self.timeout is None else time.monotonic() + self.timeout
        with self._cv:
            while True:
                self._check()
                n = pred(self._buf)
                if n > 0:
                    out = bytes(self._buf[:n])
                    del self._buf[:n]
                    return out
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0 or not self.is_open:
                    out = bytes(self._buf)
                    self._buf.clear()
                    return out
                self._cv.wait(left)

    def read(self, size: int = 1) -> bytes:
        return self._take_until(lambda b: size if len(b) >= size else 0)

    def read_until(self, expected: bytes = b"\n", size: int | None = None) -> bytes:
        def pred(b: bytearray) -> int:
            i = b.find(expected)
            if i >= 0:
                return i + len(expected)
            return size if size is not None and len(b) >= size else 0
        return self._take_until(pred)

    def readline(self, size: int = -1) -> bytes:
        return self.read_until(b"\n", None if size < 0 else size)

    def reset_input_buffer(self) -> None:
        with self._cv:
            self._buf.clear()

    def close(self) -> None:
        with self._cv:
            self.is_open = False
            self._cv.notify_all()

    def open(self) -> None:
        with self._cv:
            self.is_open = True
            self._buf.clear()
        if self._on_open is not None:
            self._on_open()


def reopen(t):
    """A given transport closed by an earlier session is opened again (pyserial and in-process alike)."""
    if not getattr(t, "is_open", True):
        t.open()
    return t
