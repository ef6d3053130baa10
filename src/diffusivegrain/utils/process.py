"""Worker processes that do not outlive their parent."""
from __future__ import annotations

import multiprocessing
import multiprocessing.connection
import os
import threading


def exit_with_parent() -> None:
    """In a multiprocessing worker (a pool ``initializer``): exit as soon as the parent process dies,
    even by SIGKILL, instead of living on as an orphan. No-op in the main process."""
    parent = multiprocessing.parent_process()
    if parent is None:
        return

    def watch() -> None:
        multiprocessing.connection.wait([parent.sentinel])
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="exit-with-parent").start()
