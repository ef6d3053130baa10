"""Stage capture: run the paper's protocols on the rig chosen in params (sim by default) -> raw/."""
from __future__ import annotations

import argparse
import sys

from diffusivegrain.capture import build_plan, run_capture
from diffusivegrain.capture.runner import capture_workers, orphaned_trials, prune_orphans
from diffusivegrain.config import load_params
from diffusivegrain.rig.factory import rig_from_params
from diffusivegrain.tracking import stage_run


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--protocol", action="append", help="capture only these protocols (repeatable)")
    ap.add_argument("--no-progress", action="store_true")
    orphans = ap.add_mutually_exclusive_group()
    orphans.add_argument("--list-orphans", action="store_true",
                         help="list simulated raw trials these params no longer produce, and exit")
    orphans.add_argument("--prune-orphans", action="store_true",
                         help="delete those trials, report them, and exit")
    args = ap.parse_args(argv)
    params = load_params(args.params)
    plan = build_plan(params["capture"])
    if args.protocol:
        plan = {k: v for k, v in plan.items() if k in args.protocol}
    rig = rig_from_params(params)
    if args.list_orphans or args.prune_orphans:
        raw = params["capture"]["raw_dir"]
        found = (prune_orphans if args.prune_orphans else orphaned_trials)(raw, plan, rig.signature())
        for path, size in found:
            print(f"{path}  {size / 1e6:.1f} MB")
        verb = "pruned" if args.prune_orphans else "orphaned"
        print(f"capture: {len(found)} trials {verb} ({sum(s for _, s in found) / 1e6:.1f} MB)")
        return 0
    workers = capture_workers(params["capture"].get("workers", 1), rig.rig_type)
    with stage_run("capture", params["size"], {"capture": params["capture"], "sim": params["sim"],
                                               "rig": params["rig"]}) as mlf:
        with rig:
            summary = run_capture(rig, plan, params["capture"]["raw_dir"], params["size"],
                                  progress=not args.no_progress, workers=workers,
                                  rig_params={"rig": params["rig"], "sim": params["sim"]})
        mlf.log_param("capture_workers", workers)
        mlf.log_metrics({"trials_captured": len(summary.captured), "trials_skipped": len(summary.skipped),
                         "frames_captured": summary.frames, "seconds": summary.seconds})
        for proto, specs in plan.items():
            mlf.log_metric(f"trials.{proto}", len(specs))
    print(f"capture: {len(summary.captured)} trials captured ({summary.frames} frames), "
          f"{len(summary.skipped)} already complete, {summary.seconds:.1f} s, {workers} worker(s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
