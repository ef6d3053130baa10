"""Process lifetime: pool workers that die with their parent, and temp files that do not outlive
a SIGTERM or SIGINT."""
from __future__ import annotations

import os
import signal
import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator


_TEMP_FILES: set[Path] = set()  # temp files this process is writing (registered by their writers)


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
    _TEMP_FILES.clear()  # the parent's, inherited by fork: never the worker's to remove
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def register_temp(path: Path) -> None:
    _TEMP_FILES.add(Path(path))


def unregister_temp(path: Path) -> None:
    _TEMP_FILES.discard(Path(path))


@contextmanager
def temp_files_removed_on_signal() -> Iterator[None]:
    """Within the block, SIGTERM or SIGINT removes every registered temp file, then ends the
    process by that signal. (Raising from the handler instead could be swallowed by a
    destructor that happens to run at that moment.)"""
    def handler(signum, frame):
        for p in list(_TEMP_FILES):
            p.unlink(missing_ok=True)
            print(f"removed {p} ({signal.Signals(signum).name})", file=sys.stderr)
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)

    old = {s: signal.signal(s, handler) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
