"""Write one raw trial so that it becomes visible only when complete.

Frames go into a hidden temp folder beside the final one; :meth:`TrialWriter.commit` writes the
index files, then ``trial.json`` last, fsyncs everything and renames the folder into place. A trial
that is aborted (fault, Ctrl-C, exception) is moved to ``<root>/.incomplete/`` with the reason, so
nothing captured is lost and nothing incomplete is ever taken for complete. A killed process leaves
only a hidden ``.tmp-*`` folder, which readers ignore and the next capture moves aside.
"""
from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import shutil
import time
from pathlib import Path
from typing import Any, Callable

import cv2
import numpy as np

from ..rig.base import DepthFrame, utc_stamp
from ..rig.calibration import CameraCalibration
from ..utils.atomic import fsync_dir
from .format import (
    CALIBRATION_FILE, FRAMES_FILE, GROUND_TRUTH_FILE, INCOMPLETE_DIR, RAW_SCHEMA_VERSION, STEPS_FILE,
    TRIAL_FILE, RawFormatError, frame_name, validate_record,
)

# Lossless at any setting. On noisy depth, the SUB filter with Huffman-only coding is about twice as
# fast as zlib level 1 with adaptive filters, at the same size (benchmarks/bench_depth_png.py).
PNG_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_SUB,
              cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY]


def utc_now() -> str:
    return utc_stamp(time.time())


def encode_depth_png(depth: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", depth, PNG_PARAMS)
    if not ok:
        raise RawFormatError("PNG encoding failed")
    return buf.tobytes()


class TrialWriter:
    """Usage::

        with TrialWriter(root / protocol, trial_id) as w:
            w.set_calibration(calib)
            i0 = w.add_frame(frame, step=-1, phase="initial")
            ...
            w.add_step({...})
            w.commit(trial_meta)
    """

    def __init__(self, protocol_dir: str | os.PathLike, trial_id: str, clock: Callable[[], str] = utc_now):
        self.protocol_dir = Path(protocol_dir)
        self.trial_id = trial_id
        self.final_dir = self.protocol_dir / trial_id
        self.tmp_dir = self.protocol_dir / f".tmp-{trial_id}"
        if self.final_dir.exists():
            raise FileExistsError(f"trial {self.final_dir} already exists; refusing to overwrite captured data")
        if self.tmp_dir.exists():
            quarantine(self.tmp_dir, self.protocol_dir.parent, "left over from an interrupted capture")
        (self.tmp_dir / "frames").mkdir(parents=True)
        self.clock = clock  # the rig's (Rig.utc_now): a simulated rig stamps simulated time
        self.created_utc = clock()
        self.frames: list[dict] = []
        self.steps: list[dict] = []
        self.ground_truth: list[dict] = []
        self.calibration: CameraCalibration | None = None
        self.shape: tuple[int, int] | None = None
        self._done = False

    # --- recording -----------------------------------------------------------------------
    def set_calibration(self, calib: CameraCalibration) -> None:
        self.calibration = calib
        self._write_json(CALIBRATION_FILE, calib.to_dict())

    def add_frame(self, frame: DepthFrame, step: int, phase: str, ground_truth: dict | None = None) -> int:
        if self.calibration is None:
            raise RawFormatError(f"{self.tmp_dir}: set_calibration() must come before frames")
        shape = frame.depth.shape
        if shape != (self.calibration.height, self.calibration.width):
            raise RawFormatError(
                f"{self.tmp_dir}: frame {len(self.frames)} is {shape[1]}x{shape[0]}, calibration says "
                f"{self.calibration.width}x{self.calibration.height}"
            )
        index = len(self.frames)
        data = encode_depth_png(frame.depth)
        name = frame_name(index)
        (self.tmp_dir / name).write_bytes(data)
        self.frames.append({
            "index": index, "file": name, "timestamp": float(frame.timestamp), "step": int(step),
            "phase": phase, "sha256": hashlib.sha256(data).hexdigest(),
        })
        if ground_truth is not None:
            self.ground_truth.append({"frame": index, **ground_truth})
        return index

    def add_step(self, record: dict[str, Any]) -> None:
        validate_record("step", record, f"{self.tmp_dir}/{STEPS_FILE} step {record.get('step')}")
        self.steps.append(record)

    # --- finishing -----------------------------------------------------------------------
    def commit(self, meta: dict[str, Any]) -> Path:
        """Write index files and trial.json, fsync, rename into place. Returns the final folder."""
        if self.calibration is None or not self.frames:
            raise RawFormatError(f"{self.tmp_dir}: a trial needs a calibration and at least one frame")
        trial = {
            **meta,
            "schema_version": RAW_SCHEMA_VERSION,
            "trial_id": self.trial_id,
            "created_utc": self.created_utc,
            "completed_utc": self.clock(),
            "n_frames": len(self.frames),
            "n_steps": len(self.steps),
            "complete": True,
            "frame_encoding": {"format": "png", "dtype": "uint16", "unit_m": self.calibration.depth_scale_m},
        }
        validate_record("trial", trial, f"{self.tmp_dir}/{TRIAL_FILE}")
        self._write_jsonl(FRAMES_FILE, self.frames)
        self._write_jsonl(STEPS_FILE, self.steps)
        if self.ground_truth:
            self._write_jsonl(GROUND_TRUTH_FILE, self.ground_truth)
        self._write_json(TRIAL_FILE, trial)
        for p in self.tmp_dir.rglob("*"):
            if p.is_file():
                with open(p, "rb") as f:
                    os.fsync(f.fileno())
        fsync_dir(self.tmp_dir / "frames")
        fsync_dir(self.tmp_dir)
        os.rename(self.tmp_dir, self.final_dir)
        fsync_dir(self.protocol_dir)
        self._done = True
        return self.final_dir

    def abort(self, reason: str) -> Path | None:
        """Keep what was captured as an incomplete trial that no reader takes for complete."""
        if self._done or not self.tmp_dir.exists():
            return None
        self._write_jsonl(FRAMES_FILE, self.frames)
        self._write_jsonl(STEPS_FILE, self.steps)
        self._done = True
        return quarantine(self.tmp_dir, self.protocol_dir.parent, reason)

    def __enter__(self) -> "TrialWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if not self._done:
            self.abort(f"{exc_type.__name__}: {exc}" if exc_type else "closed without commit")

    # --- helpers -------------------------------------------------------------------------
    def _write_json(self, name: str, obj) -> None:
        (self.tmp_dir / name).write_text(json.dumps(obj, indent=2, sort_keys=True) + "\n")

    def _write_jsonl(self, name: str, rows: list[dict]) -> None:
        (self.tmp_dir / name).write_text("".join(json.dumps(r, sort_keys=True) + "\n" for r in rows))


def quarantine(folder: Path, raw_root: Path, reason: str) -> Path:
    """Move an unfinished trial folder to ``<raw_root>/.incomplete/`` and record why."""
    dest_root = raw_root / INCOMPLETE_DIR
    dest_root.mkdir(parents=True, exist_ok=True)
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%S%f")
    name = folder.name.removeprefix(".tmp-")
    dest = dest_root / f"{name}-{stamp}"
    shutil.move(str(folder), dest)
    (dest / "INCOMPLETE.txt").write_text(reason + "\n")
    return dest
