"""Runs pipeline scripts one after another in this process, each exactly as ``python SCRIPT ARGS``
would (``__main__``, its own argv and working folder), and reports each one's exit status and
stderr as JSON. The imports are paid once, so every stage can be tried in a few seconds.

    python tests/entry_driver.py JOBS.json   # [{"script", "args", "cwd"}, ...] -> [{"rc", "stderr"}, ...] on stdout
"""
from __future__ import annotations

import contextlib
import io
import json
import os
import runpy
import sys
import traceback


def run(script: str, args: list[str], cwd: str) -> dict:
    err = io.StringIO()
    old_argv, old_cwd = sys.argv, os.getcwd()
    sys.argv = [script, *args]
    os.chdir(cwd)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                runpy.run_path(script, run_name="__main__")
                rc = 0
            except SystemExit as e:  # what the interpreter does with sys.exit(code)
                if e.code is None or isinstance(e.code, int):
                    rc = e.code or 0
                else:
                    print(e.code, file=sys.stderr)
                    rc = 1
            except BaseException:  # an uncaught error: the interpreter prints its traceback
                traceback.print_exc()
                rc = 1
    finally:
        sys.argv = old_argv
        os.chdir(old_cwd)
    return {"rc": rc, "stderr": err.getvalue()}


if __name__ == "__main__":
    with open(sys.argv[1]) as f:
        jobs = json.load(f)
    print(json.dumps([run(j["script"], j["args"], j["cwd"]) for j in jobs]))
