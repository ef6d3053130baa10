"""E2E-Diffusion: one conditional U-Net diffusion (f_e's architecture) trained on manipulator and
robot trials together, predicting the whole next depth image, robot included; poses are read from it."""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import torch

from ..predictors.base import Predictor
from ..predictors.model_file import predictor_from_part, predictor_part
from .base import SystemState
from .diffusive_grain import _ImageStep
from .registry import register
from .scene import action_batch
from .spec import InputSpec


@register("e2e_diffusion")
class E2EDiffusion(_ImageStep):
    parts = ("env",)

    def __init__(self, env: Predictor, input_spec: InputSpec | None, dataset_hash: str = "", **options: Any):
        super().__init__(input_spec, **options)
        if env.kind != "env":
            raise ValueError(f"{self.name}: needs an env (diffusion) predictor, got {env.kind!r}")
        self.env, self.dataset_hash = env.to(self.device).eval(), dataset_hash

    @classmethod
    def from_parts(cls, parts, config, input_spec, source, **options):
        return cls(predictor_from_part(parts["env"], source), input_spec, parts["env"]["dataset_hash"], **options)

    def part_dicts(self):
        return {"env": predictor_part(self.env, self.dataset_hash)}

    @torch.no_grad()
    def step(self, states: Sequence[SystemState], actions: Sequence[str]) -> list[SystemState]:
        self._check_batch(states, actions)
        if not states:
            return []
        x0 = [None if s.robot is None else np.asarray(s.robot, float) for s in states]
        a_t = action_batch(self.input_spec, x0, actions)
        img = self.env.predict(self._images(states), a_t, **self._env_kw(len(states)))[:, 0].numpy()
        return [self._next_state(s, img[i], {}, fallback_robot=x0[i]) for i, s in enumerate(states)]
