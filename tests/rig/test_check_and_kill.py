"""check command, and kill -9 in the middle of a trial (dead-man guard, nothing captured lost)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

from diffusivegrain.raw import iter_trials
from diffusivegrain.rig.check import run_check
from diffusivegrain.rig.emulators.lss_bus import LIMP

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_check_table_and_missing_device(pty_bench):
    pty_bench.manip_bus.servos[2].silent = True
    pty_bench.robot_bus.servos[13].temperature_dc = 812
    table = run_check(pty_bench.config())
    assert "serial 000123456789 fw 5.16.0.1" in table
    assert "manipulator LF (id 1)" in table and "11.20 V" in table and "LSS-ST1 fw 368" in table
    assert "state Alarm (needs homing), MPos 0.000,0.000" in table
    lines = {l.split("  ")[0]: l for l in table.splitlines()}
    assert "MISSING" in lines["manipulator RF (id 2)"] and pty_bench.port("manipulator.bus") in lines["manipulator RF (id 2)"]
    assert "FAULT" in lines["robot LH (id 13)"] and "hot 81.2 C" in lines["robot LH (id 13)"]
    assert table.endswith("NOT READY: manipulator RF (id 2), robot LH (id 13)")


def test_check_cli_emulate():
    r = subprocess.run([sys.executable, "-m", "diffusivegrain.rig.check", "--emulate"], capture_output=True,
                       text=True, timeout=60, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    # params.yaml rig.real as shipped (stock GRBL machine space) against the stock-firmware emulators
    assert r.stdout.strip().endswith("all devices OK") and "robot RH (id 4)" in r.stdout
    assert "machine space X -700..0 Y -700..0 mm, max rate 500/500 mm/min" in r.stdout


CHILD = textwrap.dedent("""
    import sys, json
    from pathlib import Path
    from diffusivegrain.rig.real_rig import real_rig_config_from_params, RealRig
    from diffusivegrain.rig.base import ActionCommand, ObstacleSpec, TrialSetup
    from diffusivegrain.capture.protocols import TrialSpec
    from diffusivegrain.capture.runner import capture_trial
    cfg = real_rig_config_from_params(json.loads(sys.argv[1]))
    rig = RealRig(cfg, prompt=lambda s: "", say=lambda s: None)
    rig.connect()
    setup = TrialSetup("manipulator", 20.0, (ObstacleSpec(250.0, 300.0),), 0.0, (260.0, 220.0))
    acts = tuple(ActionCommand("both", (260.0, 220.0), 0.0) for _ in range(50))
    orig = rig.manipulator.legs.bus.rotate
    def rotate(*a, **k):
        print("ROTATING", flush=True)
        return orig(*a, **k)
    rig.manipulator.legs.bus.rotate = rotate
    capture_trial(rig, TrialSpec("manipulator", 0, 0, setup, acts), Path(sys.argv[2]))
""")


def test_kill_9_mid_trial(pty_bench, tmp_path):
    import dataclasses
    import json

    from diffusivegrain.rig.emulators.bench import EmulatedBench  # noqa: F401

    cfg = pty_bench.config()
    section = json.loads(json.dumps(dataclasses.asdict(cfg)))
    section["robot"] = None
    raw = tmp_path / "raw"
    p = subprocess.Popen([sys.executable, "-c", CHILD, json.dumps(section), str(raw)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        n_rot = 0
        t_end = time.monotonic() + 40
        while n_rot < 2:  # real time: the second action's legs are turning
            line = p.stdout.readline()
            assert line or p.poll() is None, p.stderr.read()
            n_rot += line.startswith("ROTATING")
            assert time.monotonic() < t_end
        time.sleep(0.3)
        assert any(s.wheel_dds for s in pty_bench.manip_bus.servos.values())  # legs spinning
        os.kill(p.pid, signal.SIGKILL)
        p.wait(10)
    finally:
        if p.poll() is None:
            p.kill()
    t_end = time.monotonic() + 5
    while any(s.status != LIMP for s in pty_bench.manip_bus.servos.values()):
        assert time.monotonic() < t_end, [s.commands[-4:] for s in pty_bench.manip_bus.servos.values()]
        time.sleep(0.02)
    for s in pty_bench.manip_bus.servos.values():
        assert s.wheel_dds == 0 and s.commands[-4:] == ["H", "H", "L", "L"]  # guard: id+broadcast H, then L
    assert pty_bench.grbl.rx_realtime[-1] == b"!"  # gantry feed hold
    # nothing captured is lost, and nothing incomplete is taken for complete
    tmp = list((raw / "manipulator").glob(".tmp-*"))
    assert len(tmp) == 1 and len(list((tmp[0] / "frames").iterdir())) >= 2
    assert list(iter_trials(raw)) == []
    # a rerun of that trial moves the leftover aside (kept under .incomplete/) and starts it afresh
    from diffusivegrain.raw import TrialWriter

    tid = tmp[0].name.removeprefix(".tmp-")
    w = TrialWriter(raw / "manipulator", tid)
    kept = list((raw / ".incomplete").iterdir())
    assert len(kept) == 1 and len(list((kept[0] / "frames").iterdir())) >= 2
    w.abort("test done")
