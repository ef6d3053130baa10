"""World models: one interface (``WorldModel.step``) that image and pose methods both implement."""
from .base import SystemState, WorldModel

__all__ = ["SystemState", "WorldModel"]
