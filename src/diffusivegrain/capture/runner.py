"""Capture loop: run trial specs on any Rig and write raw trials; resumable and interrupt-safe.

A simulated rig can capture with several worker processes (``workers``): every trial is simulated
from its own seeds, so the trials are byte-identical to a one-process capture.
"""
from __future__ import annotations

import os
import platform
import shutil
import time
from concurrent.futures import FIRST_EXCEPTION, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Callable, Protocol, Sequence

import cv2
import numpy as np

from .. import __version__
from ..raw import RawTrial, TrialWriter, load_manifest
from ..utils.process import exit_with_parent
from ..raw.format import MANIFEST_FILE, RawFormatError
from ..geometry import legs_for
from ..rig.base import ActionCommand, DepthFrame, Rig
from ..rig.calibration import CameraCalibration
from ..utils.atomic import write_json_atomic
from ..utils.process import exit_with_parent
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


class ActionSource(Protocol):
    """Chooses each action of a trial from what the camera shows: a fixed list or a planner."""

    def next_action(self, step: int, frame: DepthFrame, calibration: CameraCalibration
                    ) -> tuple[ActionCommand, dict | None] | None:
        """The next command and a note recorded beside it (``plan`` in the step record), or None to stop."""


@dataclass
class FixedActions:
    """A trial spec's action list, as captured for the datasets."""

    actions: Sequence[ActionCommand]

    def next_action(self, step, frame, calibration):
        return (self.actions[step], None) if step < len(self.actions) else None


def capture_trial(rig: Rig, spec: TrialSpec, raw_root: Path, trial_id: str | None = None,
                  source: ActionSource | None = None) -> Path:
    """Run one trial and commit it; on any exception the frames so far go to ``.incomplete/``.
    Actions come from ``source`` (default: the spec's fixed list)."""
    trial_id = trial_id or spec.trial_id(rig.signature())
    source = source or FixedActions(spec.actions)
    rig.reset(spec.setup)
    calib = rig.calibration()
    with TrialWriter(Path(raw_root) / spec.protocol, trial_id, clock=rig.utc_now) as w:
        w.set_calibration(calib)
        frame = rig.observe()
        before = w.add_frame(frame, step=-1, phase="initial", ground_truth=rig.ground_truth())
        t_before = w.frames[before]["timestamp"]
        step = 0
        while (choice := source.next_action(step, frame, calib)) is not None:
            cmd, note = choice
            result = rig.execute(cmd)
            during = [w.add_frame(f, step, "during") for f in result.frames]
            frame = rig.observe()
            after = w.add_frame(frame, step, "after", ground_truth=rig.ground_truth())
            w.add_step({
                "step": step, "action": cmd.action, "legs": list(legs_for(cmd.action)),
                "gantry_xy_mm": list(cmd.gantry_xy_mm) if cmd.gantry_xy_mm is not None else None,
                "orientation_deg": cmd.orientation_deg, "frame_before": before, "frame_after": after,
                "frames_during": during, "t_start": t_before, "t_end": w.frames[after]["timestamp"],
                "events": list(result.events), "commanded": result.commanded,
                **({"plan": note} if note is not None else {}),
            })
            before, t_before = after, w.frames[after]["timestamp"]
            step += 1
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


def write_manifest(raw_root: Path, protocols: dict[str, list[str]], source: dict) -> None:
    """Merge this run's protocols into ``raw/manifest.json``: each captured protocol's trial list
    (and its ``sources`` entry: size, rig) is replaced; the other protocols' entries are kept, so a
    robot-only session leaves the manipulator trials listed."""
    old = load_manifest(raw_root) if (raw_root / MANIFEST_FILE).exists() else {}
    merged = {**old.get("protocols", {}), **protocols}
    sources = {**old.get("sources", {}), **{name: source for name in protocols}}
    write_json_atomic(raw_root / MANIFEST_FILE, {**source, "protocols": merged, "sources": sources})
def orphaned_trials(raw_root: str | Path, plan: dict[str, list[TrialSpec]], signature: str) -> list[tuple[Path, int]]:
    """Complete simulated trials of the plan's protocols whose ids the plan no longer produces
    (captured under other sim settings or another physics version), each with its size in bytes.
    Real-rig trials are never listed."""
    raw_root = Path(raw_root)
    out = []
    for protocol, specs in plan.items():
        wanted = {s.trial_id(signature) for s in specs}
        folder = raw_root / protocol
        if not folder.is_dir():
            continue
        for path in sorted(folder.iterdir()):
            if not path.is_dir() or path.name in wanted:
                continue
            try:
                rig_type = RawTrial(path).meta["rig"]["type"]
            except (RawFormatError, KeyError):
                continue
            if rig_type == "sim":
                out.append((path, sum(f.stat().st_size for f in path.rglob("*") if f.is_file())))
    return out


def prune_orphans(raw_root: str | Path, plan: dict[str, list[TrialSpec]], signature: str) -> list[tuple[Path, int]]:
    """Delete :func:`orphaned_trials`; returns each deleted trial with its size in bytes."""
    pruned = orphaned_trials(raw_root, plan, signature)
    for path, _ in pruned:
        shutil.rmtree(path)
    return pruned


def capture_workers(value: int | str, rig_type: str) -> int:
    """``capture.workers`` (checked by the params schema): a count, or ``auto`` (one per CPU core
    for the simulator; a physical rig is one rig and captures with one process)."""
    if value == "auto":
        return (os.cpu_count() or 1) if rig_type == "sim" else 1
    return value


_WORKER_RIG: Rig | None = None


def _worker_start(rig_params: dict) -> None:
    global _WORKER_RIG
    from ..rig.factory import rig_from_params

    exit_with_parent()  # its unfinished trial stays a temp folder, which the next capture quarantines
    cv2.setNumThreads(1)
    _WORKER_RIG = rig_from_params(rig_params)
    _WORKER_RIG.connect()


def _worker_capture(spec: TrialSpec, raw_root: Path, trial_id: str) -> Path:
    assert _WORKER_RIG is not None
    return capture_trial(_WORKER_RIG, spec, raw_root, trial_id)


def run_capture(
    rig: Rig, plan: dict[str, list[TrialSpec]], raw_root: str | Path, size: str,
    progress: bool = True, on_trial: Callable[[str, Path], None] | None = None,
    workers: int = 1, rig_params: dict | None = None,
) -> CaptureSummary:
    """Capture every trial of the plan that is not already complete, then write the manifest.

    ``workers`` > 1 runs trials in that many processes, each building its rig from ``rig_params``
    (the params that built ``rig``); only a simulated rig can.
    """
    from tqdm import tqdm

    raw_root = Path(raw_root)
    raw_root.mkdir(parents=True, exist_ok=True)
    summary = CaptureSummary()
    t0 = time.perf_counter()
    signature = rig.signature()
    manifest: dict[str, list[str]] = {}
    pool = None
    if workers > 1:
        if rig.rig_type != "sim" or rig_params is None:
            raise ValueError("run_capture: workers > 1 needs a simulated rig and the params that build it")
        pool = ProcessPoolExecutor(workers, mp_context=get_context("spawn"), initializer=_worker_start,
                                   initargs=(rig_params,))

    def done(tid: str, path: Path) -> None:
        summary.captured.append(tid)
        summary.frames += RawTrial(path).meta["n_frames"]
        if on_trial:
            on_trial(tid, path)

    try:
        for protocol, specs in plan.items():
            ids = [s.trial_id(signature) for s in specs]
            manifest[protocol] = ids
            bar = tqdm(total=len(specs), desc=f"capture {protocol}", unit="trial", disable=not progress)
            todo = []
            for spec, tid in zip(specs, ids):
                final = raw_root / protocol / tid
                if final.exists():
                    try:
                        RawTrial(final)
                    except RawFormatError as e:
                        raise RawFormatError(f"{final}: exists but is not a valid trial ({e}); move it aside") from None
                    summary.skipped.append(tid)
                    bar.update()
                else:
                    todo.append((spec, tid))
            if pool is None:
                for spec, tid in todo:
                    done(tid, capture_trial(rig, spec, raw_root, tid))
                    bar.update()
            else:
                pending: dict[Future, str] = {pool.submit(_worker_capture, spec, raw_root, tid): tid
                                              for spec, tid in todo}
                while pending:
                    finished, _ = wait(pending, return_when=FIRST_EXCEPTION)
                    for f in finished:
                        done(pending.pop(f), f.result())  # re-raises a worker's error
                        bar.update()
            bar.close()
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)  # running trials finish and commit
    write_manifest(raw_root, manifest, {"size": size, "rig": {"name": rig.name, "type": rig.rig_type,
                                                              "signature": signature}})
    summary.seconds = time.perf_counter() - t0
    return summary
