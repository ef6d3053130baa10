"""The project's typed errors share one base, so every entry point answers them the same way.

A subclass sets ``hint``: what the user should do, appended to its one-line message by
``diffusivegrain.utils.stage.run_stage`` unless the message already says it.
"""
from __future__ import annotations


class ProjectError(Exception):
    """Mixin base of every error a user can fix (params, raw data, HDF5, model file, input spec, device)."""

    hint: str = ""

    def one_line(self) -> str:
        msg = " ".join(str(self).split())
        return f"{msg} ({self.hint})" if self.hint and self.hint not in msg else msg
