"""Put an emulator behind a pseudo-terminal (real ``serial.Serial`` on the slave) or in-process."""
from __future__ import annotations

import os
import pty
import select
import threading
import tty
from typing import Protocol

from ..transport import InProcessTransport


class ByteDevice(Protocol):
    emit: object

    def receive(self, data: bytes) -> None: ...


def in_process(device: ByteDevice, timeout: float | None = 0.1, port: str = "inproc://") -> InProcessTransport:
    """A pyserial-like transport wired straight to ``device``."""
    t = InProcessTransport(device.receive, timeout=timeout, port=port)
    device.emit = t.feed
    return t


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
                        self.device.receive(data)
            except OSError:
                if self._stop.is_set():
                    return
                self._stop.wait(0.01)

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
