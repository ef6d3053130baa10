"""States from depth images: rectified tank height maps, obstacle centres and the robot pose."""
from .grid import TankGrid
from .poses import VISION_PX, SceneState, VisionConfig, detect, poses_from_height, sand_level
from .rectify import fill_invalid_farthest, height_map

__all__ = ["TankGrid", "SceneState", "VisionConfig", "detect", "poses_from_height", "VISION_PX", "sand_level", "fill_invalid_farthest", "height_map"]
