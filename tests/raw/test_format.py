import json

import numpy as np
import pytest

from diffusivegrain.raw import RawFormatError, RawTrial, TrialWriter, iter_trials
from diffusivegrain.rig import DepthFrame, top_down_calibration


def write_trial(root, tid="manipulator-0000-0123abcd", n=3):
    cal = top_down_calibration(width=64, height=48)
    with TrialWriter(root / "manipulator", tid) as w:
        w.set_calibration(cal)
        for i in range(n):
            w.add_frame(DepthFrame(np.full((48, 64), 600 + i, np.uint16), float(i), i), step=i - 1,
                        phase="initial" if i == 0 else "after")
        for i in range(n - 1):
            w.add_step({"step": i, "action": "both", "legs": ["LF", "RF"], "gantry_xy_mm": [300.0, 200.0],
                        "orientation_deg": 0.0, "frame_before": i, "frame_after": i + 1, "frames_during": [],
                        "t_start": float(i), "t_end": float(i + 1), "events": []})
        return w.commit({"protocol": "manipulator", "index": 0, "seed": 0, "spec_hash": "0123abcd0123abcd",
                         "kind": "manipulator", "slope_deg": 20.0, "setup": {},
                         "rig": {"name": "t", "type": "sim", "versions": {}}, "software": {}})


def test_round_trip(tmp_path):
    path = write_trial(tmp_path)
    t = RawTrial(path)
    assert t.meta["n_frames"] == 3 and t.frame(2)[0, 0] == 602
    assert [x.trial_id for x in iter_trials(tmp_path)] == ["manipulator-0000-0123abcd"]
    assert not any(p.name.startswith(".tmp") for p in (tmp_path / "manipulator").iterdir())


def test_corrupt_png_is_named(tmp_path):
    path = write_trial(tmp_path)
    f = path / "frames" / "000001.png"
    f.write_bytes(f.read_bytes()[:40])
    with pytest.raises(RawFormatError, match="000001.png"):
        RawTrial(path).frame(1)


def test_bad_step_record_names_the_field(tmp_path):
    path = write_trial(tmp_path)
    lines = (path / "steps.jsonl").read_text().splitlines()
    rec = json.loads(lines[0])
    rec["action"] = "moonwalk"
    (path / "steps.jsonl").write_text("\n".join([json.dumps(rec)] + lines[1:]) + "\n")
    with pytest.raises(RawFormatError, match="field 'action'"):
        RawTrial(path)


def test_refuses_to_overwrite_a_captured_trial(tmp_path):
    write_trial(tmp_path)
    with pytest.raises(FileExistsError):
        TrialWriter(tmp_path / "manipulator", "manipulator-0000-0123abcd")


def test_frame_with_wrong_resolution_is_rejected(tmp_path):
    with TrialWriter(tmp_path / "robot", "robot-0000-00000000") as w:
        w.set_calibration(top_down_calibration(width=64, height=48))
        with pytest.raises(RawFormatError, match="64x48"):
            w.add_frame(DepthFrame(np.zeros((10, 10), np.uint16), 0.0, 0), -1, "initial")


def test_the_compiled_validator_agrees_with_jsonschema(tmp_path):
    """Records pass a compiled validator first; it must accept exactly what jsonschema accepts."""
    import copy

    import fastjsonschema

    from diffusivegrain.raw.format import _fast_validator, _validator

    path = write_trial(tmp_path)
    records = {"trial": json.loads((path / "trial.json").read_text()),
               "calibration": json.loads((path / "calibration.json").read_text()),
               "frame": json.loads((path / "frames.jsonl").read_text().splitlines()[1]),
               "step": json.loads((path / "steps.jsonl").read_text().splitlines()[0])}

    def fast_ok(kind, rec):
        try:
            _fast_validator(kind)(rec)
            return True
        except fastjsonschema.JsonSchemaException:
            return False

    n_bad = 0
    for kind, rec in records.items():
        assert fast_ok(kind, rec) and _validator(kind).is_valid(rec), kind
        for key in rec:
            for bad in (None, "x", -1, -1.5, [], {}, 10**9):
                mutated = copy.deepcopy(rec)
                mutated[key] = bad
                ref = _validator(kind).is_valid(mutated)
                assert fast_ok(kind, mutated) == ref, (kind, key, bad)
                n_bad += not ref
            missing = {k: v for k, v in rec.items() if k != key}
            assert fast_ok(kind, missing) == _validator(kind).is_valid(missing), (kind, "without", key)
    assert n_bad > 100  # the mutations do break records
