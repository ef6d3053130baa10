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
from typing import TYPE_CHECKING, Any, ClassVar, Sequence

import numpy as np

from ..geometry import ROBOT_ACTIONS

if TYPE_CHECKING:
    from .spec import InputSpec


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
    """One method of the dataset-evaluation table and the planner's predictive model.

    A trained method is saved as one self-describing file (``save`` / ``modelfile.load_world_model``):
    its ``parts`` (weights, config, normaliser and dataset hash of each trained network), its
    ``config`` and the ``input_spec`` it was trained on. ``options`` are inference settings
    (sampler, steps, seed, batch size) that the caller may change without retraining.
    """

    name: ClassVar[str]  # registry name (set by ``registry.register``)
    uses_images: ClassVar[bool]  # True: needs ``height_mm`` in the states it is given
    parts: ClassVar[tuple[str, ...]] = ()  # trained networks in the model file
    option_keys: ClassVar[tuple[str, ...]] = ()  # inference options its constructor takes

    def __init__(self, input_spec: "InputSpec | None") -> None:
        self.input_spec = input_spec

    @abstractmethod
    def step(self, states: Sequence[SystemState], actions: Sequence[str]) -> list[SystemState]:
        """Predict the next state of each ``states[i]`` under robot action ``actions[i]`` (batched)."""

    def predict(self, state: SystemState, action: str) -> SystemState:
        return self.step([state], [action])[0]

    # --- model files ------------------------------------------------------------------------
    def config_dict(self) -> dict[str, Any]:
        return {}

    def part_dicts(self) -> dict[str, dict[str, Any]]:
        """``{part: {kind, config, normalizer, dataset_hash, model}}`` for the model file."""
        return {}

    @classmethod
    def from_parts(cls, parts: dict[str, dict[str, Any]], config: dict[str, Any], input_spec: "InputSpec",
                   source: str, **options: Any) -> "WorldModel":
        return cls(input_spec=input_spec, **options)

    def save(self, path) -> Any:
        from .modelfile import save_world_model
        return save_world_model(path, self)

    # --- shared checks ------------------------------------------------------------------------
    def _check_batch(self, states: Sequence[SystemState], actions: Sequence[str]) -> None:
        if len(states) != len(actions):
            raise ValueError(f"{self.name}: {len(states)} states but {len(actions)} actions")
        for i, a in enumerate(actions):
            if a not in ROBOT_ACTIONS:
                raise ValueError(f"{self.name}: actions[{i}] = {a!r} is not a robot action ({', '.join(ROBOT_ACTIONS)})")
        if self.uses_images and self.input_spec is not None:
            for i, s in enumerate(states):
                if s.height_mm is None:
                    raise ValueError(f"{self.name}: states[{i}] has no height_mm; this method reads images")
                self.input_spec.check_image(s.height_mm, s.mm_per_px, f"{self.name}: states[{i}]")
