"""Rig interface shared by the simulated and the physical rig.

A capture session drives a rig through ``connect -> reset -> observe -> execute ... -> disconnect``.
Downstream stages only ever see what a rig writes through :mod:`diffusivegrain.raw`, so the
simulated and real rigs are indistinguishable after capture.
"""
from __future__ import annotations

import abc
import datetime as _dt
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .calibration import CameraCalibration
from ..utils.errors import ProjectError


class RigError(ProjectError, RuntimeError):
    """Base class for rig faults. The message names the device."""

    hint = "check the device's cable and power and rig.real in params_stages.yaml (python -m diffusivegrain.rig.check)"


class DeviceNotConnectedError(RigError):
    pass


class DeviceAlreadyConnectedError(RigError):
    pass


@dataclass(frozen=True)
class DepthFrame:
    """One depth capture: ``depth`` is (H, W) uint16 in units of ``calibration.depth_scale`` metres."""

    depth: np.ndarray
    timestamp: float  # seconds, rig clock
    frame_number: int

    def __post_init__(self) -> None:
        if self.depth.dtype != np.uint16 or self.depth.ndim != 2:
            raise ValueError(f"depth frame must be 2-D uint16, got {self.depth.dtype} {self.depth.shape}")


@dataclass(frozen=True)
class ObstacleSpec:
    """Where an obstacle is placed at reset, in the tank frame (mm)."""

    x_mm: float
    y_mm: float
    kind: str = "hemisphere"  # "hemisphere" (3D printed, in-distribution) | "rock" (out-of-distribution)
    radius_mm: float = 25.0
    shape_seed: int = 0  # irregular rock outline; ignored for hemispheres


@dataclass(frozen=True)
class TrialSetup:
    """Everything the rig needs to start a trial. Produced by a capture protocol."""

    kind: str  # "manipulator" | "robot"
    slope_deg: float
    obstacles: tuple[ObstacleSpec, ...] = ()
    orientation_deg: float = 0.0  # manipulator lock angle, or robot start heading relative to up-slope
    # robot start; a manipulator trial starts with the gantry parked (None) or over this point
    start_xy_mm: tuple[float, float] | None = (300.0, 150.0)
    terrain_seed: int = 0  # simulator: random perturbation of the groomed surface
    notes: str = ""


@dataclass(frozen=True)
class ActionCommand:
    """One excavation action.

    ``action`` is a robot action (LFE, RFE, LP, RP, FP, AF) or a manipulator leg group (both, left, right).
    For the manipulator, ``gantry_xy_mm`` is where the gantry centres the leg pair before rotating.
    """

    action: str
    gantry_xy_mm: tuple[float, float] | None = None
    orientation_deg: float | None = None
    park_after: bool = False  # manipulator: move the gantry out of the camera's view afterwards


@dataclass
class ActionResult:
    """What happened during an action: frames captured while it ran (may be empty) and events."""

    frames: list[DepthFrame] = field(default_factory=list)
    events: list[str] = field(default_factory=list)  # e.g. "flip", "stall", "leg_obstacle_contact"
    commanded: dict[str, Any] = field(default_factory=dict)  # what the rig actually executed


def utc_stamp(seconds: float) -> str:
    """Seconds since the Unix epoch as an ISO 8601 UTC stamp (ms), as trials record them."""
    return _dt.datetime.fromtimestamp(seconds, _dt.timezone.utc).isoformat(timespec="milliseconds")


class Rig(abc.ABC):
    """A tank, a depth camera and an actuator (gantry manipulator or quadruped)."""

    name: str = "rig"
    rig_type: str = "real"  # "sim" | "real", recorded in every trial

    def signature(self) -> str:
        """What, besides the protocol spec, determines a trial's content (part of its id)."""
        return self.rig_type

    def utc_now(self) -> str:
        """The time stamped into a trial's record (ISO 8601, UTC): the wall clock on a real rig."""
        return utc_stamp(time.time())

    @property
    @abc.abstractmethod
    def is_connected(self) -> bool: ...

    @abc.abstractmethod
    def connect(self) -> None: ...

    @abc.abstractmethod
    def disconnect(self) -> None: ...

    @abc.abstractmethod
    def calibration(self) -> CameraCalibration: ...

    @abc.abstractmethod
    def reset(self, setup: TrialSetup) -> None:
        """Prepare a trial: groom the sand, place obstacles, place the robot or lock the manipulator."""

    @abc.abstractmethod
    def execute(self, command: ActionCommand) -> ActionResult:
        """Run one action to completion. The settled after-frame is taken with :meth:`observe`."""

    @abc.abstractmethod
    def observe(self) -> DepthFrame:
        """Capture one depth frame of the current state."""

    def versions(self) -> dict[str, str]:
        """Rig firmware and driver versions recorded with every trial."""
        return {}

    def ground_truth(self) -> dict[str, Any] | None:
        """Simulator only: poses and events for checking. Never used to make labels."""
        return None

    def safe_stop(self) -> None:
        """Halt every actuator. Called on any fault or interrupt; must not raise."""

    def __enter__(self) -> "Rig":
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        try:
            if exc[0] is not None:
                self.safe_stop()
        finally:
            self.disconnect()
