"""How far the simulated avalanche moves an obstacle the leg does not touch.

    python benchmarks/sim_reach.py [--slope 20] [--seeds 4]

One gantry leg ("left") excavates with its hub ``lead`` mm down-slope of a lone 25 mm hemisphere,
``lateral`` mm beside its axis; printed per placement: the obstacle's median displacement over
``--seeds`` groomed terrains and the share of trials in which the leg touched it (simulator
ground truth: this describes the simulator, it reports no pipeline result).
"""
from __future__ import annotations

import argparse
import math

import numpy as np

from diffusivegrain.rig import ActionCommand, ObstacleSpec, TrialSetup
from diffusivegrain.sim import SimConfig, SimRig


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--slope", type=float, default=20.0)
    ap.add_argument("--seeds", type=int, default=4)
    a = ap.parse_args()
    rig = SimRig(SimConfig())
    rig.connect()
    x0, y0 = 300.0, 330.0
    print(f"slope {a.slope} deg, {a.seeds} terrains per placement")
    print(f"{'lead mm':>7} {'lateral mm':>10} {'median move mm':>14} {'leg contact':>11}")
    for lateral in (0.0, 20.0, 40.0):
        for lead in (30, 40, 50, 60, 70, 80, 100):
            moves, contact = [], []
            for seed in range(a.seeds):
                rig.reset(TrialSetup("manipulator", a.slope, (ObstacleSpec(x0 + lateral, y0, radius_mm=25.0),), 0.0,
                                     None, 100 + seed))
                before = rig.ground_truth()["obstacles"][0]
                res = rig.execute(ActionCommand("left", (x0 + 75.0, y0 - lead), 0.0, park_after=True))
                after = rig.ground_truth()["obstacles"][0]
                moves.append(math.hypot(after["x"] - before["x"], after["y"] - before["y"]))
                contact.append(any(e.startswith("leg_obstacle_contact") for e in res.events))
            print(f"{lead:7.0f} {lateral:10.0f} {np.median(moves):14.1f} {np.mean(contact):11.0%}")
    rig.disconnect()


if __name__ == "__main__":
    main()
