"""One way to run an entry point: every stage script and ``diffusivegrain`` command takes the
same flags (``--params``, ``--debug``) and answers the project's typed errors
(:class:`~diffusivegrain.utils.errors.ProjectError`) with one line on stderr and exit status 2.
``--debug``, or ``DIFFUSIVEGRAIN_DEBUG=1`` in the environment, keeps the traceback instead."""
from __future__ import annotations

import argparse
import os
import sys
from typing import Callable, Sequence

from .errors import ProjectError

DEBUG_ENV = "DIFFUSIVEGRAIN_DEBUG"
EXIT_ERROR = 2


def stage_parser(description: str | None, prog: str | None = None, params: bool = True) -> argparse.ArgumentParser:
    """An argument parser with the flags every entry point shares."""
    ap = argparse.ArgumentParser(prog=prog, description=description,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    if params:
        ap.add_argument("--params", default="params.yaml",
                        help="the size selector; params_stages.yaml and params_sizes.yaml are read beside it")
    ap.add_argument("--debug", action="store_true", help=f"show the traceback of an error (or set {DEBUG_ENV}=1)")
    return ap


def debug_requested(argv: Sequence[str]) -> bool:
    return "--debug" in argv or os.environ.get(DEBUG_ENV, "") not in ("", "0")


def run_stage(name: str, main: Callable[[list[str]], int | None], argv: Sequence[str] | None = None) -> int:
    """``main(argv)``'s exit status; a ``ProjectError`` becomes ``<name>: error: <message> (<what to do>)``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        return int(main(argv) or 0)
    except ProjectError as e:
        if debug_requested(argv):
            raise
        print(f"{name}: error: {e.one_line()}", file=sys.stderr)
        return EXIT_ERROR
