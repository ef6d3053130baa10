"""Capture loop: atomic trials, resume, interruption, manifest."""
import json
import subprocess
import sys
import textwrap

import pytest

from diffusivegrain.capture import build_plan, run_capture
from diffusivegrain.capture.protocols import TrialSpec
from diffusivegrain.rig import ActionCommand, ObstacleSpec, TrialSetup
from diffusivegrain.raw import iter_trials, load_manifest
from diffusivegrain.raw.format import INCOMPLETE_DIR
from diffusivegrain.sim import SimConfig, SimRig


def tiny_plan(seed=0):
    capture = {
        "seed": seed, "slope_deg": 20.0,
        "protocols": {
            "manipulator": {"both_legs_per_orientation": 1, "single_leg_per_orientation": 0, "steps": 2,
                            "orientations_deg": [0, 15]},
            "robot": {"af_per_orientation": 1, "other_per_orientation": 0, "steps": 2, "orientations_deg": [0]},
        },
    }
    return build_plan(capture)


@pytest.fixture()
def rig():
    r = SimRig(SimConfig())
    r.connect()
    return r


def test_capture_writes_valid_trials_and_resumes(tmp_path, rig):
    plan = tiny_plan()
    s1 = run_capture(rig, plan, tmp_path, "smoke", progress=False)
    assert len(s1.captured) == 3 and not s1.skipped
    trials = list(iter_trials(tmp_path))
    assert {t.trial_id for t in trials} == set(s1.captured)
    for t in trials:
        assert t.meta["rig"]["type"] == "sim"
        assert len(t.steps) == 2 and t.frame(t.steps[-1]["frame_after"]).shape == (480, 848)
    man = load_manifest(tmp_path)
    assert sorted(sum(man["protocols"].values(), [])) == sorted(s1.captured)
    s2 = run_capture(rig, plan, tmp_path, "smoke", progress=False)
    assert not s2.captured and sorted(s2.skipped) == sorted(s1.captured)


def test_an_interrupted_trial_is_kept_as_incomplete_and_rerun_resumes(tmp_path, rig):
    plan = tiny_plan()
    calls = {"n": 0}
    real_execute = rig.execute

    def flaky(cmd):
        calls["n"] += 1
        if calls["n"] == 3:  # first step of the second trial
            raise KeyboardInterrupt
        return real_execute(cmd)

    rig.execute = flaky
    with pytest.raises(KeyboardInterrupt):
        run_capture(rig, plan, tmp_path, "smoke", progress=False)
    rig.execute = real_execute
    complete = list(iter_trials(tmp_path))
    assert len(complete) == 1
    kept = list((tmp_path / INCOMPLETE_DIR).iterdir())
    assert len(kept) == 1 and (kept[0] / "frames" / "000000.png").exists()
    assert "KeyboardInterrupt" in (kept[0] / "INCOMPLETE.txt").read_text()
    assert not (tmp_path / "manifest.json").exists()
    s = run_capture(rig, plan, tmp_path, "smoke", progress=False)
    assert len(s.skipped) == 1 and len(s.captured) == 2
    assert len(list(iter_trials(tmp_path))) == 3


def test_kill_9_leaves_nothing_that_looks_complete(tmp_path):
    script = textwrap.dedent(f"""
        import os, signal
        from diffusivegrain.capture import build_plan, run_capture
        from diffusivegrain.sim import SimConfig, SimRig
        plan = build_plan({{"seed": 0, "protocols": {{"robot": {{"af_per_orientation": 1,
            "other_per_orientation": 0, "steps": 3, "orientations_deg": [0]}}}}}})
        rig = SimRig(SimConfig()); rig.connect()
        n = {{"k": 0}}
        ex = rig.execute
        def die(cmd):
            n["k"] += 1
            if n["k"] == 2:
                os.kill(os.getpid(), signal.SIGKILL)
            return ex(cmd)
        rig.execute = die
        run_capture(rig, plan, {str(tmp_path)!r}, "smoke", progress=False)
    """)
    p = subprocess.run([sys.executable, "-c", script], capture_output=True)
    assert p.returncode == -9
    assert list(iter_trials(tmp_path)) == []
    leftovers = [d.name for d in (tmp_path / "robot").iterdir()]
    assert len(leftovers) == 1 and leftovers[0].startswith(".tmp-")
    rig = SimRig(SimConfig())
    rig.connect()
    plan = build_plan({"seed": 0, "protocols": {"robot": {"af_per_orientation": 1, "other_per_orientation": 0,
                                                         "steps": 3, "orientations_deg": [0]}}})
    s = run_capture(rig, plan, tmp_path, "smoke", progress=False)
    assert len(s.captured) == 1
    assert len(list((tmp_path / INCOMPLETE_DIR).iterdir())) == 1  # the killed attempt, moved aside


def test_worker_processes_capture_the_same_trials(tmp_path, rig):
    import hashlib

    # a robot trial with an obstacle contact first: the next trial must not inherit its events
    tiny = tiny_plan(seed=4)
    contact = TrialSpec("robot", 90, 0, TrialSetup("robot", 20.0, (ObstacleSpec(232.5, 285.0),), 0.0, (300.0, 200.0), 3),
                        (ActionCommand("AF"),))
    plan = {"robot": [contact, *tiny["robot"]], "manipulator": tiny["manipulator"]}
    one = run_capture(rig, plan, tmp_path / "one", "smoke", progress=False)
    two = run_capture(rig, plan, tmp_path / "two", "smoke", progress=False, workers=2,
                      rig_params={"rig": {"type": "sim"}, "sim": {}})
    assert sorted(one.captured) == sorted(two.captured) and one.frames == two.frames
    assert load_manifest(tmp_path / "one") == load_manifest(tmp_path / "two")  # plan order, not finish order

    def digest(root):
        return {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
                for p in sorted(root.rglob("*")) if p.is_file()}

    one_d, two_d = digest(tmp_path / "one"), digest(tmp_path / "two")
    assert sum(k.endswith("ground_truth.jsonl") for k in one_d) == 4
    assert one_d == two_d  # every file: frames, ground truth, trial.json (stamped with simulated time)
    meta = json.loads(next((tmp_path / "one").rglob("trial.json")).read_text())
    assert meta["created_utc"].startswith("1970-01-01T00:00:00")
    assert len(run_capture(rig, plan, tmp_path / "two", "smoke", progress=False, workers=2,
                           rig_params={"rig": {"type": "sim"}, "sim": {}}).skipped) == 4


def test_capture_workers_param():
    from diffusivegrain.capture.runner import capture_workers

    assert capture_workers("auto", "real") == 1 and capture_workers("auto", "sim") >= 1
    assert capture_workers(3, "sim") == 3  # bad values fail at load: tests/test_config.py


def test_a_worker_error_reaches_the_caller_and_other_trials_stay_complete(tmp_path, rig):
    import dataclasses

    plan = tiny_plan(seed=5)
    bad = plan["robot"][0]
    plan["robot"] = [dataclasses.replace(bad, setup=dataclasses.replace(bad.setup, start_xy_mm=None))]
    with pytest.raises(ValueError, match="robot trial needs setup.start_xy_mm"):
        run_capture(rig, plan, tmp_path, "smoke", progress=False, workers=2,
                    rig_params={"rig": {"type": "sim"}, "sim": {}})
    assert {t.protocol for t in iter_trials(tmp_path)} == {"manipulator"}  # the good ones committed


def test_workers_exit_when_the_capture_process_is_killed(tmp_path):
    import os
    import time

    pids_file = tmp_path / "pids"
    script = textwrap.dedent(f"""
        import os, signal
        from pathlib import Path
        from diffusivegrain.capture import build_plan, run_capture
        from diffusivegrain.sim import SimConfig, SimRig

        def children():
            me = str(os.getpid())
            out = []
            for d in Path("/proc").iterdir():
                try:
                    if d.name.isdigit() and (d / "stat").read_text().rsplit(")", 1)[1].split()[1] == me:
                        out.append(d.name)
                except OSError:
                    pass
            return out

        def die(tid, path):  # after the first trial: record the workers, then SIGKILL ourselves
            Path({str(pids_file)!r}).write_text(" ".join(children()))
            os.kill(os.getpid(), signal.SIGKILL)

        if __name__ == "__main__":
            plan = build_plan({{"seed": 0, "protocols": {{"robot": {{"af_per_orientation": 2,
                "other_per_orientation": 0, "steps": 3, "orientations_deg": [0, 15]}}}}}})
            rig = SimRig(SimConfig()); rig.connect()
            run_capture(rig, plan, {str(tmp_path / "raw")!r}, "smoke", progress=False, on_trial=die,
                        workers=2, rig_params={{"rig": {{"type": "sim"}}, "sim": {{}}}})
    """)
    (tmp_path / "main.py").write_text(script)
    p = subprocess.run([sys.executable, str(tmp_path / "main.py")], capture_output=True, timeout=120)
    assert p.returncode == -9, p.stderr.decode()[-2000:]
    pids = [int(x) for x in pids_file.read_text().split()]
    assert len(pids) >= 2  # the two workers (and the resource tracker)
    deadline = time.monotonic() + 20
    alive = pids
    while alive and time.monotonic() < deadline:
        time.sleep(0.2)
        alive = [pid for pid in alive if os.path.exists(f"/proc/{pid}") and
                 (open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0] != "Z")]
    assert not alive, f"orphaned capture workers: {alive}"


def test_trials_of_another_physics_are_listed_and_pruned_as_orphans(tmp_path, rig, monkeypatch):
    import diffusivegrain.sim.rig as simrig
    from diffusivegrain.capture.runner import orphaned_trials, prune_orphans

    plan = {"robot": tiny_plan()["robot"]}
    run_capture(rig, plan, tmp_path, "smoke", progress=False)
    assert orphaned_trials(tmp_path, plan, rig.signature()) == []
    monkeypatch.setattr(simrig, "PHYSICS_VERSION", simrig.PHYSICS_VERSION + 1)
    old = [p for p, _ in orphaned_trials(tmp_path, plan, rig.signature())]
    assert old == sorted((tmp_path / "robot").glob("robot-*")) and len(old) == 1
    assert orphaned_trials(tmp_path, {"manipulator": tiny_plan()["manipulator"]}, rig.signature()) == []
    pruned = prune_orphans(tmp_path, plan, rig.signature())
    assert [p for p, _ in pruned] == old and all(size > 0 for _, size in pruned)
    assert not any(p.exists() for p in old)
