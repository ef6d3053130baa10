"""DiffusiveGRAIN (paper Sec. 4): f_r, EAA, f_e and image combination, batched.

One step, per state (I_t, x_0) and robot action a:

1. f_r predicts the robot's next image I_r; x_2 and p_{t+1} are read from it by the vision module.
2. EAA: x_1 = ((x_0 + x_2) / 2, circular mean of the headings); A_t' is redrawn at x_1
   (without EAA: A_t' = A_t, drawn at x_0).
3. f_e predicts the environment's next image I_e from (I_t, A_t').
4. Image combination: in I_e the robot pixels p_t and p_{t+1} (dilated by one pixel for the rim)
   are in-painted from the surrounding sand (``cv2.inpaint``, Telea: a distance-weighted mean of the
   known pixels around the hole), then the pixels p_{t+1} are copied from I_r. So p_t \\ p_{t+1}
   gets the mean of the surrounding pixels and no robot height is left there.
5. Poses are read from the combined image by the same vision module; obstacles keep their
   identities (``scene.carry_obstacles``).
"""
from __future__ import annotations

from typing import Any, Sequence

import cv2
import numpy as np
import torch

from ..geometry import circular_mean
from ..predictors.base import Predictor
from ..predictors.model_file import predictor_from_part, predictor_part
from .base import SystemState, WorldModel
from .registry import register
from .scene import action_batch, carry_obstacles, observe, robot_mask
from .spec import InputSpec

INPAINT_RADIUS_PX = 3


def eaa_pose(x0: np.ndarray, x2: np.ndarray | None) -> np.ndarray:
    """EAA's x_1: midpoint of x_0 and x_2, heading by circular mean (x_0 if x_2 is unknown)."""
    x0 = np.asarray(x0, float)
    if x2 is None:
        return x0.copy()
    x2 = np.asarray(x2, float)
    return np.array([(x0[0] + x2[0]) / 2, (x0[1] + x2[1]) / 2, float(circular_mean(float(x0[2]), float(x2[2])))])


def combine_images(env_mm: np.ndarray, robot_mm: np.ndarray, mask_t: np.ndarray, mask_next: np.ndarray,
                   radius_px: int = INPAINT_RADIUS_PX) -> np.ndarray:
    """I_e with p_t and p_{t+1} in-painted from the sand around them, then p_{t+1} copied from I_r."""
    out = np.asarray(env_mm, np.float32).copy()
    hole = (np.asarray(mask_t, bool) | np.asarray(mask_next, bool)).astype(np.uint8)
    if hole.any():
        hole = cv2.dilate(hole, np.ones((3, 3), np.uint8))
        out = cv2.inpaint(out, hole, radius_px, cv2.INPAINT_TELEA)
    nxt = np.asarray(mask_next, bool)
    out[nxt] = np.asarray(robot_mm, np.float32)[nxt]
    return out


class _ImageStep(WorldModel):
    """Shared inference options of the diffusion-based image methods."""

    uses_images = True
    option_keys = ("sampler", "num_inference_steps", "seed", "batch_size", "device")

    def __init__(self, input_spec: InputSpec | None, sampler: str | None = None, num_inference_steps: int | None = None,
                 seed: int = 0, batch_size: int = 64, device: str = "cpu"):
        super().__init__(input_spec)
        self.sampler, self.num_inference_steps = sampler, num_inference_steps
        self.seed, self.batch_size, self.device = int(seed), int(batch_size), torch.device(device)

    def _env_kw(self, n: int) -> dict[str, Any]:
        # one seed per sample, the same for all: a sample's prediction does not depend on its batch
        kw: dict[str, Any] = {"seed": [self.seed] * n, "batch_size": self.batch_size}
        if self.sampler:
            kw["sampler"] = self.sampler
        if self.num_inference_steps:
            kw["num_inference_steps"] = int(self.num_inference_steps)
        return kw

    @staticmethod
    def _images(states: Sequence[SystemState]) -> torch.Tensor:
        return torch.from_numpy(np.stack([np.asarray(s.height_mm, np.float32) for s in states]))[:, None]

    def _next_state(self, prev: SystemState, image: np.ndarray, extras: dict[str, Any],
                    fallback_robot: np.ndarray | None = None) -> SystemState:
        seen = observe(image, self.input_spec.mm_per_px)
        robot = seen.robot if seen.robot is not None else fallback_robot
        return SystemState(robot=robot, obstacles=carry_obstacles(prev.obstacles, seen.obstacles), height_mm=image,
                           mm_per_px=self.input_spec.mm_per_px,
                           extras={"robot_mask": seen.extras["robot_mask"], **extras})


@register("diffusivegrain")
class DiffusiveGRAIN(_ImageStep):
    parts = ("env", "robot")
    eaa = True

    def __init__(self, env: Predictor, robot: Predictor, input_spec: InputSpec | None,
                 dataset_hashes: dict[str, str] | None = None, **options: Any):
        super().__init__(input_spec, **options)
        if env.kind != "env" or robot.kind != "robot":
            raise ValueError(f"{self.name}: needs an env (f_e) and a robot (f_r) predictor, got {env.kind!r}, {robot.kind!r}")
        self.env, self.robot = env.to(self.device).eval(), robot.to(self.device).eval()
        self.dataset_hashes = dict(dataset_hashes or {})

    @classmethod
    def from_parts(cls, parts, config, input_spec, source, **options):
        return cls(predictor_from_part(parts["env"], source), predictor_from_part(parts["robot"], source), input_spec,
                   {k: parts[k]["dataset_hash"] for k in cls.parts}, **options)

    def part_dicts(self):
        return {"env": predictor_part(self.env, self.dataset_hashes.get("env", "")),
                "robot": predictor_part(self.robot, self.dataset_hashes.get("robot", ""))}

    @torch.no_grad()
    def step(self, states: Sequence[SystemState], actions: Sequence[str]) -> list[SystemState]:
        self._check_batch(states, actions)
        if not states:
            return []
        spec = self.input_spec
        images = self._images(states)
        x0 = [None if s.robot is None else np.asarray(s.robot, float) for s in states]
        a_t = action_batch(spec, x0, actions)
        robot_img = self.robot.predict(images, a_t, batch_size=self.batch_size)[:, 0].numpy()
        seen_r = [observe(im, spec.mm_per_px) for im in robot_img]
        x2 = [s.robot for s in seen_r]
        if self.eaa:
            x1 = [None if p is None else eaa_pose(p, q) for p, q in zip(x0, x2)]
            a_env = action_batch(spec, x1, actions)
        else:
            x1, a_env = x0, a_t
        env_img = self.env.predict(images, a_env, **self._env_kw(len(states)))[:, 0].numpy()
        out = []
        for i, s in enumerate(states):
            combined = combine_images(env_img[i], robot_img[i], robot_mask(s), seen_r[i].extras["robot_mask"])
            out.append(self._next_state(s, combined, {"action_pose": x1[i], "robot_pose_fr": x2[i]},
                                        fallback_robot=x2[i] if x2[i] is not None else x0[i]))
        return out


@register("diffusivegrain_no_eaa")
class DiffusiveGRAINNoEAA(DiffusiveGRAIN):
    """The EAA ablation: f_e sees the action image at x_0, unchanged."""

    eaa = False
