"""Capture protocols and the capture loop shared by the simulated and the real rig."""
from .protocols import PROTOCOLS, TrialSpec, build_plan
from .runner import CaptureSummary, capture_trial, run_capture

__all__ = ["PROTOCOLS", "TrialSpec", "build_plan", "CaptureSummary", "capture_trial", "run_capture"]
