"""Put an emulator behind a pseudo-terminal (real ``serial.Serial`` on the slave) or in-process.

A device with a ``line_baud`` attribute is told the baud rate the host set before each chunk of
bytes (pty: the slave's termios speed, which pyserial sets; in-process: the transport's
``baudrate``), so it can garble bytes sent at the wrong rate as a UART does. A device with
``port_opened`` hears when the in-process port is opened (DTR reset).
"""
from __future__ import annotations

import os
import pty
import select
import termios
import threading
import tty
from typing import Protocol

from ..transport import InProcessTransport


class ByteDevice(Protocol):
    emit: object

    def receive(self, data: bytes) -> None: ...


def in_process(device: ByteDevice, timeout: float | None = 0.1, port: str = "inproc://") -> InProcessTransport:
    """A pyserial-like transport wired straight to ``device``."""
    def sink(data: bytes) -> None:
        if hasattr(device, "line_baud"):
            device.line_baud = t.baudrate
        device.receive(data)

    t = InProcessTransport(sink, timeout=timeout, port=port, on_open=getattr(device, "port_opened", None))
    device.emit = t.feed
    return t


_SPEEDS = {getattr(termios, f"B{b}"): b for b in (1200, 2400, 4800, 9600, 19200, 38400, 57600, 115200, 230400,
                                                 460800, 500000, 921600, 1000000) if hasattr(termios, f"B{b}")}


class PtyBridge:
    """Serve ``device`` on a pty. Open ``bridge.port`` with ``serial.Serial``; ``close()`` when done."""

    def __init__(self, device: ByteDevice):
        self.device = device
        self._master, self._slave = pty.openpty()
        tty.setraw(self._slave)  # no echo: the emulator must never read its own output back
        self.port = os.ttyname(self._slave)
        self._wlock = threading.Lock()
        self._stop = threading.Event()
        self.rx_bytes = 0
        device.emit = self._write
        self._thread = threading.Thread(target=self._pump, name=f"pty-{self.port}", daemon=True)
        self._thread.start()

    def _write(self, data: bytes) -> None:
        with self._wlock:
            if self._stop.is_set():
                return
            try:
                os.write(self._master, data)
            except OSError:
                pass

    def _pump(self) -> None:
        while not self._stop.is_set():
            try:
                r, _, _ = select.select([self._master], [], [], 0.05)
                if r:
                    data = os.read(self._master, 4096)
                    if data:
                        self.rx_bytes += len(data)
                        if hasattr(self.device, "line_baud"):
                            self.device.line_baud = _SPEEDS.get(termios.tcgetattr(self._slave)[5], 0)
                        self.device.receive(data)
            except OSError:
                if self._stop.is_set():
                    return
                self._stop.wait(0.01)

    def vanish(self) -> None:
        """Unplug: the master side closes, so the host's reads and writes on the slave fail (EIO)."""
        self._stop.set()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout=1.0)
        with self._wlock:
            try:
                os.close(self._master)
            except OSError:
                pass
            self._master = -1

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        with self._wlock:
            for fd in (self._master, self._slave):
                try:
                    os.close(fd)
                except OSError:
                    pass

    def __enter__(self) -> "PtyBridge":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
