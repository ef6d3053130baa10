"""The robot's heading through a trial: a 90 degree turn, sub-action frames, ambiguous and
contradicting frames, rendered by the simulated camera next to the down-slope wall."""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from diffusivegrain.geometry import wrap_angle
from diffusivegrain.rig.base import ActionCommand, TrialSetup
from diffusivegrain.sim import SimConfig, SimRig
from diffusivegrain.sim.world import Pose
from diffusivegrain.vision import TankGrid, detect, height_map
from diffusivegrain.vision.track import NO_ROBOT, OK, TRACKED, UNRESOLVED, track_headings


def _cands(phi: float, scores=(30.0, 3.0, 2.0, 1.0)) -> list[tuple[float, float]]:
    return [(wrap_angle(phi + k * math.pi / 2), s) for k, s in enumerate(scores)]


def test_track_resolves_weak_flips_and_flags_contradictions():
    truth = [math.radians(3.0 * t) for t in range(31)]  # a 90 degree turn in 3 degree steps
    cands: list = [_cands(p) for p in truth]
    # frame 5: the block barely visible, the rear scores a little higher (a 180 degree flip)
    cands[5] = [(wrap_angle(truth[5] + math.pi), 6.0), (truth[5], 5.0), (truth[5] + 1.5, 1.0), (truth[5] - 1.5, 0.0)]
    # frame 12: a decisive image that contradicts every physically possible turn
    cands[12] = [(wrap_angle(truth[12] + math.pi / 2), 30.0), (truth[12], 2.0), (truth[12] + math.pi, 1.0),
                 (truth[12] - math.pi / 2, 0.0)]
    cands[20] = None  # robot not seen
    phis, flags = track_headings(cands)
    assert flags[5] == TRACKED and abs(wrap_angle(phis[5] - truth[5])) < 1e-9
    assert flags[12] == UNRESOLVED and math.isnan(phis[12])
    assert flags[20] == NO_ROBOT and math.isnan(phis[20])
    rest = [t for t in range(31) if t not in (5, 12, 20)]
    assert all(flags[t] == OK and abs(wrap_angle(phis[t] - truth[t])) < 1e-9 for t in rest)


def test_heading_through_a_rendered_turn_with_sub_action_frames():
    """Next to the down-slope wall (where the local sand level is least reliable): sub-action
    frames of a real pivot, then a 90 degree turn rendered in 6 degree steps."""
    cfg = dataclasses.replace(SimConfig(), frames_per_action=4)
    g400, g = TankGrid(400), TankGrid(200)
    with SimRig(cfg) as rig:
        rig.reset(TrialSetup(kind="robot", slope_deg=20.0, orientation_deg=15.0, start_xy_mm=(386.0, 124.0)))
        frames, truth = [], []
        for f in rig.execute(ActionCommand("LP")).frames:  # frames taken while the legs turn
            frames.append(f)
            truth.append(rig.world.robot.phi)
        x, y, phi0 = rig.world.robot.x, rig.world.robot.y, rig.world.robot.phi
        for k in range(16):
            rig.world.robot = Pose(x, y, phi0 + math.radians(6.0 * k))
            frames.append(rig.observe())
            truth.append(rig.world.robot.phi)
        calib = rig.calibration()
    cands = []
    for f in frames:
        h = height_map(f.depth, calib, g400)
        h = h.reshape(200, 2, 200, 2).mean((1, 3))
        cands.append(detect(h, g).robot_headings or None)
    phis, flags = track_headings(cands)
    err = [abs(math.degrees(wrap_angle(p - t))) for p, t in zip(phis, truth)]
    assert len(frames) >= 19 and all(fl in (OK, TRACKED) for fl in flags), flags
    assert max(err) <= 5.0 and np.median(err) <= 2.0, np.round(err, 1)  # no flip; the fit's own error
