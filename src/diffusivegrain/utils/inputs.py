"""Stage inputs: fail with one line naming the missing file and the stage that makes it."""
from __future__ import annotations

import os
from pathlib import Path


class MissingInputError(SystemExit):
    """A stage's input is missing or empty. Exits with its one-line message, no traceback."""

    def __init__(self, message: str):
        super().__init__(message)
        self.message = message


def require_inputs(stage: str, inputs: dict[str | os.PathLike, str]) -> None:
    """Raise ``MissingInputError`` unless every path exists (a file: non-empty).

    ``inputs`` maps each path to the stage that produces it, e.g. ``{"processed/default/robot.h5": "convert"}``.
    """
    for path, producer in inputs.items():
        p = Path(path)
        problem = "not found" if not p.exists() else "is empty" if p.is_file() and p.stat().st_size == 0 else ""
        if problem:
            raise MissingInputError(f"{stage}: error: {p} {problem} (run `dvc repro {producer}` first)")
