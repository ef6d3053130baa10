"""Read and check raw trials. Every error names the trial folder and the file or field."""
from __future__ import annotations

import hashlib
import json
import math
from functools import cached_property
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from ..geometry import MANIPULATOR_LEG_GROUPS, ROBOT_ACTIONS
from ..rig.calibration import CameraCalibration
from .format import (
    CALIBRATION_FILE, FRAMES_FILE, GROUND_TRUTH_FILE, MANIFEST_FILE, STEPS_FILE, TRIAL_FILE, RawFormatError,
    frame_name, validate_record,
)


def _read_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise RawFormatError(f"{path}: missing") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise RawFormatError(f"{path}: not valid JSON ({e})") from None


def _read_jsonl(path: Path) -> list[dict]:
    if not path.exists():
        raise RawFormatError(f"{path}: missing")
    rows = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        if line.strip():
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError as e:
                raise RawFormatError(f"{path}:{n}: not valid JSON ({e})") from None
    return rows


def _non_finite(value, path: str = ""):
    """The first field holding NaN or infinity, as ``(path, value)``; None if every number is finite."""
    if isinstance(value, float) and not math.isfinite(value):
        return path or "<root>", value
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else ()
    for k, v in items:
        hit = _non_finite(v, f"{path}/{k}" if path else str(k))
        if hit:
            return hit
    return None


def _check(kind: str, record: dict, where: str) -> None:
    """Schema, then finite numbers (JSON readers accept NaN, the schema's bounds do not see it)."""
    validate_record(kind, record, where)
    hit = _non_finite(record)
    if hit:
        raise RawFormatError(f"{where}: field '{hit[0]}' is {hit[1]}, not a finite number")


class RawTrial:
    """A complete trial folder. Construction checks trial.json, calibration and the index files."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if self.path.name.startswith("."):
            raise RawFormatError(f"{self.path}: hidden folder is an incomplete or temporary trial")
        if not (self.path / TRIAL_FILE).exists():
            raise RawFormatError(f"{self.path}: no {TRIAL_FILE}, the trial is incomplete")
        self.meta = _read_json(self.path / TRIAL_FILE)
        _check("trial", self.meta, f"{self.path / TRIAL_FILE}")
        cal = _read_json(self.path / CALIBRATION_FILE)
        _check("calibration", cal, f"{self.path / CALIBRATION_FILE}")
        self.calibration = CameraCalibration.from_dict(cal)
        self.frames = _read_jsonl(self.path / FRAMES_FILE)
        for k, f in enumerate(self.frames):
            where = f"{self.path / FRAMES_FILE} line {k + 1}"
            _check("frame", f, where)
            if f["index"] != k or f["file"] != frame_name(k):
                raise RawFormatError(f"{where}: field 'index' is {f['index']} with file {f['file']!r}; "
                                     f"line {k + 1} must be frame {k}, {frame_name(k)!r}")
        self.steps = _read_jsonl(self.path / STEPS_FILE)
        for k, s in enumerate(self.steps):
            _check("step", s, f"{self.path / STEPS_FILE} step {s.get('step')}")
        if len(self.frames) != self.meta["n_frames"] or len(self.steps) != self.meta["n_steps"]:
            raise RawFormatError(
                f"{self.path}: trial.json says {self.meta['n_frames']} frames / {self.meta['n_steps']} steps, "
                f"index files hold {len(self.frames)} / {len(self.steps)}"
            )
        self._check_steps()

    def _check_steps(self) -> None:
        """Steps numbered 0, 1, ... in order, frames moving forward in time, actions the trial's."""
        kind, labels = self.meta["kind"], self.meta.get("labels") or {}
        actions = ROBOT_ACTIONS if kind == "robot" else MANIPULATOR_LEG_GROUPS
        label = labels.get("action", labels.get("legs"))
        for k, s in enumerate(self.steps):
            where = f"{self.path / STEPS_FILE} step {s['step']}"
            if s["step"] != k:
                raise RawFormatError(f"{self.path / STEPS_FILE} line {k + 1}: field 'step' is {s['step']}, expected {k} "
                                     "(steps are numbered 0, 1, ... without repeats)")
            if s["action"] not in actions:
                raise RawFormatError(f"{where}: field 'action' is {s['action']!r}, not a {kind} action "
                                     f"{list(actions)} (trial.json kind {kind!r})")
            if label is not None and s["action"] != label:
                raise RawFormatError(f"{where}: field 'action' is {s['action']!r}, trial.json labels say {label!r}")
            chain = [s["frame_before"], *s["frames_during"], s["frame_after"]]
            for key, f in (("frame_before", s["frame_before"]), ("frame_after", s["frame_after"])):
                if f >= len(self.frames):
                    raise RawFormatError(f"{where}: field '{key}' is {f}, {FRAMES_FILE} has no such frame")
            if any(b <= a for a, b in zip(chain[:-1], chain[1:])):
                raise RawFormatError(f"{where}: fields 'frame_before', 'frames_during', 'frame_after' are {chain}; "
                                     "frames must move forward in time")
            times = [self.frames[f]["timestamp"] for f in (s["frame_before"], s["frame_after"])]
            if times[1] <= times[0]:
                raise RawFormatError(f"{where}: frame_after {s['frame_after']} is timestamped {times[1]}, not after "
                                     f"frame_before {s['frame_before']} ({times[0]})")

    @property
    def trial_id(self) -> str:
        return self.meta["trial_id"]

    @property
    def protocol(self) -> str:
        return self.meta["protocol"]

    def frame_path(self, index: int) -> Path:
        return self.path / self.frames[index]["file"]

    def read_frame_bytes(self, index: int) -> bytes:
        p = self.frame_path(index)
        try:
            return p.read_bytes()
        except FileNotFoundError:
            raise RawFormatError(f"{p}: frame {index} is missing") from None

    def decode_frame(self, data: bytes, index: int, verify: bool = True) -> np.ndarray:
        p = self.frame_path(index)
        if not data:
            raise RawFormatError(f"{p}: frame {index} is empty (0 bytes; corrupt or truncated)")
        if verify and hashlib.sha256(data).hexdigest() != self.frames[index]["sha256"]:
            raise RawFormatError(f"{p}: checksum does not match {FRAMES_FILE} (corrupt or truncated)")
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise RawFormatError(f"{p}: not a decodable PNG (corrupt or truncated)")
        if img.dtype != np.uint16 or img.ndim != 2:
            raise RawFormatError(f"{p}: expected 16-bit single-channel depth, got {img.dtype} {img.shape}")
        expect = (self.calibration.height, self.calibration.width)
        if img.shape != expect:
            raise RawFormatError(
                f"{p}: resolution {img.shape[1]}x{img.shape[0]} does not match calibration "
                f"{expect[1]}x{expect[0]}"
            )
        return img

    def frame(self, index: int, verify: bool = True) -> np.ndarray:
        """(H, W) uint16 depth in units of ``calibration.depth_scale_m``."""
        return self.decode_frame(self.read_frame_bytes(index), index, verify)

    def depth_mm(self, index: int) -> np.ndarray:
        return self.frame(index).astype(np.float32) * (self.calibration.depth_scale_m * 1000.0)

    @cached_property
    def ground_truth(self) -> list[dict]:
        """Simulator poses per frame, for checking only. Empty for real-rig trials."""
        p = self.path / GROUND_TRUTH_FILE
        return _read_jsonl(p) if p.exists() else []


def iter_trials(raw_root: str | Path, protocol: str | None = None) -> Iterator[RawTrial]:
    """Complete trials under ``raw_root`` (optionally one protocol), in sorted order."""
    root = Path(raw_root)
    dirs = [root / protocol] if protocol else sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))
    for d in dirs:
        if not d.exists():
            continue
        for t in sorted(d.iterdir()):
            if t.is_dir() and not t.name.startswith(".") and (t / TRIAL_FILE).exists():
                yield RawTrial(t)


def load_manifest(raw_root: str | Path) -> dict:
    """The trial plan of the last capture run: ``{"protocols": {name: [trial_id, ...]}, ...}``."""
    return _read_json(Path(raw_root) / MANIFEST_FILE)
