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


def _zero_bytes(t):
    return _replace_frame(t, 1, b""), "frame 1 is empty (0 bytes"


def _nan_depth_scale(t):
    f = t / "calibration.json"
    f.write_text(json.dumps({**json.loads(f.read_text()), "depth_scale_m": float("nan")}))
    return f, "field 'depth_scale_m' is nan, not a finite number"


def _duplicated_step(t):
    f = t / "steps.jsonl"
    lines = f.read_text().splitlines(keepends=True)
    f.write_text("".join(lines + lines[-1:]))
    meta = json.loads((t / "trial.json").read_text())
    (t / "trial.json").write_text(json.dumps({**meta, "n_steps": len(lines) + 1}))
    return f, f"field 'step' is {len(lines) - 1}, expected {len(lines)}"


CASES = [_truncated, _corrupt, _missing_frame, _resolution, _no_calibration, _incomplete, _gone, _zero,
         _zero_bytes, _nan_depth_scale, _duplicated_step]


def _digests(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("breaker", CASES, ids=[c.__name__.strip("_") for c in CASES])
def test_bad_input_fails_cleanly(raw_copy, cfg, converted, tmp_path, breaker):
    """Names the trial, file and field; the raw data and the previous good output are unchanged."""
    t = _trial(raw_copy)
    where, what = breaker(t)
    out = tmp_path / "out" / "robot.h5"
    out.parent.mkdir()
    shutil.copyfile(converted[0] / "robot.h5", out)  # the good result of an earlier run
    before = _digests(tmp_path)
    with pytest.raises(ConvertError) as e:
        convert_dataset(raw_copy, out, "robot", cfg)
    msg = str(e.value)
    assert t.name in msg and what in msg, msg
    assert where.name in msg or where == t, msg
    assert _digests(tmp_path) == before  # no .tmp left, nothing good lost or changed


@pytest.mark.parametrize("breaker, reason", [(_zero, "all zero"), (_zero_bytes, "0 bytes")])
def test_skip_bad_writes_report(raw_copy, cfg, tmp_path, breaker, reason):
    t = _trial(raw_copy)
    breaker(t)
    c = ConvertConfig(**{**cfg.__dict__, "skip_bad": True})
    r = convert_dataset(raw_copy, tmp_path / "robot.h5", "robot", c)
    assert [s["trial_id"] for s in r.skipped] == [t.name]
    assert reason in r.skipped[0]["reason"]
    assert r.n_trials == 2 and (tmp_path / "robot.h5").exists()


def _truncate_h5(p: Path) -> str:
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
    return "not a readable HDF5 file"


def _corrupt_h5(p: Path, name: str = "frames/height") -> str:
    """Overwrite the chunks of dataset ``name``: the file opens, the dataset does not read."""
    import h5py

    with h5py.File(p, "r") as f:
        ds = f[name]
        spans = [(ds.id.get_chunk_info(i).byte_offset, ds.id.get_chunk_info(i).size)
                 for i in range(ds.id.get_num_chunks())]
    b = bytearray(p.read_bytes())
    for off, n in spans:  # garbage (not all 0xff: Fletcher-32 of 0xffff words is 0xffffffff, itself all 0xff)
        b[off:off + n] = bytes((7 * i + 3) & 0xFF for i in range(n))
    p.write_bytes(bytes(b))
    return f"dataset '{name}'"


def _corrupt_poses(p: Path) -> str:
    return _corrupt_h5(p, "frames/robot")


def _corrupt_action_ids(p: Path) -> str:
    return _corrupt_h5(p, "samples/action_id")


@pytest.mark.parametrize("damage", [_truncate_h5, _corrupt_h5, _corrupt_poses, _corrupt_action_ids])
def test_damaged_hdf5_names_file_dataset_and_fix(converted, tmp_path, damage):
    """What training (DepthActionDataset) and augment read: H5ReadError, never a bare h5py OSError."""
    from diffusivegrain.datasets import DepthActionDataset
    from diffusivegrain.datasets.augment import AugmentConfig, augment_file
    from diffusivegrain.datasets.h5io import H5ReadError

    from diffusivegrain.training.pose_data import PoseDataset

    p = tmp_path / "robot.h5"
    shutil.copyfile(converted[0] / "robot.h5", p)
    what = damage(p)
    readers = {"image dataset": lambda: DepthActionDataset(p, split=None)[0],
               "augment": lambda: augment_file(p, tmp_path / "aug.h5", AugmentConfig()),
               "pose dataset": lambda: PoseDataset(p, split=None, images=False)[0]}
    # each reader of the damaged dataset (the image dataset reads no poses, augment no action ids,
    # the pose dataset without images no heights)
    skip = {_corrupt_h5: "pose dataset", _corrupt_poses: "image dataset", _corrupt_action_ids: "augment"}.get(damage)
    for read in (r for name, r in readers.items() if name != skip):
        with pytest.raises(H5ReadError) as e:
            read()
        msg = str(e.value)
        assert str(p) in msg and what in msg and "rerun convert" in msg, msg
    assert not (tmp_path / "aug.h5").exists() and not list(tmp_path.glob(".*.tmp"))


def test_every_dataset_of_a_converted_file_is_checksummed(converted):
    """Labels, indices, trials and splits too: damaged bytes anywhere fail to read, never pass as numbers."""
    import h5py

    names = []
    with h5py.File(converted[0] / "robot.h5", "r") as f:
        f.visititems(lambda name, obj: names.append(name) if isinstance(obj, h5py.Dataset) else None)
        unchecked = [n for n in names if not f[n].fletcher32]
    assert len(names) > 20 and unchecked == []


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
    from diffusivegrain.utils.stage import run_stage

    assert run_stage("convert", mod.main, ["--params", str(pf), "--no-track"]) == 2
    assert not (tmp_path / "p" / "robot.h5").exists()
    assert mod.main(["--params", str(pf), "--no-track", "--skip-bad"]) == 0
    report = tmp_path / "reports" / "smoke" / "convert_report.json"
    rep = json.loads(report.read_text())
    assert len(rep["datasets"]["robot"]["skipped"]) == 1
    # run-specific figures (times, rates) are not in the committed report: a re-run leaves it byte-identical
    assert not {"seconds", "frames_per_s", "timing_s"} & set(rep["datasets"]["robot"])
    first = report.read_bytes()
    assert mod.main(["--params", str(pf), "--no-track", "--skip-bad"]) == 0
    assert report.read_bytes() == first


def test_convert_writes_its_files_together_or_not_at_all(raw_copy, tmp_path, monkeypatch):
    """The manipulator file converts, then a bad robot trial stops the stage: the previous run's
    files and report stay exactly as they were (none of the new ones is put in place)."""
    import importlib.util

    from diffusivegrain.utils.stage import run_stage

    spec = importlib.util.spec_from_file_location("pconvert2", Path(__file__).parents[2] / "pipeline" / "convert.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    monkeypatch.chdir(tmp_path)
    params = {"size": "smoke", "sizes": {"smoke": {}, "default": {}, "paper": {}},
              "capture": {"raw_dir": str(raw_copy)},
              "convert": {"out_dir": str(tmp_path / "p"), "resolution": 32, "workers": 1,
                          "datasets": ["manipulator", "robot"]}}
    pf = tmp_path / "params.yaml"
    pf.write_text(yaml.safe_dump(params))
    assert mod.main(["--params", str(pf), "--no-track"]) == 0
    outputs = [tmp_path / "p" / "manipulator.h5", tmp_path / "p" / "robot.h5",
               tmp_path / "reports" / "smoke" / "convert_report.json"]
    before = {o: o.stat().st_mtime_ns for o in outputs}
    _truncated(_trial(raw_copy))
    assert run_stage("convert", mod.main, ["--params", str(pf), "--no-track"]) == 2
    assert {o: o.stat().st_mtime_ns for o in outputs} == before
    assert sorted(f.name for f in (tmp_path / "p").iterdir()) == ["manipulator.h5", "robot.h5"]  # no temp files


def test_convert_workers_exit_when_convert_is_killed(raw_root, tmp_path):
    """kill -9 of convert: its pool workers exit too (they would otherwise live on as orphans)."""
    import os
    import subprocess
    import sys
    import textwrap
    import time

    pids_file = tmp_path / "pids"
    script = textwrap.dedent(f"""
        import os, signal, threading, time
        from pathlib import Path
        import diffusivegrain.datasets.convert as convert

        def children():
            me = str(os.getpid())
            return [d.name for d in Path("/proc").iterdir() if d.name.isdigit() and
                    (d / "stat").exists() and (d / "stat").read_text().rsplit(")", 1)[1].split()[1] == me]

        def kill_when_the_pool_runs():
            while len(children()) < 2:
                time.sleep(0.01)
            Path({str(pids_file)!r}).write_text(" ".join(children()))
            os.kill(os.getpid(), signal.SIGKILL)

        slow = convert.process_trial
        convert.process_trial = lambda *a, **k: (time.sleep(30), slow(*a, **k))[1]
        threading.Thread(target=kill_when_the_pool_runs, daemon=True).start()
        cfg = convert.ConvertConfig(resolution=32, workers=2)
        convert.convert_dataset({str(raw_root)!r}, {str(tmp_path / "robot.h5")!r}, "robot", cfg)
    """)
    (tmp_path / "main.py").write_text(script)
    with open(tmp_path / "log", "wb") as log:  # a file, not a pipe: run() must not wait for orphans
        p = subprocess.run([sys.executable, str(tmp_path / "main.py")], stdout=log, stderr=log, timeout=120)
    assert p.returncode == -9, (tmp_path / "log").read_text()[-2000:]
    alive = [int(x) for x in pids_file.read_text().split()]
    assert len(alive) >= 2
    deadline = time.monotonic() + 5
    while alive and time.monotonic() < deadline:
        time.sleep(0.1)
        alive = [pid for pid in alive if os.path.exists(f"/proc/{pid}") and
                 open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0] != "Z"]
    assert not alive, f"orphaned convert workers: {alive}"
