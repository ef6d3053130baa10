"""Work in progress: the two-layer flow's reach, runout and cost at 16 / 20 / 24 deg (ground truth).

    python benchmarks/two_layer_probe.py [sand_field=value ...]   e.g. exchange_rate=5
"""
import math, sys, time
import numpy as np
from diffusivegrain.rig import ActionCommand, ObstacleSpec, TrialSetup
from diffusivegrain.sim import SimConfig, SimRig
import dataclasses

def make(**sand):
    cfg = SimConfig()
    if sand:
        cfg = dataclasses.replace(cfg, sand=dataclasses.replace(cfg.sand, **sand))
    rig = SimRig(cfg); rig.connect(); return rig

def reach(rig, slope, lead, lateral=0.0, seeds=4, obstacle=True):
    x0, y0 = 300.0, 330.0
    moves=[]; contact=[]; ts=[]
    for seed in range(seeds):
        obs = (ObstacleSpec(x0 + lateral, y0, radius_mm=25.0),) if obstacle else ()
        rig.reset(TrialSetup("manipulator", slope, obs, 0.0, None, 100 + seed))
        h0 = rig.world.sand.h.copy()
        b = rig.ground_truth()["obstacles"]
        t=time.perf_counter()
        res = rig.execute(ActionCommand("left", (x0 + 75.0, y0 - lead), 0.0, park_after=True))
        ts.append(time.perf_counter()-t)
        a = rig.ground_truth()["obstacles"]
        if obstacle:
            moves.append(math.hypot(a[0]["x"]-b[0]["x"], a[0]["y"]-b[0]["y"]))
            contact.append(any(e.startswith("leg_obstacle_contact") for e in res.events))
    dh = rig.world.sand.h - h0
    ch = np.abs(dh) > 0.5
    rows = np.nonzero(ch.any(1))[0]; cols=np.nonzero(ch.any(0))[0]
    dx = rig.world.sand.dx
    ext = (rows.min()*dx, (rows.max()+1)*dx, cols.min()*dx, (cols.max()+1)*dx) if len(rows) else None
    return (np.median(moves) if moves else None), np.mean(contact) if contact else None, np.median(ts), ch.sum()*dx*dx/100, ext

if __name__ == "__main__":
    kw = {}
    for a in sys.argv[1:]:
        k, v = a.split("="); kw[k] = v if k == "flow_model" else float(v)
    rig = make(**kw)
    rig.reset(TrialSetup("manipulator", 20, (), 0.0, None, 1))  # compile
    for slope in (16, 20, 24):
        m, c, t, area, ext = reach(rig, slope, 60, obstacle=False, seeds=2)
        print(f"slope {slope}: bare excavation hub y={330-60}: area {area:.0f} cm2 extent y {ext[0]:.0f}-{ext[1]:.0f} x {ext[2]:.0f}-{ext[3]:.0f}, {t*1000:.0f} ms/action, iters {rig.world.sand.flow_iterations}")
        for lead, lat in ((60,0),(80,0),(100,0),(50,40)):
            m, c, t, area, ext = reach(rig, slope, lead, lat)
            print(f"   lead {lead} lat {lat}: move {m:.1f} mm contact {c:.2f}  {t*1000:.0f} ms")
