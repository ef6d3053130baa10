"""What EAA changes: how far it moves the action image and how much f_e's prediction follows.

DiffusiveGRAIN redraws the action image for f_e at EAA's pose x_1 (midway between the robot's
pose x_0 in I_t and the pose x_2 that f_r's predicted image shows); the ablation keeps A_t at x_0.
Per sample with a robot pose:

- ``region_shift_mm``: distance between the centroids of the drawn pixels of A_t and A_t';
- ``heading_shift_deg``: |heading of x_1 - heading of x_0|;
- ``change_diff_mm``: mean over the image of |change f_e predicts from A_t' - change from A_t|,
  both sampled with the same seed, so the difference is the action image's alone;
- ``change_mm``: mean |change f_e predicts from A_t|, the scale the difference compares with.

``eaa_effect`` reports each one's median over the samples (and the sample count).
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import torch

from ..geometry import wrap_angle
from ..predictors.base import Predictor
from ..worldmodels.diffusive_grain import eaa_pose
from ..worldmodels.scene import action_batch, observe
from ..worldmodels.spec import InputSpec


def drawn_centroid_px(action: torch.Tensor) -> np.ndarray | None:
    """(row, col) centroid of an action image's drawn pixels (3, H, W) in [-1, 1], weighted by
    their brightness; None when nothing is drawn."""
    w = (action.float() + 1.0).clamp_min(0.0).sum(0).numpy()
    total = float(w.sum())
    if total <= 0.0:
        return None
    rows, cols = np.indices(w.shape)
    return np.array([(w * rows).sum() / total, (w * cols).sum() / total])


@torch.no_grad()
def eaa_figures(env: Predictor, images_mm: torch.Tensor, a_t: torch.Tensor, a_eaa: torch.Tensor,
                x0: Sequence[np.ndarray], x1: Sequence[np.ndarray], mm_per_px: float,
                env_kw: dict[str, Any] | None = None) -> list[dict[str, float]]:
    """Per sample: the four figures of the module docstring. images_mm (B, 1, H, W) I_t in mm,
    a_t / a_eaa (B, 3, H, W) the action images at x0 / x1."""
    kw = dict(env_kw or {})
    kw.setdefault("seed", [0] * images_mm.shape[0])
    d_t = (env.predict(images_mm, a_t, **kw) - images_mm)[:, 0]
    d_e = (env.predict(images_mm, a_eaa, **kw) - images_mm)[:, 0]
    out = []
    for i in range(images_mm.shape[0]):
        c0, c1 = drawn_centroid_px(a_t[i]), drawn_centroid_px(a_eaa[i])
        shift = float("nan") if c0 is None or c1 is None else float(np.hypot(*(c1 - c0))) * mm_per_px
        out.append({"region_shift_mm": shift,
                    "heading_shift_deg": float(abs(np.degrees(wrap_angle(float(x1[i][2] - x0[i][2]))))),
                    "change_diff_mm": float((d_e[i] - d_t[i]).abs().mean()),
                    "change_mm": float(d_t[i].abs().mean())})
    return out


@torch.no_grad()
def eaa_effect(env: Predictor, robot: Predictor, spec: InputSpec, states: Sequence, actions: Sequence[str],
               env_kw: dict[str, Any] | None = None, batch_size: int = 64) -> dict[str, float]:
    """Medians over the states with a robot pose (``SystemState`` with ``height_mm``) of the
    figures of ``eaa_figures``, with x_2 read from f_r's predicted image as DiffusiveGRAIN does."""
    keep = [i for i, s in enumerate(states) if s.robot is not None]
    rows: list[dict[str, float]] = []
    for k in range(0, len(keep), batch_size):
        idx = keep[k:k + batch_size]
        images = torch.from_numpy(np.stack([np.asarray(states[i].height_mm, np.float32) for i in idx]))[:, None]
        x0 = [np.asarray(states[i].robot, float) for i in idx]
        acts = [actions[i] for i in idx]
        a_t = action_batch(spec, x0, acts)
        robot_img = robot.predict(images, a_t)[:, 0].numpy()
        x1 = [eaa_pose(p, observe(im, spec.mm_per_px).robot) for p, im in zip(x0, robot_img)]
        rows += eaa_figures(env, images, a_t, action_batch(spec, x1, acts), x0, x1, spec.mm_per_px, env_kw)
    keys = ("region_shift_mm", "heading_shift_deg", "change_diff_mm", "change_mm")
    out = {f"eaa_{k}_median": float(np.nanmedian([r[k] for r in rows])) if rows else float("nan") for k in keys}
    out["eaa_n"] = float(len(rows))
    return out
