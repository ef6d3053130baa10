"""Process lifetime: pool workers that die with their parent, and SIGTERM handled like Ctrl-C so
that ``finally`` blocks (temp-file removal) run."""
from __future__ import annotations

import os
import signal
from contextlib import contextmanager
from typing import Iterator


def exit_with_parent() -> None:
    """Call in a worker process: it exits as soon as its parent dies (even by SIGKILL)."""
    import multiprocessing
    import multiprocessing.connection
    import threading

    parent = multiprocessing.parent_process()
    if parent is None:
        return

    def watch() -> None:
        multiprocessing.connection.wait([parent.sentinel])
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="exit-with-parent").start()


def pool_worker_start() -> None:
    """Initializer of a pool worker: dies with its parent, leaves SIGINT/SIGTERM to the parent
    (which terminates the pool)."""
    exit_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


class Terminated(KeyboardInterrupt):
    """Raised in the main thread on SIGTERM."""


@contextmanager
def sigterm_raises() -> Iterator[None]:
    """Within the block, SIGTERM raises ``Terminated`` (a KeyboardInterrupt), so cleanup runs."""
    def handler(signum, frame):
        raise Terminated(f"signal {signum}")

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)
