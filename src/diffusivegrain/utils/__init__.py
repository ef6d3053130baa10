"""Shared helpers: atomic writes, repository paths, stage inputs."""
from .inputs import MissingInputError, require_inputs

__all__ = ["MissingInputError", "require_inputs"]
