"""Capture loop: run trial specs on any Rig and write raw trials; resumable and interrupt-safe."""
from __future__ import annotations

import platform
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from .. import __version__
from ..raw import RawTrial, TrialWriter
from ..raw.format import MANIFEST_FILE, RawFormatError
from ..rig.actions import legs_for
from ..rig.base import Rig
from ..utils.atomic import write_json_atomic
from .protocols import TrialSpec


def software_versions() -> dict[str, str]:
    v = {"diffusivegrain": __version__, "python": platform.python_version(), "numpy": np.__version__,
         "opencv": cv2.__version__}
    try:
        import pyrealsense2 as rs

        v["pyrealsense2"] = getattr(rs, "__version__", "unknown")
    except ImportError:
        pass
    return v


@dataclass
class CaptureSummary:
    captured: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    frames: int = 0
    seconds: float = 0.0


def capture_trial(rig: Rig, spec: TrialSpec, raw_root: Path, trial_id: str | None = None) -> Path:
    """Run one trial and commit it; on any exception the frames so far go to ``.incomplete/``."""
    trial_id = trial_id or spec.trial_id(rig.signature())
    rig.reset(spec.setup)
    calib = rig.calibration()
    with TrialWriter(Path(raw_root) / spec.protocol, trial_id) as w:
        w.set_calibration(calib)
        before = w.add_frame(rig.observe(), step=-1, phase="initial", ground_truth=rig.ground_truth())
        t_before = w.frames[before]["timestamp"]
        for step, cmd in enumerate(spec.actions):
            result = rig.execute(cmd)
            during = [w.add_frame(f, step, "during") for f in result.frames]
            after = w.add_frame(rig.observe(), step, "after", ground_truth=rig.ground_truth())
            w.add_step({
                "step": step, "action": cmd.action, "legs": list(legs_for(cmd.action)),
                "gantry_xy_mm": list(cmd.gantry_xy_mm) if cmd.gantry_xy_mm is not None else None,
                "orientation_deg": cmd.orientation_deg, "frame_before": before, "frame_after": after,
                "frames_during": during, "t_start": t_before, "t_end": w.frames[after]["timestamp"],
                "events": list(result.events), "commanded": result.commanded,
            })
            before, t_before = after, w.frames[after]["timestamp"]
            if any(e in spec.stop_on for e in result.events):
                break
        return w.commit({
            "protocol": spec.protocol, "index": spec.index, "seed": spec.seed,
            "spec_hash": spec.spec_hash(rig.signature()), "kind": spec.setup.kind,
            "slope_deg": spec.setup.slope_deg, "setup": spec.to_dict()["setup"],
            "labels": spec.labels,
            "rig": {"name": rig.name, "type": rig.rig_type, "versions": rig.versions()},
            "software": software_versions(),
        })


def run_capture(
    rig: Rig, plan: dict[str, list[TrialSpec]], raw_root: str | Path, size: str,
    progress: bool = True, on_trial: Callable[[str, Path], None] | None = None,
) -> CaptureSummary:
    """Capture every trial of the plan that is not already complete, then write the manifest."""
    from tqdm import tqdm

    raw_root = Path(raw_root)
    raw_root.mkdir(parents=True, exist_ok=True)
    summary = CaptureSummary()
    t0 = time.perf_counter()
    signature = rig.signature()
    manifest: dict[str, list[str]] = {}
    for protocol, specs in plan.items():
        ids = [s.trial_id(signature) for s in specs]
        manifest[protocol] = ids
        bar = tqdm(list(zip(specs, ids)), desc=f"capture {protocol}", unit="trial", disable=not progress)
        for spec, tid in bar:
            final = raw_root / protocol / tid
            if final.exists():
                try:
                    RawTrial(final)
                except RawFormatError as e:
                    raise RawFormatError(f"{final}: exists but is not a valid trial ({e}); move it aside") from None
                summary.skipped.append(tid)
                continue
            path = capture_trial(rig, spec, raw_root, tid)
            summary.captured.append(tid)
            summary.frames += RawTrial(path).meta["n_frames"]
            if on_trial:
                on_trial(tid, path)
    write_json_atomic(raw_root / MANIFEST_FILE, {
        "size": size, "rig": {"name": rig.name, "type": rig.rig_type, "signature": signature},
        "protocols": manifest,
    })
    summary.seconds = time.perf_counter() - t0
    return summary
