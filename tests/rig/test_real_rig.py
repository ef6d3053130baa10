"""RealRig through the real-rig code path against the emulators: config, operator flow, faults, capture."""
from __future__ import annotations

import dataclasses
import math

import pytest
import yaml

from diffusivegrain.capture import build_plan, run_capture
from diffusivegrain.capture.runner import capture_trial
from diffusivegrain.raw import iter_trials
from diffusivegrain.raw.format import INCOMPLETE_DIR
from diffusivegrain.rig import real_rig
from diffusivegrain.rig.base import ActionCommand, ObstacleSpec, TrialSetup
from diffusivegrain.rig.emulators.lss_bus import LIMP, SAFE_MODE
from diffusivegrain.rig.errors import (
    CameraTimeoutError, DevicePortError, DeviceProtocolError, DeviceTimeoutError, GantryAlarmError, OperatorAbort,
    ServoFaultError,
)
from diffusivegrain.rig.real_rig import RealRig, real_rig_config_from_params

from .conftest import FAST_GANTRY, auto_confirm

SETUP = TrialSetup("manipulator", 20.0, (ObstacleSpec(250.0, 300.0, radius_mm=22.0),), 15.0, (260.0, 220.0))


def _rig(bench, clock, prompt=None, say=None, **cfg):
    return RealRig(bench.config(**cfg), prompt=prompt or auto_confirm(), say=say or (lambda s: None),
                   transports=bench.transports, clock=clock)


def _assert_all_stopped(bench, gantry_held=True):
    for s in bench.all_servos():
        if s.status != SAFE_MODE:
            assert s.status == LIMP and s.wheel_dds == 0, f"servo {s.servo_id} still {s.status}"
            i_h = max(i for i, c in enumerate(s.commands) if c == "H")
            assert s.commands[i_h + 1:].count("L") >= 1  # halted, then limp
    if bench.grbl is not None and gantry_held:
        assert b"!" in bench.grbl.rx_realtime  # feed hold


def test_docstring_yaml_is_the_params_section():
    doc = real_rig.__doc__
    block = doc.split("::\n", 1)[1].split("\nSafety:")[0]
    section = yaml.safe_load(block)["real"]
    cfg = real_rig_config_from_params(section)
    assert cfg.camera.spatial.magnitude == 1 and cfg.camera.spatial.smooth_alpha == 0.65
    assert not cfg.camera.temporal.enabled and cfg.camera.temporal.smooth_alpha == 0.4
    assert cfg.manipulator.legs["RF"].direction == -1 and cfg.robot.legs["RH"].servo_id == 4
    assert cfg.leg_speed_rad_s == pytest.approx(math.pi)
    with pytest.raises(ValueError, match=r"rig.real.manipulator.bus: unknown key\(s\) \['prot'\]"):
        real_rig_config_from_params({**section, "manipulator": {**section["manipulator"], "bus": {"prot": "x"}}})
    with pytest.raises(ValueError, match=r"rig.real.robot.legs.LF.servo_id: expected an integer"):
        real_rig_config_from_params({**section, "robot": {"legs": {"LF": {"servo_id": "one"}}}})


def test_operator_flow_and_actions(bench, clock):
    said, asked = [], []
    with _rig(bench, clock, prompt=auto_confirm(asked), say=said.append) as rig:
        rig.reset(SETUP)
        text = said[-1]
        assert "tilt the tank to 20.0 deg" in text and "hemisphere r=22 mm at x=250.0 y=300.0 mm" in text
        assert "lock the manipulator at +15.0 deg" in text and asked
        # parked, then moved to the start: machine = origin + tank (stock machine space -$130..0)
        assert bench.grbl.mpos[:2] == pytest.approx([-605.0 + 260.0, -605.0 + 220.0])
        res = rig.execute(ActionCommand("left", (270.0, 230.0), 15.0))
        c = res.commanded
        assert c["legs"] == ["LF"] and c["wheel_speed_0p1deg_s"] == {"LF": 1800}
        assert c["gantry_xy_mm"] == [270.0, 230.0] and c["orientation_deg"] == 15.0
        assert 340 <= c["turned_deg"]["LF"] <= 540  # emulated time runs 25x: a CPU hiccup overshoots
        assert rig.observe().depth.shape == (480, 848)
        res = rig.execute(ActionCommand("right", (280.0, 240.0), 15.0, park_after=True))
        assert res.commanded["parked"] and res.commanded["gantry_xy_mm"] == [280.0, 240.0]
        park = rig.manipulator.config.park_xy_mm
        assert bench.grbl.mpos[:2] == pytest.approx(list(rig.manipulator.to_machine(park)))  # G-code reached GRBL
        cal = rig.calibration()
        assert cal.depth_scale_m == pytest.approx(0.001) and cal.fx == pytest.approx(427.0)
        assert cal.slope_deg == 20.0 and cal.extra["filters"]["spatial"]["magnitude"] == 1
        rig.reset(TrialSetup("robot", 20.0, (), 30.0, (300.0, 150.0)))
        assert "place the robot at x=300.0 y=150.0 mm, heading +30.0 deg" in said[-1]
        res = rig.execute(ActionCommand("LP"))
        assert res.commanded["wheel_speed_0p1deg_s"] == {"LF": 1800, "LH": 1800}
        assert bench.robot_bus.servos[12].commands == ["H"]  # RF not part of LP
    _assert_all_stopped(bench, gantry_held=False)  # disconnect leaves every servo limp


def test_operator_can_stop(bench, clock):
    with _rig(bench, clock, prompt=lambda s: "q") as rig, pytest.raises(OperatorAbort):
        rig.reset(SETUP)


def test_missing_port_names_device_and_stops_the_rest(db3, clock):
    from diffusivegrain.rig.emulators.bench import EmulatedBench

    with EmulatedBench(pty=False, clock=clock, db3=db3, homing_s=0.1, grbl_settings=FAST_GANTRY) as b:
        cfg = b.config()
        cfg = dataclasses.replace(cfg, manipulator=dataclasses.replace(
            cfg.manipulator, gantry=dataclasses.replace(cfg.manipulator.gantry, port="/dev/ttyACM-gone")))
        t = {k: v for k, v in b.transports.items() if k != "manipulator.gantry"}
        rig = RealRig(cfg, prompt=auto_confirm(), say=lambda s: None, transports=t, clock=clock)
        with pytest.raises(DevicePortError, match="GRBL gantry on /dev/ttyACM-gone: cannot open port"):
            rig.connect()
        assert not rig.is_connected and not rig.camera.is_connected
        for s in b.all_servos():
            assert s.status == LIMP


def _capture_with_fault(bench, clock, tmp_path, inject, exc, match, spec_actions=3):
    """Run one trial through the runner; ``inject(step)`` fires before each step's action."""
    from diffusivegrain.capture.protocols import TrialSpec

    acts = tuple(ActionCommand("both", (260.0 + 10 * i, 220.0), 15.0) for i in range(spec_actions))
    spec = TrialSpec("manipulator", 0, 0, SETUP, acts)
    rig = _rig(bench, clock)
    orig = rig.execute
    steps = []

    def execute(cmd):
        inject(len(steps))
        steps.append(cmd)
        return orig(cmd)

    rig.execute = execute
    with pytest.raises(exc, match=match):
        with rig:
            capture_trial(rig, spec, tmp_path)
    _assert_all_stopped(bench)
    assert list(iter_trials(tmp_path)) == []  # nothing taken for complete
    kept = list((tmp_path / INCOMPLETE_DIR).iterdir())
    assert len(kept) == 1 and (kept[0] / "INCOMPLETE.txt").exists()
    return kept[0], len(list((kept[0] / "frames").iterdir()))


def test_fault_servo_safe_mode(bench, clock, tmp_path):
    def inject(step):
        if step == 1:
            bench.manip_bus.enter_safe_mode(2, reason=2)
    kept, n = _capture_with_fault(bench, clock, tmp_path, inject, ServoFaultError, r"servo 2 is in SafeMode \(input voltage\)")
    assert n == 2  # initial + after step 0: every frame captured is kept
    assert "ServoFaultError" in (kept / "INCOMPLETE.txt").read_text()


def test_fault_alarm_mid_move(bench, clock, tmp_path):
    def inject(step):
        if step == 1:
            bench.grbl.alarm_on_move = (1, 0.4)
    _, n = _capture_with_fault(bench, clock, tmp_path, inject, GantryAlarmError, "ALARM:1")
    assert n == 2


def test_fault_read_timeout(bench, clock, tmp_path):
    def inject(step):
        if step == 2:
            bench.manip_bus.servos[1].mute = True
    _, n = _capture_with_fault(bench, clock, tmp_path, inject, DeviceTimeoutError, r"LSS bus on .*servo 1 Q: no reply")
    assert n == 3


def test_fault_garbage_bytes(bench, clock, tmp_path):
    def inject(step):
        if step == 1:
            bench.manip_bus.servos[2].garble = True
    _capture_with_fault(bench, clock, tmp_path, inject, DeviceProtocolError, "garbled reply")


def test_fault_camera_frame_timeout(db3, clock, tmp_path):
    from diffusivegrain.rig.emulators.bench import EmulatedBench

    with EmulatedBench(pty=False, clock=clock, db3=db3, homing_s=0.1, grbl_settings=FAST_GANTRY) as b:
        # 10 recorded frames, 4 eaten by warm-up: 6 left for the 9 observations of 8 steps. The margin
        # keeps a frame or two that playback drops under load from emptying the recording early.
        cam = dataclasses.replace(b.config().camera, loop=False, warmup_frames=4, frame_timeout_ms=200)
        orig = b.config
        b.config = lambda **kw: orig(camera=cam, **kw)
        _, n = _capture_with_fault(b, clock, tmp_path, lambda s: None, CameraTimeoutError, "no frame within 200 ms",
                                   spec_actions=8)
        assert n >= 1


def test_default_params_capture_on_stock_firmware(db3, clock, tmp_path):
    """params.yaml rig.real as shipped, stock GRBL 1.1h ($110 = 500 mm/min, machine space -$130..0):
    connect homes to -$27, reset parks, and one trial runs to completion."""
    from pathlib import Path

    from diffusivegrain.config import load_params
    from diffusivegrain.rig.emulators.bench import EmulatedBench

    section = load_params(Path(__file__).parents[2] / "params.yaml")["rig"]["real"]
    plan = build_plan({"seed": 0, "slope_deg": 20.0, "protocols": {
        "manipulator": {"both_legs_per_orientation": 1, "single_leg_per_orientation": 0, "steps": 1,
                        "orientations_deg": [0]}}})
    with EmulatedBench.for_params(section, pty=False, clock=clock, db3=db3, homing_s=0.2) as b:
        rig = RealRig(b.params_config(section), prompt=auto_confirm(), say=lambda s: None, transports=b.transports,
                      clock=clock)
        shipped = real_rig_config_from_params(section).manipulator
        assert rig.config.manipulator == dataclasses.replace(shipped, gantry=dataclasses.replace(
            shipped.gantry, port=b.port("manipulator.gantry")), bus=dataclasses.replace(
            shipped.bus, port=b.port("manipulator.bus")))  # only the ports differ
        with rig:
            assert b.grbl.homed and b.grbl.rx_lines[:4] == ["$I", "$$", "$#", "$H"]
            summary = run_capture(rig, plan, tmp_path, "smoke", progress=False)
        assert len(summary.captured) == 1 and not summary.skipped
        park = rig.manipulator.to_machine(rig.manipulator.config.park_xy_mm)
        assert f"G21 G53 G1 X{park[0]:.3f} Y{park[1]:.3f} F3000" in b.grbl.rx_lines
        assert b.grbl.alarms == []
    (t,) = iter_trials(tmp_path)
    assert t.meta["n_steps"] == 1 and t.steps[0]["commanded"]["turned_deg"]


def test_full_protocol_run_through_real_rig(bench, clock, tmp_path):
    plan = build_plan({"seed": 3, "slope_deg": 20.0, "protocols": {
        "manipulator": {"both_legs_per_orientation": 1, "single_leg_per_orientation": 0, "steps": 2,
                        "orientations_deg": [0, 15]},
        "robot": {"af_per_orientation": 1, "other_per_orientation": 0, "steps": 2, "orientations_deg": [0]},
        # starts parked inside the soft limits (it started at y = 2000 mm once: GantryLimitError)
        "pre_spacing": {"repeats": 1, "lone_trials": 1, "gaps_cm": [0], "radius_mm": 25.0, "leg_offset_mm": 50.0,
                        "directions": ["fore_aft"]},
    }})
    said = []
    with _rig(bench, clock, say=said.append) as rig:
        summary = run_capture(rig, plan, tmp_path, "smoke", progress=False)
    assert len(summary.captured) == 5 and not summary.skipped
    trials = list(iter_trials(tmp_path))  # RawTrial validates every record against the schema
    assert {t.protocol for t in trials} == {"manipulator", "robot", "pre_spacing"}
    for t in trials:
        steps = 1 if t.protocol == "pre_spacing" else 2
        assert t.meta["rig"]["type"] == "real" and t.meta["n_frames"] == steps + 1 and t.meta["n_steps"] == steps
        assert "camera" in t.meta["rig"]["versions"]
        for i in range(t.meta["n_frames"]):
            d = t.depth_mm(i)
            assert d.shape == (480, 848) and 540 <= d.min() and d.max() <= 602  # the synthetic pattern
        for s in t.steps:
            assert s["commanded"]["turned_deg"]
    manip = [t for t in trials if t.protocol != "robot"]
    assert sorted(t.calibration.to_dict()["slope_deg"] for t in manip) == [20.0] * 4
    assert sum("lock the manipulator" in s for s in said) == 4
    _assert_all_stopped(bench, gantry_held=False)
    # a rerun skips what is complete
    with _rig(bench, clock) as rig:
        assert len(run_capture(rig, plan, tmp_path, "smoke", progress=False).skipped) == 5
