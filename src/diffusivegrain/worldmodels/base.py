"""The world-model seam: every method predicts the system's next state from the current one and an action.

Image methods (DiffusiveGRAIN, E2E-Diffusion) carry the tank height map and read poses from their
predicted image with :mod:`diffusivegrain.vision`; pose methods (GRAIN, Pose-Diffusion) carry poses
only. Planners, evaluation and deploy see nothing but this interface.

Units: tank frame, mm and rad (``diffusivegrain.geometry``). Obstacles keep their order from one
state to the next (identities are tracked), so a cost or metric can compare them index by index.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar, Sequence

import numpy as np


@dataclass
class SystemState:
    """What a method knows of the system at one time step."""

    robot: np.ndarray | None  # (3,) x, y (mm), phi (rad); None when not visible
    obstacles: np.ndarray  # (N, 2) obstacle centres, mm (N may be 0)
    height_mm: np.ndarray | None = None  # (H, W) rectified tank height map (image methods)
    mm_per_px: float | None = None  # grid of ``height_mm``
    extras: dict[str, Any] = field(default_factory=dict)  # method-specific (e.g. the robot pixel set)

    def __post_init__(self) -> None:
        self.obstacles = np.asarray(self.obstacles, float).reshape(-1, 2)
        if self.robot is not None:
            self.robot = np.asarray(self.robot, float).reshape(3)

    def with_(self, **kw) -> "SystemState":
        return replace(self, **kw)


class WorldModel(ABC):
    """One method of the dataset-evaluation table and the planner's predictive model."""

    name: ClassVar[str]  # registry name
    uses_images: ClassVar[bool]  # True: needs ``height_mm`` in the states it is given

    @abstractmethod
    def step(self, states: Sequence[SystemState], actions: Sequence[str]) -> list[SystemState]:
        """Predict the next state of each ``states[i]`` under robot action ``actions[i]`` (batched)."""

    def predict(self, state: SystemState, action: str) -> SystemState:
        return self.step([state], [action])[0]
