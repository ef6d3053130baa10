"""Ground-truth probes of the simulated physics, shared by the simulator's benchmarks and its
calibration (``benchmarks/sim_reach.py``, ``benchmarks/calibrate_sim.py``). They describe the
simulator; no pipeline result comes from them."""
from __future__ import annotations

import math

import numpy as np

from ..rig import ActionCommand, ObstacleSpec, TrialSetup
from .rig import SimRig
from .sand import RockMap


def excavate_near(rig: SimRig, slope: float, x: float, y: float, lead: float, lateral: float, seed: int,
                  radius: float = 25.0) -> tuple[float, float, bool]:
    """One trial: a lone hemisphere at (x + lateral, y), the gantry's left leg excavating with its hub
    ``lead`` mm down-slope of (x, y). Returns (its move, its move before a leg first touched it,
    whether a leg touched it), mm. The second is the avalanche's share: an obstacle the flow
    carries into the leg's reach is then pushed by the leg as well."""
    rig.reset(TrialSetup("manipulator", slope, (ObstacleSpec(x + lateral, y, radius_mm=radius),), 0.0, None, seed))
    before = rig.ground_truth()["obstacles"][0]
    rig.world.first_touch.clear()
    res = rig.execute(ActionCommand("left", (x + 75.0, y - lead), 0.0, park_after=True))
    after = rig.ground_truth()["obstacles"][0]
    touched = any(e.startswith("leg_obstacle_contact") for e in res.events)
    move = math.hypot(after["x"] - before["x"], after["y"] - before["y"])
    at = rig.world.first_touch.get(0)
    untouched = math.hypot(at[0] - before["x"], at[1] - before["y"]) if at else move
    return move, untouched, touched


def surface_tracer(rig: SimRig, slope: float, x: float, y: float, lead: float, seed: int,
                   radius: float = 25.0) -> float:
    """The same excavation as :func:`excavate_near` on the bare bed: how far the sand surface at
    the obstacle's place moved (mm), the mean over a ``radius`` disc of its cells' surface-layer
    displacement (each transfer of height q moves the surface layer ``flow_depth`` thick by
    ``q dx / flow_depth``). An obstacle's move over this is its coupling to the flow."""
    rig.reset(TrialSetup("manipulator", slope, (), 0.0, None, seed))
    sand = rig.world.sand
    X, Y = np.meshgrid((np.arange(sand.nx) + 0.5) * sand.dx, (np.arange(sand.ny) + 0.5) * sand.dx)
    disc = np.hypot(X - x, Y - y) <= radius
    owner = np.where(disc, 0, -1).astype(np.int16)
    tracer = RockMap(owner, np.full(sand.h.shape, -1e9), np.full(sand.h.shape, -1, dtype=np.int16),
                     np.array([[x, y]]), np.array([float(disc.sum())]))  # a rock the flow cannot see
    moved = np.zeros(2)
    relax = sand.relax

    def traced(rocks=None, max_iters=None):
        out = relax(rocks if rocks is not None else tracer, max_iters)
        moved[:] += out[2].base[0]
        return out

    sand.relax = traced
    try:
        rig.execute(ActionCommand("left", (x + 75.0, y - lead), 0.0, park_after=True))
    finally:
        del sand.relax
    return float(math.hypot(*moved))
