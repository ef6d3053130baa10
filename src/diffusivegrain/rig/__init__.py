"""Rig interface, actions and calibration; real device drivers live in submodules."""
from ..geometry import ACTION_IDS, LEGS, MANIPULATOR_LEG_GROUPS, ROBOT_ACTIONS, legs_for
from .base import (
    ActionCommand,
    ActionResult,
    DepthFrame,
    DeviceAlreadyConnectedError,
    DeviceNotConnectedError,
    ObstacleSpec,
    Rig,
    RigError,
    TrialSetup,
)
from .calibration import CameraCalibration, top_down_calibration

__all__ = [
    "ACTION_IDS", "LEGS", "MANIPULATOR_LEG_GROUPS", "ROBOT_ACTIONS", "legs_for",
    "ActionCommand", "ActionResult", "DepthFrame", "DeviceAlreadyConnectedError",
    "DeviceNotConnectedError", "ObstacleSpec", "Rig", "RigError", "TrialSetup",
    "CameraCalibration", "top_down_calibration",
]
