"""Interrupted and repeated conversions: no temp file survives SIGTERM, stale ones are removed
with a message, pool workers die with a killed parent, empty frames are named, and wall-clock
times in trial.json change nothing that is stored."""
from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
import yaml

from diffusivegrain.datasets import ConvertConfig, ConvertError, convert_dataset
from diffusivegrain.datasets.h5io import HEIGHT_STEP_MM, encode_heights

REPO = Path(__file__).resolve().parents[2]


def _params(tmp_path: Path, raw: Path, workers: int) -> Path:
    params = {
        "size": "smoke", "sizes": {"smoke": {}, "default": {}, "paper": {}},
        "capture": {"raw_dir": str(raw)},
        "convert": {"out_dir": str(tmp_path / "p"), "resolution": 200, "workers": workers,
                    "datasets": ["manipulator", "robot", "experiment"]},
    }
    pf = tmp_path / "params.yaml"
    pf.write_text(yaml.safe_dump(params))
    return pf


def _start(pf: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(REPO / "src"), "OMP_NUM_THREADS": "1"}
    return subprocess.Popen([sys.executable, str(REPO / "pipeline" / "convert.py"), "--params", str(pf), "--no-track"],
                            env=env, cwd=pf.parent, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _wait_for(cond, timeout: float = 60.0) -> None:
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            raise AssertionError("timed out")
        time.sleep(0.02)


@pytest.mark.parametrize("sig, workers", [(signal.SIGTERM, 1), (signal.SIGINT, 1), (signal.SIGTERM, 2)])
def test_signal_removes_temp_file(raw_root, tmp_path, sig, workers):
    out = tmp_path / "p"
    proc = _start(_params(tmp_path, raw_root, workers=workers))
    _wait_for(lambda: any(out.glob(".*.h5.tmp")) or proc.poll() is not None)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(sig)
    proc.wait(timeout=30)
    assert proc.returncode != 0
    assert not list(out.glob(".*tmp")), list(out.iterdir())


def test_stale_temp_removed_with_message(raw_root, cfg, tmp_path, capsys):
    stale = tmp_path / ".robot.h5.tmp"
    stale.write_bytes(b"\0" * 1000)
    convert_dataset(raw_root, tmp_path / "robot.h5", "robot", cfg)
    assert not stale.exists() and (tmp_path / "robot.h5").exists()
    assert f"removed stale temp file {stale}" in capsys.readouterr().err


def test_workers_die_with_killed_parent(raw_root, tmp_path):
    proc = _start(_params(tmp_path, raw_root, workers=2))
    parent = psutil.Process(proc.pid)
    _wait_for(lambda: len(parent.children()) >= 2 or proc.poll() is not None)
    children = parent.children()
    assert len(children) >= 2, proc.communicate()
    proc.kill()
    proc.wait()
    gone, alive = psutil.wait_procs(children, timeout=10.0)
    assert not alive, [p.pid for p in alive]


def test_zero_byte_frame_named_and_skippable(raw_copy, cfg, tmp_path):
    trial = sorted(p for p in (raw_copy / "robot").iterdir() if not p.name.startswith("."))[0]
    rows = [json.loads(line) for line in (trial / "frames.jsonl").read_text().splitlines()]
    (trial / rows[1]["file"]).write_bytes(b"")
    rows[1]["sha256"] = hashlib.sha256(b"").hexdigest()  # a matching checksum
    (trial / "frames.jsonl").write_text("".join(json.dumps(r, sort_keys=True) + "\n" for r in rows))
    with pytest.raises(ConvertError, match=r"frames/000001\.png: frame 1 is empty \(0 bytes"):
        convert_dataset(raw_copy, tmp_path / "robot.h5", "robot", cfg)
    assert not (tmp_path / "robot.h5").exists() and not list(tmp_path.glob(".*tmp"))
    r = convert_dataset(raw_copy, tmp_path / "robot.h5", "robot", ConvertConfig(**{**cfg.__dict__, "skip_bad": True}))
    assert [s["trial_id"] for s in r.skipped] == [trial.name]


def test_wall_clock_times_change_nothing_stored(raw_copy, cfg, converted, tmp_path):
    out, _ = converted
    for t in (raw_copy / "robot").iterdir():
        meta = json.loads((t / "trial.json").read_text())
        meta["created_utc"], meta["completed_utc"] = "2031-01-01T00:00:00.000+00:00", "2031-01-01T00:10:00.000+00:00"
        (t / "trial.json").write_text(json.dumps(meta, indent=2))
    convert_dataset(raw_copy, tmp_path / "robot.h5", "robot", cfg)
    assert (tmp_path / "robot.h5").read_bytes() == (out / "robot.h5").read_bytes()


def test_height_storage_round_trip_within_a_tenth_mm():
    rng = np.random.default_rng(0)
    mm = rng.uniform(-60.0, 260.0, (64, 64)).astype(np.float32)
    back = encode_heights(mm).astype(np.float32) * np.float32(HEIGHT_STEP_MM)
    assert np.abs(back - mm).max() <= 0.05 + 1e-4
    with pytest.raises(ValueError, match="finite"):
        encode_heights(np.array([np.nan], np.float32))
    with pytest.raises(ValueError, match="within"):
        encode_heights(np.array([5000.0], np.float32))
