"""Simulated rig: tilted sand tank, gantry manipulator, quadruped, obstacles, top-down depth camera."""
from .config import SimConfig
from .rig import SimRig
from .world import Pose, SimWorld

__all__ = ["SimConfig", "SimRig", "Pose", "SimWorld"]
