"""Every bad input names the trial and file, exits non-zero and leaves no .h5 behind."""
from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from diffusivegrain.datasets import ConvertConfig, ConvertError, convert_dataset


def _trial(raw: Path, proto: str = "robot") -> Path:
    return sorted(p for p in (raw / proto).iterdir() if not p.name.startswith("."))[0]


def _replace_frame(trial: Path, index: int, data: bytes, fix_sha: bool = True) -> Path:
    rows = [json.loads(l) for l in (trial / "frames.jsonl").read_text().splitlines()]
    f = trial / rows[index]["file"]
    f.write_bytes(data)
    if fix_sha:
        rows[index]["sha256"] = hashlib.sha256(data).hexdigest()
        (trial / "frames.jsonl").write_text("".join(json.dumps(r, sort_keys=True) + "\n" for r in rows))
    return f


def _png(a: np.ndarray) -> bytes:
    return cv2.imencode(".png", a)[1].tobytes()


def _truncated(t):
    f = t / "frames" / "000001.png"
    return _replace_frame(t, 1, f.read_bytes()[:200], fix_sha=False), "corrupt or truncated"


def _corrupt(t):
    f = t / "frames" / "000001.png"
    b = bytearray(f.read_bytes())
    b[60:400] = bytes(340)
    return _replace_frame(t, 1, bytes(b)), "not a decodable PNG"


def _missing_frame(t):
    f = t / "frames" / "000002.png"
    f.unlink()
    return f, "missing"


def _resolution(t):
    return _replace_frame(t, 1, _png(np.full((240, 424), 600, np.uint16))), "resolution"


def _no_calibration(t):
    f = t / "calibration.json"
    f.unlink()
    return f, "missing"


def _incomplete(t):
    f = t / "trial.json"
    f.unlink()
    return f, "incomplete"


def _gone(t):
    shutil.rmtree(t)
    return t, "incomplete"


def _zero(t):
    return _replace_frame(t, 0, _png(np.zeros((480, 848), np.uint16))), "all zero"


CASES = [_truncated, _corrupt, _missing_frame, _resolution, _no_calibration, _incomplete, _gone, _zero]


@pytest.mark.parametrize("breaker", CASES, ids=[c.__name__.strip("_") for c in CASES])
def test_bad_input_fails_cleanly(raw_copy, cfg, tmp_path, breaker):
    t = _trial(raw_copy)
    where, what = breaker(t)
    out = tmp_path / "out" / "robot.h5"
    with pytest.raises(ConvertError) as e:
        convert_dataset(raw_copy, out, "robot", cfg)
    msg = str(e.value)
    assert t.name in msg and what in msg, msg
    assert where.name in msg or where == t, msg
    assert not out.exists()
    assert not list(out.parent.glob("*")) if out.parent.exists() else True


def test_skip_bad_writes_report(raw_copy, cfg, tmp_path):
    t = _trial(raw_copy)
    _zero(t)
    c = ConvertConfig(**{**cfg.__dict__, "skip_bad": True})
    r = convert_dataset(raw_copy, tmp_path / "robot.h5", "robot", c)
    assert [s["trial_id"] for s in r.skipped] == [t.name]
    assert "all zero" in r.skipped[0]["reason"]
    assert r.n_trials == 2 and (tmp_path / "robot.h5").exists()


def test_pipeline_exit_code_and_report(raw_copy, tmp_path, monkeypatch):
    """pipeline/convert.py: non-zero exit on a bad trial; --skip-bad writes the report."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("pconvert", Path(__file__).parents[2] / "pipeline" / "convert.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    _truncated(_trial(raw_copy))
    monkeypatch.chdir(tmp_path)  # the report goes to reports/<size>/
    params = {
        "size": "smoke", "sizes": {"smoke": {}, "default": {}, "paper": {}},
        "capture": {"raw_dir": str(raw_copy)},
        "convert": {"out_dir": str(tmp_path / "p"), "resolution": 32, "workers": 1,
                    "datasets": ["robot"]},
    }
    pf = tmp_path / "params.yaml"
    pf.write_text(yaml.safe_dump(params))
    assert mod.main(["--params", str(pf), "--no-track"]) == 2
    assert not (tmp_path / "p" / "robot.h5").exists()
    assert mod.main(["--params", str(pf), "--no-track", "--skip-bad"]) == 0
    rep = json.loads((tmp_path / "reports" / "smoke" / "convert_report.json").read_text())
    assert len(rep["datasets"]["robot"]["skipped"]) == 1
