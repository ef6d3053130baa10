"""Capture protocols of the paper (Sec. 3 and 5.1), scaled by the size's trial counts.

Each protocol expands deterministically into :class:`TrialSpec` s from (protocol params, seed). The
same specs drive the simulator and the physical rig (where they tell the operator what to set up).
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from ..config import validate_section
from ..geometry import ROBOT_ACTIONS, TANK_MM, leg_hubs
from ..rig.base import ActionCommand, ObstacleSpec, TrialSetup

PROTOCOLS = ("pre_spacing", "pre_robot", "manipulator", "robot", "experiment")


@dataclass(frozen=True)
class TrialSpec:
    protocol: str
    index: int
    seed: int
    setup: TrialSetup
    actions: tuple[ActionCommand, ...]
    labels: dict[str, Any] = field(default_factory=dict)  # protocol-specific, e.g. spacing_cm
    stop_on: tuple[str, ...] = ("flip", "out_of_tank")

    def to_dict(self) -> dict:
        return {"protocol": self.protocol, "index": self.index, "seed": self.seed,
                "setup": asdict(self.setup), "actions": [asdict(a) for a in self.actions],
                "labels": self.labels}

    def spec_hash(self, rig_signature: str = "") -> str:
        blob = json.dumps({"spec": self.to_dict(), "rig": rig_signature}, sort_keys=True, default=list)
        return hashlib.sha256(blob.encode()).hexdigest()

    def trial_id(self, rig_signature: str = "") -> str:
        return f"{self.protocol}-{self.index:04d}-{self.spec_hash(rig_signature)[:8]}"


def _rng(seed: int, protocol: str, index: int) -> np.random.Generator:
    return np.random.default_rng([seed, PROTOCOLS.index(protocol), index])


def _terrain_seed(seed: int, protocol: str, index: int) -> int:
    return int(_rng(seed, protocol, index).integers(0, 2**31 - 1))


# --- pre-experiments (paper Sec. 3, Fig. 3) --------------------------------------------------
def pre_spacing(p: dict, seed: int, slope_deg: float) -> list[TrialSpec]:
    """Two obstacles at a gap of 0-8 cm, lateral or fore-aft, plus the lone reference obstacle.

    One gantry leg excavates down-slope of the reference obstacle; the analysis compares the
    reference obstacle's displacement with and without its neighbour. Directions: ``fore_aft``
    puts the neighbour down the incline from the reference (between it and the leg), ``lateral``
    beside it, ``fore_aft_up`` up the incline.
    """
    w = "pre_spacing"
    repeats, lone = p["repeats"], p["lone_trials"]
    gaps = [float(g) for g in p.get("gaps_cm", [0, 2, 4, 6, 8])]
    radius, lead = float(p["radius_mm"]), float(p["leg_offset_mm"])
    ref = (300.0, 330.0)
    hub = (ref[0], ref[1] - lead)
    # Common random terrain: repeat r of every configuration, and lone trial r, share one groomed
    # surface, so each ratio compares the same terrain with and without the neighbour.
    configs: list[tuple[str, float | None, int]] = [("lone", None, r) for r in range(lone)]
    directions = p.get("directions", ["fore_aft", "lateral"])
    for direction in directions:
        for g in gaps:
            configs += [(direction, g, r) for r in range(repeats)]
    specs = []
    for i, (direction, gap, rep) in enumerate(configs):
        obstacles = [ObstacleSpec(*ref, radius_mm=radius)]
        if direction == "fore_aft":  # neighbour down the incline, in the reference's path
            obstacles.append(ObstacleSpec(ref[0], ref[1] - 2 * radius - 10 * gap, radius_mm=radius))
        elif direction == "fore_aft_up":
            obstacles.append(ObstacleSpec(ref[0], ref[1] + 2 * radius + 10 * gap, radius_mm=radius))
        elif direction == "lateral":
            obstacles.append(ObstacleSpec(ref[0] - 2 * radius - 10 * gap, ref[1], radius_mm=radius))
        setup = TrialSetup("manipulator", slope_deg, tuple(obstacles), 0.0, None,
                           _terrain_seed(seed, w, 10_000 + rep), notes=f"{direction} gap {gap} cm")
        specs.append(TrialSpec(w, i, seed, setup, (ActionCommand("left", (hub[0] + 75.0, hub[1]), 0.0, park_after=True),),
                               {"direction": direction, "gap_cm": gap, "repeat": rep}))
    return specs


def pre_robot(p: dict, seed: int, slope_deg: float) -> list[TrialSpec]:
    """Robot state change for each of the six actions, ``trials_per_action`` trials each."""
    w = "pre_robot"
    n, steps = p["trials_per_action"], p["steps"]
    specs = []
    for a_i, action in enumerate(ROBOT_ACTIONS):
        for r in range(n):
            i = a_i * n + r
            setup = TrialSetup("robot", slope_deg, (), 0.0, (300.0, 180.0), _terrain_seed(seed, w, i))
            specs.append(TrialSpec(w, i, seed, setup, tuple(ActionCommand(action) for _ in range(steps)),
                                   {"action": action}))
    return specs


# --- training data (paper Sec. 5.1) -----------------------------------------------------------
def _random_obstacles(rng, n_min: int, n_max: int, kind: str, radius: tuple[float, float],
                      region: tuple[float, float, float, float], keep_out: list[tuple[float, float, float]]):
    """Non-overlapping obstacles in region (x0, x1, y0, y1), away from keep-out discs (x, y, r)."""
    n = int(rng.integers(n_min, n_max + 1))
    out: list[ObstacleSpec] = []
    for _ in range(200 * n):
        if len(out) == n:
            break
        r = float(rng.uniform(*radius))
        x, y = float(rng.uniform(region[0] + r, region[1] - r)), float(rng.uniform(region[2] + r, region[3] - r))
        if any(math.hypot(x - o.x_mm, y - o.y_mm) < r + o.radius_mm * 1.4 + 2 for o in out):
            continue
        if any(math.hypot(x - kx, y - ky) < r + kr for kx, ky, kr in keep_out):
            continue
        out.append(ObstacleSpec(x, y, kind, r, int(rng.integers(0, 2**31 - 1))))
    return tuple(out)


def manipulator(p: dict, seed: int, slope_deg: float) -> list[TrialSpec]:
    """Gantry trials: ``both_legs_per_orientation`` with both legs at 0/15/30 deg, plus
    ``single_leg_per_orientation`` each with the left and the right leg alone."""
    w = "manipulator"
    both, single, steps = p["both_legs_per_orientation"], p["single_leg_per_orientation"], p["steps"]
    orientations = [float(o) for o in p.get("orientations_deg", [0, 15, 30])]
    plan = [(o, "both") for o in orientations for _ in range(both)]
    plan += [(o, leg) for o in orientations for leg in ("left", "right") for _ in range(single)]
    lead = tuple(float(v) for v in p.get("hub_lead_mm", (30.0, 100.0)))
    specs = []
    for i, (orient, group) in enumerate(plan):
        rng = _rng(seed, w, i)
        obstacles = _random_obstacles(rng, 1, 5, "hemisphere", (20.0, 27.0), (90, 510, 140, 520), [])
        actions = []
        for _ in range(steps):
            # excavate just down-slope of a random obstacle, where the avalanche reaches it
            target = obstacles[int(rng.integers(len(obstacles)))]
            a = math.radians(orient)
            leg_dx = {"both": float(rng.choice([-75.0, 75.0])), "left": -75.0, "right": 75.0}[group]
            hub_x = target.x_mm + float(rng.normal(0, 12))
            hub_y = target.y_mm - float(rng.uniform(*lead))
            cx = hub_x - leg_dx * math.cos(a)  # the leg sits at +-75 mm along the bar's right axis
            cy = hub_y - leg_dx * math.sin(a)
            cx = float(np.clip(cx, 60, 540))
            cy = float(np.clip(cy, 60, 540))
            # parked out of the camera's view after each action, so the settled frame I_t+1 (and
            # the next I_t) shows every obstacle: the gantry bar would hide the ones it moved
            actions.append(ActionCommand(group, (cx, cy), orient, park_after=True))
        setup = TrialSetup("manipulator", slope_deg, obstacles, orient, None, _terrain_seed(seed, w, i))
        specs.append(TrialSpec(w, i, seed, setup, tuple(actions), {"orientation_deg": orient, "legs": group}))
    return specs


def robot(p: dict, seed: int, slope_deg: float) -> list[TrialSpec]:
    """Quadruped locomotion: ``af_per_orientation`` AF trials and ``other_per_orientation`` trials of
    each other action, at robot orientations 0/15/30 deg. No obstacles (they are added by augment)."""
    w = "robot"
    af, other, steps = p["af_per_orientation"], p["other_per_orientation"], p["steps"]
    orientations = [float(o) for o in p.get("orientations_deg", [0, 15, 30])]
    plan = [(o, "AF") for o in orientations for _ in range(af)]
    plan += [(o, a) for o in orientations for a in ROBOT_ACTIONS if a != "AF" for _ in range(other)]
    specs = []
    for i, (orient, action) in enumerate(plan):
        rng = _rng(seed, w, i)
        start = (float(rng.uniform(200, 400)), float(rng.uniform(110, 200)))
        setup = TrialSetup("robot", slope_deg, (), orient, start, _terrain_seed(seed, w, i))
        specs.append(TrialSpec(w, i, seed, setup, tuple(ActionCommand(action) for _ in range(steps)),
                               {"orientation_deg": orient, "action": action}))
    return specs


def experiment(p: dict, seed: int, slope_deg: float, policy: dict | None = None) -> list[TrialSpec]:
    """Held-out robot trials with obstacles and random actions (the dataset-evaluation set).

    ``layout: tasks`` (the default): trial i starts from an initial condition of the policy task
    ``TASKS[i % 3]``, drawn as the policy trials' are (``policy``: ``params: policy``, its geometry)
    but from the seed ``task_seed``, and takes ``steps`` actions uniform over the six: no method's
    plan, in the layouts the methods plan in.

    ``layout: near_legs``: 1..``near_legs`` obstacles centred ``reach_mm`` up-slope of a front leg's
    hub, ``lateral_jitter_mm`` of lateral spread; up to ``others_max`` more anywhere up-slope."""
    w = "experiment"
    n, steps = p["trials"], p["steps"]
    if p.get("layout", "tasks") == "tasks":
        return _experiment_in_task_layouts(p, seed, slope_deg, policy)
    kind = p.get("obstacle_kind", "hemisphere")
    reach = tuple(float(v) for v in p.get("reach_mm", [40.0, 80.0]))
    jitter = float(p.get("lateral_jitter_mm", 25.0))
    near_max = int(p.get("near_legs", 2))
    others_max = int(p.get("others_max", 0))
    specs = []
    names = list(ROBOT_ACTIONS)
    for i in range(n):
        rng = _rng(seed, w, i)
        orient = float(rng.choice([0.0, 15.0, 30.0]) * rng.choice([-1, 1]))
        start = (float(rng.uniform(200, 400)), float(rng.uniform(110, 170)))
        heading = math.pi / 2 + math.radians(orient)
        pose = (start[0], start[1], heading)
        body = [(start[0], start[1], 110.0)]
        near: list[ObstacleSpec] = []
        k = int(rng.integers(1, near_max + 1)) if near_max > 0 else 0
        for leg_action in rng.permutation(["LFE", "RFE"])[:k]:  # the front legs alone
            r = float(rng.uniform(20.0, 27.0))
            hx, hy = leg_hubs("robot", pose, str(leg_action))[0]
            d = float(rng.uniform(*reach))
            x = hx + float(rng.normal(0.0, jitter / 2))
            y = hy + d
            if all(math.hypot(x - o.x_mm, y - o.y_mm) >= r + o.radius_mm * 1.4 + 2 for o in near) \
                    and 60 + r <= x <= 540 - r and y <= 540 - r:
                near.append(ObstacleSpec(x, y, kind, r, int(rng.integers(0, 2**31 - 1))))
        keep = body + [(o.x_mm, o.y_mm, o.radius_mm * 1.4 + 29) for o in near]
        rest = _random_obstacles(rng, 1 if not near else 0, max(min(others_max, 5 - len(near)), 1 if not near else 0), kind, (20.0, 27.0), (60, 540, 200, 540), keep)
        actions = tuple(ActionCommand(names[int(rng.integers(6))]) for _ in range(steps))
        setup = TrialSetup("robot", slope_deg, tuple(near) + rest, orient, start, _terrain_seed(seed, w, i))
        specs.append(TrialSpec(w, i, seed, setup, actions, {"orientation_deg": orient, "near_legs": len(near)}))
    return specs


def _experiment_in_task_layouts(p: dict, seed: int, slope_deg: float, policy: dict | None) -> list[TrialSpec]:
    from .task_layouts import TASKS, task_layout

    if policy is None:
        raise ValueError("params: capture.protocols.experiment.layout 'tasks' draws the policy tasks' layouts "
                         "and needs the policy section")
    task_seed = int(p.get("task_seed", 1))
    if task_seed == int(policy.get("seed", 0)):
        raise ValueError(f"params: capture.protocols.experiment.task_seed {task_seed} equals policy.seed: the "
                         "experiment set would start from the policy trials' own initial conditions")
    kind = p.get("obstacle_kind", "hemisphere")
    names = list(ROBOT_ACTIONS)
    specs = []
    for i in range(p["trials"]):
        task = TASKS[i % len(TASKS)]
        setup, _, _ = task_layout(task, i // len(TASKS), task_seed, slope_deg, policy, kind)
        rng = _rng(seed, "experiment", i)
        actions = tuple(ActionCommand(names[int(rng.integers(len(names)))]) for _ in range(p["steps"]))
        specs.append(TrialSpec("experiment", i, seed, setup, actions,
                               {"orientation_deg": setup.orientation_deg, "layout": "tasks", "task": task}))
    return specs


BUILDERS = {"pre_spacing": pre_spacing, "pre_robot": pre_robot, "manipulator": manipulator,
            "robot": robot, "experiment": experiment}


def build_plan(capture_params: dict, policy_params: dict | None = None) -> dict[str, list[TrialSpec]]:
    """Expand ``params.capture`` into trial specs for every enabled protocol (checked by the
    params schema, :mod:`diffusivegrain.config`); ``policy_params`` (``params.policy``) gives the
    task layouts the experiment set starts from."""
    validate_section("capture", capture_params)
    seed, slope = capture_params.get("seed", 0), capture_params.get("slope_deg", 20.0)
    protos = capture_params.get("protocols") or {}
    plan = {}
    for name, p in protos.items():
        if p.get("enabled", True):
            extra = {"policy": policy_params} if name == "experiment" else {}
            plan[name] = BUILDERS[name](p, seed, float(p.get("slope_deg", slope)), **extra)
    return plan
