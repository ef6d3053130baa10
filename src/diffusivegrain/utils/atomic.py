"""Atomic writes: temp file or folder, fsync, then rename. Readers never see half a file."""
from __future__ import annotations

import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator

from .process import register_temp, unregister_temp


def current_umask() -> int:
    """The process umask (read by setting and restoring it; there is no read-only call)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextmanager
def atomic_path(target: str | os.PathLike, suffix: str = "") -> Iterator[Path]:
    """Yield a temp path beside ``target``; on success fsync it and rename it onto ``target``."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix + ".tmp", dir=target.parent)
    os.fchmod(fd, 0o666 & ~current_umask())  # mkstemp creates 0600; a plain open() respects the umask
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        with open(tmp_path, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp_path, target)
        fsync_dir(target.parent)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


def write_bytes_atomic(target: str | os.PathLike, data: bytes) -> None:
    with atomic_path(target) as tmp:
        tmp.write_bytes(data)


def json_text(obj, indent: int = 2) -> str:
    """The project's JSON file text: sorted keys, a final newline."""
    return json.dumps(obj, indent=indent, sort_keys=True) + "\n"


def write_json_atomic(target: str | os.PathLike, obj, indent: int = 2) -> None:
    write_bytes_atomic(target, json_text(obj, indent).encode())


@contextmanager
def staged_outputs() -> Iterator[Callable[[str | os.PathLike], Path]]:
    """Several outputs that land together or not at all. ``stage(target)`` gives a temp path beside
    ``target`` (same suffix, so writers that go by it still work) to write; when the block ends
    without error every temp file is fsynced, then all are renamed onto their targets. On an error
    or a signal they are removed, and the previous run's set stays whole."""
    staged: list[tuple[Path, Path]] = []

    def stage(target: str | os.PathLike) -> Path:
        target = Path(target)
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.stem}.", suffix=f".tmp{target.suffix}", dir=target.parent)
        os.fchmod(fd, 0o666 & ~current_umask())
        os.close(fd)
        staged.append((target, Path(tmp)))
        register_temp(Path(tmp))
        return Path(tmp)

    try:
        yield stage
        for _, tmp in staged:
            with open(tmp, "rb+") as f:
                os.fsync(f.fileno())
        for target, tmp in staged:
            os.replace(tmp, target)
        for folder in {target.parent for target, _ in staged}:
            fsync_dir(folder)
    finally:
        for _, tmp in staged:
            tmp.unlink(missing_ok=True)
            unregister_temp(tmp)
