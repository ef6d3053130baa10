"""SimRig: the simulated tank, gantry manipulator, quadruped and depth camera behind the Rig interface."""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import platform

import numpy as np

from .. import __version__
from ..geometry import MANIPULATOR_LEG_GROUPS, ROBOT_ACTIONS, ROTATION_S, legs_for
from ..rig.base import ActionCommand, ActionResult, DepthFrame, DeviceNotConnectedError, Rig, TrialSetup, utc_stamp
from ..rig.calibration import CameraCalibration
from .camera import DepthCamera
from .config import SimConfig
from .obstacles import Obstacle
from .world import BODY_LEG_OFFSETS, Pose, SimWorld


PARK_Y_MM = 2000.0  # gantry park position, beyond the camera's view
# Version of the simulated physics and rendering: bump it with every change to sim/ that changes
# what a trial produces (frames or ground truth), so trials from the old physics get new ids.
# Edits that change no output (comments, refactors) keep it, and keep every captured trial.
TWO_LAYER_KEYS = ("flow_model", "rolling_speed", "exchange_rate", "release_rate", "bulk_density_g_cm3")
PHYSICS_VERSION = 7  # 7: an obstacle rides the grains flowing away from under it (carried by its base friction on the flowing share of its footprint)


class SimRig(Rig):
    name = "sim"
    rig_type = "sim"

    def __init__(self, cfg: SimConfig | None = None):
        self.cfg = cfg or SimConfig()
        self._connected = False
        self.world: SimWorld | None = None
        self.camera: DepthCamera | None = None
        self.kind: str | None = None
        self._render_rng = np.random.default_rng(0)
        self.last_events: list[str] = []

    # --- Rig contract -------------------------------------------------------------------
    def signature(self) -> str:
        """Physics and camera settings and :data:`PHYSICS_VERSION`: trials captured under other
        settings or another physics version get other ids, so a resumed capture never mixes them."""
        config = dataclasses.asdict(self.cfg)
        if self.cfg.sand.flow_model == "relaxation":  # the two-layer settings play no part
            for key in TWO_LAYER_KEYS:
                del config["sand"][key]
        if config["sand"]["stop_rule"] == "outflow":  # the rule of every capture before there was a choice
            del config["sand"]["stop_rule"]
        blob = json.dumps({"config": config, "physics_version": PHYSICS_VERSION}, sort_keys=True)
        return "sim:" + hashlib.sha256(blob.encode()).hexdigest()[:16]

    @property
    def is_connected(self) -> bool:
        return self._connected

    def connect(self) -> None:
        self._connected = True

    def disconnect(self) -> None:
        self._connected = False

    def _require(self) -> SimWorld:
        if not self._connected:
            raise DeviceNotConnectedError("sim rig: not connected")
        if self.world is None:
            raise DeviceNotConnectedError("sim rig: reset() must be called before actions")
        return self.world

    def calibration(self) -> CameraCalibration:
        if self.camera is None:
            raise DeviceNotConnectedError("sim rig: camera is set up by reset()")
        return self.camera.calib

    def versions(self) -> dict[str, str]:
        return {"simulator": f"diffusivegrain.sim {__version__} physics {PHYSICS_VERSION}",
                "python": platform.python_version(), "numpy": np.__version__}

    def reset(self, setup: TrialSetup) -> None:
        if not self._connected:
            raise DeviceNotConnectedError("sim rig: not connected")
        if setup.kind not in ("manipulator", "robot"):
            raise ValueError(f"setup.kind must be 'manipulator' or 'robot', got {setup.kind!r}")
        top = self.cfg.sand.max_slope_deg
        if not 0.0 <= setup.slope_deg <= top:
            raise ValueError(
                f"sim rig: slope {setup.slope_deg} deg (capture.slope_deg, or the protocol's slope_deg) is "
                f"outside 0..{top} deg, the slopes the simulator represents (sim.sand.max_slope_deg); above it "
                f"a groomed bed between the angle of repose and of maximum stability does not stay put")
        rng = np.random.default_rng(setup.terrain_seed)
        self._render_rng = np.random.default_rng([setup.terrain_seed, 1])
        self.kind = setup.kind
        self.last_events = []  # events belong to the trial's last action, not the previous trial's
        self.world = w = SimWorld(self.cfg, setup.slope_deg, rng)
        self.camera = DepthCamera(self.cfg.camera, self.cfg.tank_mm, setup.slope_deg)
        w.groom()
        for spec in setup.obstacles:
            w.place_obstacle(Obstacle.make(spec.x_mm, spec.y_mm, spec.kind, spec.radius_mm, spec.shape_seed,
                                          self.cfg.obstacle))
        heading = math.pi / 2 + math.radians(setup.orientation_deg)
        if setup.start_xy_mm is None and setup.kind == "robot":
            raise ValueError("sim rig: a robot trial needs setup.start_xy_mm")
        x, y = setup.start_xy_mm or (self.cfg.tank_mm[0] / 2, PARK_Y_MM)
        if setup.kind == "robot":
            w.robot = Pose(x, y, heading)
        else:
            w.manipulator = Pose(x, y, heading)
        w.settle()
        w.time_s = 0.0

    def utc_now(self) -> str:
        """Simulated time since the trial's reset, on the Unix epoch: a simulated trial's record
        depends on its spec alone, so identical captures are identical files (the capture's wall
        time goes to MLflow)."""
        return utc_stamp(self.world.time_s if self.world is not None else 0.0)

    def execute(self, command: ActionCommand) -> ActionResult:
        w = self._require()
        n = self.cfg.frames_per_action
        subs = max(1, math.ceil(n / 2))  # sub-sweeps per leg-sand interaction
        total = 2 * subs  # two interactions per full rotation of a C-leg
        render_after = {round((k + 1) * total / n) - 1 for k in range(n - 1)}
        R = self.cfg.leg.radius_mm
        result = ActionResult()
        if self.kind == "robot":
            if command.action not in ROBOT_ACTIONS:
                raise ValueError(f"sim rig: robot action must be one of {list(ROBOT_ACTIONS)}, got {command.action!r}")
            result.commanded = {"action": command.action}
        else:
            if command.action not in MANIPULATOR_LEG_GROUPS:
                raise ValueError(
                    f"sim rig: manipulator leg group must be one of {list(MANIPULATOR_LEG_GROUPS)}, got {command.action!r}"
                )
            assert w.manipulator is not None
            if command.gantry_xy_mm is not None:
                w.manipulator.x, w.manipulator.y = map(float, command.gantry_xy_mm)
            if command.orientation_deg is not None:
                w.manipulator.phi = math.pi / 2 + math.radians(command.orientation_deg)
            result.commanded = {"action": command.action, "gantry_xy_mm": [w.manipulator.x, w.manipulator.y],
                                "orientation_deg": math.degrees(w.manipulator.phi - math.pi / 2)}
        legs = legs_for(command.action)
        k = 0
        for _interaction in range(2):
            du = None
            if self.kind == "robot":
                du, ev = w.plan_robot_interaction(legs)
                result.events += ev
            for sidx in range(subs):
                s_range = (R - 2 * R * (sidx + 1) / subs, R - 2 * R * sidx / subs)  # front to back
                if self.kind == "robot":
                    rep = w.robot_sweep(legs, du / subs, s_range)
                else:
                    rep = w.manipulator_sweep(legs, s_range)
                result.events += rep.events
                w.time_s += ROTATION_S / total
                if k in render_after:
                    result.frames.append(self.observe())
                k += 1
        if self.kind == "manipulator" and command.park_after:
            w.manipulator.y = PARK_Y_MM
            result.commanded["parked"] = True
        if self.kind == "robot" and not w.robot_in_tank():
            result.events.append("out_of_tank")
        result.events = sorted(set(result.events), key=result.events.index)
        self.last_events = result.events
        return result

    def observe(self) -> DepthFrame:
        w = self._require()
        assert self.camera is not None
        cam = self.camera
        surf = cam.surface_map(w.sand.h)
        for ob in w.obstacles:
            zb = ob.z_base
            cam.stamp(surf, ob.x, ob.y, ob.max_radius + 2, lambda X, Y, ob=ob, zb=zb: zb + ob.height_profile(X, Y))
        if w.robot is not None:
            self._stamp_robot(surf, w)
        if w.manipulator is not None:
            self._stamp_manipulator(surf, w)
        return cam.render(surf, self._render_rng, w.time_s)

    def ground_truth(self) -> dict:
        w = self._require()
        return {**w.ground_truth(), "events": list(self.last_events)}

    # --- bodies in depth ----------------------------------------------------------------
    @staticmethod
    def _box(pose: Pose, cx: float, cy: float, w: float, l: float) -> np.ndarray:
        pts = [(cx - w / 2, cy - l / 2), (cx + w / 2, cy - l / 2), (cx + w / 2, cy + l / 2), (cx - w / 2, cy + l / 2)]
        return np.array([pose.to_world(a, b) for a, b in pts])

    def _stamp_robot(self, surf: np.ndarray, w: SimWorld) -> None:
        R, L = self.cfg.robot, self.cfg.leg
        p = w.robot
        base = w.sand_height_at(p.x, p.y)
        cam = self.camera
        if w.flipped:  # on its back: a low, flat body
            cam.stamp_polygon(surf, self._box(p, 0, 0, R.width_mm, R.length_mm), base + 45.0)
            return
        for bx, by in BODY_LEG_OFFSETS.values():
            cam.stamp_polygon(surf, self._box(p, bx * R.leg_x_mm, by * R.leg_y_mm, L.width_mm, 2 * L.radius_mm),
                              base + L.hub_height_mm + L.radius_mm)
        chassis_w = R.width_mm - 2 * L.width_mm - 6
        cam.stamp_polygon(surf, self._box(p, 0, 0, chassis_w, R.length_mm - 10), base + R.body_height_mm)
        # electronics block at the front: makes the heading visible in depth
        cam.stamp_polygon(surf, self._box(p, 0, R.length_mm * 0.22, chassis_w * 0.6, R.length_mm * 0.3),
                          base + R.head_height_mm)

    def _stamp_manipulator(self, surf: np.ndarray, w: SimWorld) -> None:
        M, L = self.cfg.manipulator, self.cfg.leg
        p = w.manipulator
        half = M.leg_spacing_mm / 2
        cam = self.camera
        for sx in (-half, half):
            cam.stamp_polygon(surf, self._box(p, sx, 0, L.width_mm, 2 * L.radius_mm), L.hub_height_mm + L.radius_mm)
            cam.stamp_polygon(surf, self._box(p, sx + np.sign(sx) * 22, 0, 30, 40), M.motor_height_mm)
        cam.stamp_polygon(surf, self._box(p, 0, 0, M.leg_spacing_mm + 80, 22), M.bar_height_mm)
        cam.stamp_polygon(surf, self._box(p, 0, 0, 25, 25), 250.0)  # arm up to the gantry carriage
