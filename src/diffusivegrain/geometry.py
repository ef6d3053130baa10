"""Geometry and conventions shared by every package: tank, frames, angles, legs and action ids.

Tank frame (mm): x lateral, y up-slope, z along the tank normal; the groomed surface is z = 0.
Headings are angles from +x, counter-clockwise (the paper's atan2 convention), so a robot facing
up-slope has phi = pi/2.

Body frame: x to the right of the heading, y forward (along the heading). A pose change is
reported in the body frame of the *starting* pose as (forward, left, dphi): ``pose_delta`` and
``apply_pose_delta`` are inverse to each other.
"""
from __future__ import annotations

import math
from typing import Final

import numpy as np
from scipy.optimize import linear_sum_assignment

TANK_MM: Final[tuple[float, float]] = (600.0, 600.0)  # paper Sec. 2: 60 cm x 60 cm trackway

# Legs of the quadruped; the gantry manipulator carries two matching its front pair.
LEGS: Final = ("LF", "RF", "LH", "RH")

# Paper Sec. 2: each action rotates a group of legs backward at pi rad/s.
ROBOT_ACTIONS: Final[dict[str, tuple[str, ...]]] = {
    "LFE": ("LF",),
    "RFE": ("RF",),
    "LP": ("LF", "LH"),
    "RP": ("RF", "RH"),
    "FP": ("LF", "RF"),
    "AF": ("LF", "RF", "LH", "RH"),
}
# Paper Sec. 2: AF moves the robot most, LP/RP turn it; FP, LFE and RFE are manipulation actions
# that trigger avalanches "while keeping the robot position change small".
LOCOMOTION_ACTIONS: Final = ("AF", "LP", "RP")
MANIPULATOR_LEG_GROUPS: Final[dict[str, tuple[str, ...]]] = {
    "both": ("LF", "RF"),
    "left": ("LF",),
    "right": ("RF",),
}
# Action ids shared by datasets, predictors and planners: robot 0..5 (the paper's indicator
# 0..5), manipulator leg groups 6..8.
ACTION_IDS: Final[dict[str, int]] = {**{a: i for i, a in enumerate(ROBOT_ACTIONS)},
                                     **{g: 6 + i for i, g in enumerate(MANIPULATOR_LEG_GROUPS)}}
ACTION_NAMES: Final[dict[int, str]] = {i: a for a, i in ACTION_IDS.items()}

# Leg hub positions in the body frame (x right, y forward), mm. Robot: 15 cm between the
# outer faces of a leg pair (appendix A) less one leg width = 135 mm between hub mid-planes;
# 120 mm between front and hind hubs. Manipulator: 150 mm between its two motors (appendix A).
ROBOT_LEG_OFFSETS_MM: Final[dict[str, tuple[float, float]]] = {
    "LF": (-67.5, 60.0), "RF": (67.5, 60.0), "LH": (-67.5, -60.0), "RH": (67.5, -60.0)}
MANIPULATOR_LEG_OFFSETS_MM: Final[dict[str, tuple[float, float]]] = {"LF": (-75.0, 0.0), "RF": (75.0, 0.0)}

LEG_SPEED_RAD_S: Final = math.pi  # 1 pi rad/s, paper Sec. 2
ROTATION_S: Final = 2.0  # one full backward rotation per action
DANGER_HALF_ANGLE: Final = math.pi / 4  # paper Sec. 4.4, beta = pi/4


def legs_for(action: str) -> tuple[str, ...]:
    """Legs driven by a robot action or a manipulator leg group."""
    if action in ROBOT_ACTIONS:
        return ROBOT_ACTIONS[action]
    if action in MANIPULATOR_LEG_GROUPS:
        return MANIPULATOR_LEG_GROUPS[action]
    raise ValueError(
        f"unknown action {action!r}; expected one of {sorted(ROBOT_ACTIONS) + sorted(MANIPULATOR_LEG_GROUPS)}"
    )


def wrap_angle(a):
    """Wrap radians to [-pi, pi); floats stay floats, arrays stay arrays."""
    if isinstance(a, (float, int)):
        return (a + math.pi) % (2 * math.pi) - math.pi
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def circular_mean(a, b):
    """Mean heading of a and b along the shorter arc (EAA's phi_1 = (phi_0 + phi_2) / 2)."""
    return wrap_angle(a + 0.5 * wrap_angle(b - a))


def body_to_tank(pose, bx, by):
    """Body-frame point (x right, y forward) of a body at ``pose = (x, y, phi)`` -> tank frame."""
    x, y, phi = pose
    fx, fy = math.cos(phi), math.sin(phi)  # forward
    rx, ry = fy, -fx  # right
    return x + bx * rx + by * fx, y + bx * ry + by * fy


def leg_hubs(kind: str, pose, action: str) -> list[tuple[float, float]]:
    """Tank-frame hub positions (mm) of the legs an action drives, for ``kind`` robot | manipulator."""
    offsets = ROBOT_LEG_OFFSETS_MM if kind == "robot" else MANIPULATOR_LEG_OFFSETS_MM
    out = []
    for leg in legs_for(action):
        if leg not in offsets:
            raise ValueError(f"leg {leg!r} of action {action!r} has no {kind} offset (legs: {LEGS})")
        out.append(body_to_tank(pose, *offsets[leg]))
    return out


def pose_delta(p0, p1) -> np.ndarray:
    """Pose change from p0 to p1 in p0's body frame: (forward, left, dphi)."""
    c, s = math.cos(p0[2]), math.sin(p0[2])
    dx, dy = p1[0] - p0[0], p1[1] - p0[1]
    return np.array([c * dx + s * dy, -s * dx + c * dy, float(wrap_angle(float(p1[2] - p0[2])))])


def apply_pose_delta(p0, d) -> np.ndarray:
    """Inverse of ``pose_delta``: the pose reached from p0 by a body-frame change d."""
    c, s = math.cos(p0[2]), math.sin(p0[2])
    return np.array([p0[0] + c * d[0] - s * d[1], p0[1] + s * d[0] + c * d[1],
                     float(wrap_angle(float(p0[2] + d[2])))])


def match(pred, true, max_mm: float) -> list[tuple[int, int, float]]:
    """Gated Hungarian matching of 2D points -> (pred index, true index, distance) within ``max_mm``.

    Costs are capped at 10 ``max_mm`` for the assignment, so a far, unmatchable pair cannot trade
    away a match inside the gate. The one matcher of the project (vision checks, training
    metrics, evaluation, pre-experiments)."""
    if len(pred) == 0 or len(true) == 0:
        return []
    p, q = np.asarray(pred, float).reshape(-1, 2), np.asarray(true, float).reshape(-1, 2)
    cost = np.linalg.norm(p[:, None] - q[None], axis=-1)
    r, c = linear_sum_assignment(np.minimum(cost, 10 * max_mm))
    return [(int(i), int(j), float(cost[i, j])) for i, j in zip(r, c) if cost[i, j] <= max_mm]
