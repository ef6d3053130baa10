"""Pose encodings shared by the pose-output models (GRAIN's heads, Pose-Diffusion); torch tensors.

Positions are tank mm mapped to [-1, 1]; headings enter as (cos, sin). Changes are scaled by
``MOVE_SCALE_MM`` (an obstacle moves at most 76 mm per action in the simulated manipulator set) and
``TURN_SCALE_RAD``. Obstacles fill ``MAX_OBSTACLES`` slots; missing ones are zero and masked out.

An obstacle keeps its identity from one image to the next (2D points in mm, numpy) through ``track_obstacles`` (gate
``GATE_MM``), the one tracker of the pose labels, the training metrics, the image world models'
state reading and the evaluation.
"""
from __future__ import annotations

import numpy as np
import torch

from ..geometry import TANK_MM, match

MAX_OBSTACLES = 5
MOVE_SCALE_MM = 80.0
TURN_SCALE_RAD = 0.5


def pos_to_norm(xy: torch.Tensor) -> torch.Tensor:
    return xy / torch.tensor(TANK_MM, dtype=xy.dtype) * 2 - 1


def robot_to_norm(pose: torch.Tensor) -> torch.Tensor:
    """(…, 3) x, y mm, phi rad -> (…, 4): x, y in [-1, 1], cos phi, sin phi."""
    return torch.cat([pos_to_norm(pose[..., :2]), torch.cos(pose[..., 2:3]), torch.sin(pose[..., 2:3])], -1)


def _scale(dtype) -> torch.Tensor:
    return torch.tensor([MOVE_SCALE_MM, MOVE_SCALE_MM, TURN_SCALE_RAD], dtype=dtype)


def delta_to_norm(d: torch.Tensor) -> torch.Tensor:
    """Body-frame pose change (forward, left mm, dphi rad) -> scaled (…, 3)."""
    return d / _scale(d.dtype)


def delta_from_norm(d: torch.Tensor) -> torch.Tensor:
    return d * _scale(d.dtype)


GATE_MM = 80.0    # largest per-action obstacle move in the simulated manipulator set: 76 mm
MOVED_MM = 5.0    # an obstacle "moved" if its label position is this far from I_t


def track_obstacles(ref: list, dets: list, gate_mm: float) -> tuple[list[np.ndarray | None], int]:
    """Carry the identities of ``ref`` (obstacles in I_t) into ``dets`` (detections in another image).

    Gated Hungarian assignment (``geometry.match``). Returns, per reference obstacle, its
    position in ``dets`` or None (lost), and the number of detections left unassigned (spurious).
    """
    out: list[np.ndarray | None] = [None] * len(ref)
    pairs = match(ref, dets, gate_mm)
    for i, j, _ in pairs:
        out[i] = np.asarray(dets[j], float)
    return out, len(dets) - len(pairs)
