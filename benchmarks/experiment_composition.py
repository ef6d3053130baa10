"""What the datasets' obstacle moves are made of: the share of obstacle observations that move, and
how many of those a leg or the robot's chassis touched.

    python benchmarks/experiment_composition.py                      # raw/default, experiment + manipulator
    python benchmarks/experiment_composition.py --raw raw/smoke --json reports/smoke/experiment_composition.json

An observation is one obstacle over one action (its pose before and after the step). It "moved" when
its displacement exceeds ``--moved-mm`` (the paper's 5 mm), and was "touched" when the step's rig
events name it (``leg_obstacle_contact:<leg>:<k>`` or ``chassis_obstacle_contact:<k>``). The poses
are the simulator's ground truth (``ground_truth.jsonl``): this describes the captured datasets, it
is no pipeline result, whose labels come from the images. A moved obstacle nobody touched was moved
by the sand (the avalanche, or sliding off undermined support).
"""
from __future__ import annotations

import argparse
import json
import math
import statistics
from pathlib import Path

from diffusivegrain.datasets.convert import trial_paths
from diffusivegrain.raw.reader import RawTrial
from diffusivegrain.utils.atomic import write_bytes_atomic


def _touched(events: list[str]) -> set[int]:
    out = set()
    for e in events:
        parts = e.split(":")
        if parts[0] in ("leg_obstacle_contact", "chassis_obstacle_contact"):
            out.add(int(parts[-1]))
    return out


def composition(raw: Path, dataset: str, moved_mm: float) -> dict:
    """Counts over every step of every trial of ``dataset`` in ``raw``."""
    n = moved = touched = moved_touched = 0
    moves: list[float] = []
    trials = trial_paths(raw, dataset)
    for _, path in trials:
        trial = RawTrial(path)
        gt = {r["frame"]: r for r in trial.ground_truth}
        if not gt:
            raise SystemExit(f"{path}: no ground_truth.jsonl (a real-rig trial); this describes simulated captures")
        for st in trial.steps:
            before, after = gt[st["frame_before"]]["obstacles"], gt[st["frame_after"]]["obstacles"]
            hit = _touched(st["events"])
            for k, (a, b) in enumerate(zip(before, after)):
                d = math.hypot(b["x"] - a["x"], b["y"] - a["y"])
                n += 1
                touched += k in hit
                if d > moved_mm:
                    moved += 1
                    moved_touched += k in hit
                    moves.append(d)
    return {"trials": len(trials), "observations": n, "moved": moved,
            "share_moved": moved / n if n else float("nan"),
            "moved_touched": moved_touched,
            "share_of_moved_touched": moved_touched / moved if moved else float("nan"),
            "share_touched": touched / n if n else float("nan"),
            "median_move_of_moved_mm": statistics.median(moves) if moves else 0.0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--raw", default="raw/default")
    ap.add_argument("--datasets", nargs="+", default=["experiment", "manipulator"])
    ap.add_argument("--moved-mm", type=float, default=5.0)
    ap.add_argument("--json", help="also write the counts here")
    a = ap.parse_args()
    out = {"source": f"SIMULATED ground truth of {a.raw} (benchmarks/experiment_composition.py)",
           "moved_mm": a.moved_mm, "datasets": {}}
    print(f"{'dataset':>12} {'trials':>6} {'observations':>12} {'moved':>12} {'touched of moved':>16} {'median move':>11}")
    for ds in a.datasets:
        c = out["datasets"][ds] = composition(Path(a.raw), ds, a.moved_mm)
        print(f"{ds:>12} {c['trials']:6d} {c['observations']:12d} {c['moved']:6d} ({c['share_moved']:4.0%}) "
              f"{c['moved_touched']:8d} ({c['share_of_moved_touched']:4.0%}) {c['median_move_of_moved_mm']:8.1f} mm")
    if a.json:
        write_bytes_atomic(a.json, (json.dumps(out, indent=1) + "\n").encode())


if __name__ == "__main__":
    main()
