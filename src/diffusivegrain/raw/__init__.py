"""The raw trial format shared by the simulated and the physical rig (see schemas/raw_trial.md)."""
from .format import RAW_SCHEMA_VERSION, RawFormatError
from .reader import RawTrial, iter_trials, load_manifest
from .writer import TrialWriter

__all__ = ["RAW_SCHEMA_VERSION", "RawFormatError", "RawTrial", "TrialWriter", "iter_trials", "load_manifest"]
