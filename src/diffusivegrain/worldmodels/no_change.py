"""The "no change" row: the next state equals the current one (what a method must beat)."""
from __future__ import annotations

from typing import Sequence

from .base import SystemState, WorldModel
from .registry import register


@register("no_change")
class NoChange(WorldModel):
    uses_images = False

    def __init__(self, input_spec=None):
        super().__init__(input_spec)

    def step(self, states: Sequence[SystemState], actions: Sequence[str]) -> list[SystemState]:
        self._check_batch(states, actions)
        return [s.with_(obstacles=s.obstacles.copy(), extras=dict(s.extras)) for s in states]
