"""The six leg-group actions of the paper (Sec. 2) and the leg naming shared by every rig."""
from __future__ import annotations

from typing import Final

# Body frame: x to the right, y forward (heading). Legs of the quadruped.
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
ACTION_IDS: Final[dict[str, int]] = {name: i for i, name in enumerate(ROBOT_ACTIONS)}

# The gantry manipulator carries two legs matching the robot's front pair.
MANIPULATOR_LEG_GROUPS: Final[dict[str, tuple[str, ...]]] = {
    "both": ("LF", "RF"),
    "left": ("LF",),
    "right": ("RF",),
}

LEG_SPEED_RAD_S: Final = 3.141592653589793  # 1 pi rad/s, paper Sec. 2
ROTATION_S: Final = 2.0  # one full backward rotation per action


def legs_for(action: str) -> tuple[str, ...]:
    """Legs driven by a robot action or a manipulator leg group."""
    if action in ROBOT_ACTIONS:
        return ROBOT_ACTIONS[action]
    if action in MANIPULATOR_LEG_GROUPS:
        return MANIPULATOR_LEG_GROUPS[action]
    raise ValueError(
        f"unknown action {action!r}; expected one of {sorted(ROBOT_ACTIONS) + sorted(MANIPULATOR_LEG_GROUPS)}"
    )
