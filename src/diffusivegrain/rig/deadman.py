"""Dead-man guard: halts the legs and feed-holds the gantry if the capture process dies (even kill -9).

A tiny child process holds duplicates of the serial ports' file descriptors and blocks on a pipe
from the parent. A clean shutdown writes ``x`` (disarm). If the parent dies without it, the pipe
reaches EOF and the guard writes the stop bytes to each port (LSS ``#254H``/``#<id>H`` then ``L``;
GRBL ``!``). Ports without a file descriptor (in-process emulators) are not guarded.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys

_GUARD = r"""
import os, sys, json, time
r = int(sys.argv[1]); plan = json.loads(sys.argv[2])
try:
    data = os.read(r, 1)
except OSError:
    data = b""
if data == b"x":
    sys.exit(0)
for stage in ("first", "then"):
    for fd, payload in plan:
        part = payload[stage].encode("latin-1")
        if part:
            try:
                os.write(fd, part)
            except OSError:
                pass
    time.sleep(0.05)
"""


class DeadmanGuard:
    def __init__(self, plan: list[tuple[int, bytes, bytes]]):
        """``plan``: (fd, first bytes, then bytes) per port; ``then`` goes 50 ms after every ``first``."""
        self.plan = [(fd, a, b) for fd, a, b in plan if isinstance(fd, int)]
        self._w: int | None = None
        self._proc: subprocess.Popen | None = None

    @property
    def armed(self) -> bool:
        return self._proc is not None

    def arm(self) -> None:
        if not self.plan or self._proc is not None:
            return
        r, w = os.pipe()
        spec = json.dumps([(fd, {"first": a.decode("latin-1"), "then": b.decode("latin-1")}) for fd, a, b in self.plan])
        try:
            self._proc = subprocess.Popen([sys.executable, "-S", "-c", _GUARD, str(r), spec],
                                          pass_fds=[r, *(fd for fd, _, _ in self.plan)], close_fds=True,
                                          stdin=subprocess.DEVNULL)
        finally:
            os.close(r)
        os.set_inheritable(w, False)
        self._w = w

    def disarm(self) -> None:
        if self._proc is None:
            return
        try:
            os.write(self._w, b"x")
        except OSError:
            pass
        os.close(self._w)
        try:
            self._proc.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            self._proc.kill()
        self._proc, self._w = None, None
