"""Every bad raw input is refused by the reader with the file and the field, and changes nothing."""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from diffusivegrain.raw import RawFormatError, RawTrial

from .test_format import write_trial


def _rows(p: Path) -> list[dict]:
    return [json.loads(line) for line in p.read_text().splitlines()]


def _write_rows(p: Path, rows: list[dict]) -> None:
    p.write_text("".join(json.dumps(r, sort_keys=True) + "\n" for r in rows))


def _edit_json(p: Path, **fields) -> None:
    p.write_text(json.dumps({**json.loads(p.read_text()), **fields}, sort_keys=True))


def _edit_row(p: Path, i: int, **fields) -> None:
    rows = _rows(p)
    rows[i].update(fields)
    _write_rows(p, rows)


def _digests(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def _nan_fx(t):
    _edit_json(t / "calibration.json", fx=float("nan"))
    return "calibration.json", "field 'fx' is nan, not a finite number"


def _nan_depth_scale(t):
    _edit_json(t / "calibration.json", depth_scale_m=float("nan"))
    return "calibration.json", "field 'depth_scale_m' is nan"


def _nan_distortion(t):
    _edit_json(t / "calibration.json", distortion=[0.0, float("nan"), 0.0, 0.0, 0.0])
    return "calibration.json", "field 'distortion/1' is nan"


def _nan_slope(t):
    _edit_json(t / "trial.json", slope_deg=float("nan"))
    return "trial.json", "field 'slope_deg' is nan"


def _inf_timestamp(t):
    _edit_row(t / "frames.jsonl", 1, timestamp=float("inf"))
    return "frames.jsonl line 2", "field 'timestamp' is inf"


def _robot_action_in_manipulator_trial(t):
    _edit_row(t / "steps.jsonl", 1, action="AF")
    return "steps.jsonl step 1", "field 'action' is 'AF', not a manipulator action"


def _action_against_labels(t):
    _edit_json(t / "trial.json", labels={"legs": "left"})
    return "steps.jsonl step 0", "field 'action' is 'both', trial.json labels say 'left'"


def _duplicated_step(t):
    rows = _rows(t / "steps.jsonl")
    _write_rows(t / "steps.jsonl", rows + [rows[-1]])
    _edit_json(t / "trial.json", n_steps=len(rows) + 1)
    return "steps.jsonl line 3", "field 'step' is 1, expected 2"


def _time_backwards(t):
    _edit_row(t / "steps.jsonl", 1, frame_before=2, frame_after=1)
    return "steps.jsonl step 1", "are [2, 1]; frames must move forward in time"


def _timestamp_backwards(t):
    _edit_row(t / "frames.jsonl", 2, timestamp=0.5)
    return "steps.jsonl step 1", "frame_after 2 is timestamped 0.5, not after frame_before 1"


def _wrong_frame_index(t):
    _edit_row(t / "frames.jsonl", 1, index=2)
    return "frames.jsonl line 2", "field 'index' is 2"


def _frame_out_of_range(t):
    _edit_row(t / "steps.jsonl", 1, frame_after=9)
    return "steps.jsonl step 1", "field 'frame_after' is 9, frames.jsonl has no such frame"


CASES = [_nan_fx, _nan_depth_scale, _nan_distortion, _nan_slope, _inf_timestamp,
         _robot_action_in_manipulator_trial, _action_against_labels, _duplicated_step, _time_backwards,
         _timestamp_backwards, _wrong_frame_index, _frame_out_of_range]


@pytest.mark.parametrize("breaker", CASES, ids=[c.__name__.strip("_") for c in CASES])
def test_bad_records_name_the_file_and_field(tmp_path, breaker):
    t = write_trial(tmp_path, n=3)
    assert RawTrial(t).steps  # valid before
    where, what = breaker(t)
    before = _digests(tmp_path)
    with pytest.raises(RawFormatError) as e:
        RawTrial(t)
    msg = str(e.value)
    assert str(t / where.split(" ")[0]) in msg and where in msg and what in msg, msg
    assert _digests(tmp_path) == before  # reading changes nothing


def test_a_zero_byte_frame_is_named(tmp_path):
    t = write_trial(tmp_path, n=3)
    f = t / "frames" / "000001.png"
    f.write_bytes(b"")
    _edit_row(t / "frames.jsonl", 1, sha256=hashlib.sha256(b"").hexdigest())  # a checksum that matches
    with pytest.raises(RawFormatError, match=r"000001\.png: frame 1 is empty \(0 bytes"):
        RawTrial(t).frame(1)
