"""Simulator throughput on one core: excavation steps/s with settling and rendering included; then the
capture stage with one process vs one per core.

    python benchmarks/bench_sim.py [--quick]
    python benchmarks/bench_sim.py --slopes      # an action's cost at 16 / 20 / 24 deg, both flow models side by side
    python benchmarks/bench_sim.py --slopes --against 9eb8f65
                                                 # the same for the default flow model, this tree beside another
                                                 # revision's simulator (a temporary git worktree), in one run

Prints medians over repeated runs of each case, and what the paper-size dataset would take.
"""
from __future__ import annotations

import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[var] = "1"

import argparse
import statistics
import time

import cv2

cv2.setNumThreads(1)

from diffusivegrain.raw.writer import encode_depth_png  # noqa: E402
from diffusivegrain.rig import ActionCommand, ObstacleSpec, TrialSetup  # noqa: E402
from diffusivegrain.sim import SimConfig, SimRig  # noqa: E402

PAPER_FRAMES = 24_590 + 13_480


def timed_trial(rig: SimRig, setup: TrialSetup, commands: list[ActionCommand]) -> tuple[float, int, dict]:
    """Seconds and frames for one trial after reset: execute + observe + PNG encode per step (and
    the flow-rule iterations the actions ran)."""
    rig.reset(setup)
    iters0 = rig.world.sand.flow_iterations  # grooming's own
    parts = {"execute": 0.0, "render": 0.0, "encode": 0.0}
    frames = 0
    t0 = time.perf_counter()
    for cmd in commands:
        a = time.perf_counter()
        res = rig.execute(cmd)
        b = time.perf_counter()
        f = rig.observe()
        c = time.perf_counter()
        for fr in res.frames + [f]:
            encode_depth_png(fr.depth)
        d = time.perf_counter()
        parts["execute"] += b - a
        parts["render"] += c - b
        parts["encode"] += d - c
        frames += len(res.frames) + 1
    parts["flow_iterations"] = rig.world.sand.flow_iterations - iters0
    return time.perf_counter() - t0, frames, parts


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--slopes", action="store_true", help="only an action's cost by slope, both flow models")
    ap.add_argument("--against", metavar="REV", help="with --slopes: the default flow model here beside REV's")
    ap.add_argument("--models", nargs="+", default=["relaxation", "two_layer"], help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.slopes and args.against:
        against(args.against, 5)
        return
    if args.slopes:
        slope_cost(5, tuple(args.models))
        return
    repeats = 3 if args.quick else 7
    steps = 4 if args.quick else 8
    cases = {
        "manipulator, both legs, 3 obstacles": (
            TrialSetup("manipulator", 20.0, (ObstacleSpec(220, 330), ObstacleSpec(380, 330), ObstacleSpec(300, 420)),
                       0.0, (300, 260), 1),
            [ActionCommand("both", (300 + 10 * (i % 3), 260 + 5 * i), 0.0) for i in range(steps)],
        ),
        "robot, AF, no obstacles": (
            TrialSetup("robot", 20.0, (), 0.0, (300, 150), 2), [ActionCommand("AF")] * steps),
        "robot, random actions, 3 obstacles": (
            TrialSetup("robot", 20.0, (ObstacleSpec(150, 400), ObstacleSpec(450, 420), ObstacleSpec(300, 520)),
                       15.0, (300, 150), 3),
            [ActionCommand(a) for a in ("LP", "AF", "RFE", "RP", "FP", "LFE", "AF", "LP")[:steps]]),
    }
    print(f"one core; {repeats} repeats x {steps} actions per case; medians")
    for fpa in (1, 10):
        rig = SimRig(SimConfig(frames_per_action=fpa))
        rig.connect()
        timed_trial(rig, *cases["robot, AF, no obstacles"])  # JIT warm-up
        print(f"\nframes_per_action = {fpa}")
        print(f"{'case':38s} {'actions/s':>10s} {'frames/s':>9s} {'execute':>8s} {'render':>7s} {'encode':>7s}  (ms per action)")
        fps_all = []
        for name, (setup, cmds) in cases.items():
            runs = [timed_trial(rig, setup, cmds) for _ in range(repeats)]
            sec = statistics.median(r[0] for r in runs)
            frames = runs[0][1]
            med = {k: statistics.median(r[2][k] for r in runs) / len(cmds) * 1000 for k in runs[0][2]}
            fps_all.append(frames / sec)
            print(f"{name:38s} {len(cmds) / sec:10.1f} {frames / sec:9.1f} {med['execute']:8.1f} "
                  f"{med['render']:7.1f} {med['encode']:7.1f}")
        fps = statistics.median(fps_all)
        print(f"paper-size dataset ({PAPER_FRAMES} frames) at the median {fps:.1f} frames/s: "
              f"{PAPER_FRAMES / fps / 60:.0f} min (goal <= 35 min at >= 20 steps/s)")
    rig = SimRig(SimConfig())
    rig.connect()
    t = []
    for _ in range(repeats):
        a = time.perf_counter()
        rig.reset(cases["robot, AF, no obstacles"][0])
        t.append(time.perf_counter() - a)
    print(f"\ntrial reset (groom + settle): {statistics.median(t) * 1000:.0f} ms median")
    capture_workers(args.quick)


def against(rev: str, repeats: int) -> None:
    """:func:`slope_cost` for the default flow model under another revision's simulator, then under
    this tree's, one after the other in one run (the same benchmark code drives both)."""
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp) / "baseline"
        subprocess.run(["git", "-C", str(root), "worktree", "add", "--detach", str(tree), rev], check=True,
                       capture_output=True)
        try:
            for name, src in ((f"{rev} (baseline)", tree / "src"), ("this tree", root / "src")):
                print(f"\n== {name}", flush=True)
                env = {**os.environ, "PYTHONPATH": str(src)}
                subprocess.run([sys.executable, __file__, "--slopes", "--models", "relaxation"], env=env, check=True,
                               cwd=str(root))
        finally:
            subprocess.run(["git", "-C", str(root), "worktree", "remove", "--force", str(tree)], check=False)


def slope_cost(repeats: int, models: tuple[str, ...] = ("relaxation", "two_layer")) -> None:
    """Execute time of one action at 16, 20 and 24 deg under each flow model (sim.sand.flow_model),
    same trials otherwise, side by side in one run."""
    import dataclasses

    print("one core; execute ms per action, medians over trials (terrain seeds 1..n), 3 actions each")
    print("goal for a planner using the simulator: <= 20 ms at 20 deg, <= 50 ms at 24 deg")
    slopes = (16.0, 20.0, 24.0)
    for name, make in {
        "manipulator, both legs, 2 obstacles": lambda slope, seed: (
            TrialSetup("manipulator", slope, (ObstacleSpec(260, 330), ObstacleSpec(340, 330)), 0.0, None, seed),
            [ActionCommand("both", (300, 290 - 20 * i), 0.0) for i in range(3)]),
        "robot, AF, no obstacles": lambda slope, seed: (
            TrialSetup("robot", slope, (), 0.0, (300, 150), seed), [ActionCommand("AF")] * 3),
    }.items():
        print(f"  {name}")
        for model in models:
            base = SimConfig()
            rig = SimRig(dataclasses.replace(base, sand=dataclasses.replace(base.sand, flow_model=model)))
            rig.connect()
            timed_trial(rig, *make(20.0, 0))  # JIT warm-up
            ms, iters = {}, {}
            for slope in slopes:
                runs, its = [], []
                for seed in range(1, repeats + 1):
                    parts = timed_trial(rig, *make(slope, seed))[2]
                    runs.append(parts["execute"] / 3 * 1000)
                    its.append(parts["flow_iterations"] / 3)
                ms[slope], iters[slope] = statistics.median(runs), statistics.median(its)
            cells = "  ".join(f"{s:g} deg {ms[s]:6.1f} ms ({iters[s]:.0f} steps)" for s in slopes)
            print(f"    {model:11s} {cells}  24/20 {ms[24.0] / ms[20.0]:.2f}")


def capture_workers(quick: bool) -> None:
    """The capture stage itself at the paper size's 10 frames per action, one process vs one per
    core, on the same trials (files included)."""
    import tempfile

    from diffusivegrain.capture import build_plan, run_capture

    n = (os.cpu_count() or 1)
    plan = build_plan({"seed": 0, "slope_deg": 20.0, "protocols": {
        "manipulator": {"both_legs_per_orientation": 2 if quick else 4, "single_leg_per_orientation": 0, "steps": 10},
        "robot": {"af_per_orientation": 1 if quick else 2, "other_per_orientation": 0, "steps": 10},
    }})
    sim = {"frames_per_action": 10}
    rig = SimRig(SimConfig.from_dict(sim))
    rig.connect()
    print(f"\ncapture stage, 10 frames per action, {sum(map(len, plan.values()))} trials (paper-size protocols):")
    for workers in sorted({1, n}):
        with tempfile.TemporaryDirectory() as d:
            t = time.perf_counter()
            s = run_capture(rig, plan, d, "paper", progress=False, workers=workers,
                            rig_params={"rig": {"type": "sim"}, "sim": sim})
            sec = time.perf_counter() - t
        fps = s.frames / sec
        print(f"  {workers} worker(s): {s.frames} frames in {sec:.1f} s = {fps:.1f} frames/s; "
              f"paper-size dataset ({PAPER_FRAMES} frames): {PAPER_FRAMES / fps / 60:.0f} min")


if __name__ == "__main__":
    main()
