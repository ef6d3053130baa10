"""LSS bus: emulator bytes, driver framing and checks, faults; in-process and through a pty."""
from __future__ import annotations

import math
import time

import pytest
import serial

from diffusivegrain.rig.emulators import LSSBusEmulator, PtyBridge, in_process
from diffusivegrain.rig.emulators.lss_bus import SAFE_MODE
from diffusivegrain.rig.errors import DeviceError, DevicePortError, DeviceProtocolError, DeviceTimeoutError, ServoFaultError
from diffusivegrain.rig.lss import LSSBus, LSSBusConfig, LSSStatus
from diffusivegrain.rig.transport import Clock


def _bus(emu, clock, **kw):
    b = LSSBus(LSSBusConfig(timeout_s=0.05, **kw), transport=in_process(emu, timeout=0.05), clock=clock)
    b.open()
    return b


def test_emulator_speaks_lss_bytes(clock):
    emu = LSSBusEmulator((5,), clock=clock)
    out = []
    emu.emit = out.append
    emu.receive(b"#5QV\r#5QMS\r#5Q\r#5WD1800\r#5QWD\r#254H\r#5Q\r#7QV\r")
    assert out == [b"*5QV11200\r", b"*5QMSLSS-ST1\r", b"*5Q1\r", b"*5QWD1800\r", b"*5Q6\r"]
    emu.receive(b"#5RESET\r#5Q\r")  # deaf for 1.25 s after RESET
    assert len(out) == 5


def test_queries_and_reply_checks(clock):
    emu = LSSBusEmulator((1, 2), clock=clock)
    bus = _bus(emu, clock)
    assert bus.status(1) == LSSStatus.Limp
    assert bus.voltage_v(1) == pytest.approx(11.2)
    assert bus.temperature_c(2) == pytest.approx(30.1)
    assert bus.model(1) == "LSS-ST1" and bus.firmware(1) == "368"
    emu.noise = b"\x00\xff#"  # leading line noise is skipped up to '*'
    assert bus.voltage_v(2) == pytest.approx(11.2)
    emu.servos[2].reply_as = 3
    with pytest.raises(DeviceProtocolError, match=r"LSS bus on inproc://.*servo 2 QV: reply from id 3"):
        bus.voltage_v(2)
    emu.servos[2].reply_as = None
    emu.servos[1].garble = True
    with pytest.raises(DeviceProtocolError, match="servo 1 QV: garbled reply"):
        bus.voltage_v(1)
    emu.servos[1].garble = False
    emu.servos[1].silent = True
    with pytest.raises(DeviceTimeoutError, match="servo 1 QT: no reply within 50 ms"):
        bus.temperature_c(1)
    assert bus.tx_log.count(b"#1QT\r") == 2  # one retry
    with pytest.raises(ValueError):
        bus.query(254, "QV")


def test_reset_then_wait_for_startup(clock):
    emu = LSSBusEmulator((4,), clock=clock)
    bus = _bus(emu, clock)
    bus.reset(4)
    t0 = clock.monotonic()
    assert bus.wait_ready(4) == LSSStatus.Limp
    assert clock.monotonic() - t0 >= 1.2  # the servo ignored commands for ~1.25 s
    emu.servos[4].silent = True
    with pytest.raises(DeviceTimeoutError, match="servo 4 did not answer within 0.30 s of start-up"):
        bus.wait_ready(4, timeout_s=0.3)


def test_rotation_wheel_mode_pi_rad_s(clock):
    emu = LSSBusEmulator((1, 2), clock=clock)
    bus = _bus(emu, clock)
    rep = bus.rotate({1: 1, 2: -1}, 2 * math.pi, math.pi)
    assert rep.wheel_dds == {1: 1800, 2: -1800}  # pi rad/s = 180 deg/s = 1800 x 0.1 deg/s
    assert emu.servos[1].commands[:2] == ["WD1800", "H"] and emu.servos[2].commands[:2] == ["WD-1800", "H"]
    assert 1.99 <= rep.duration_s <= 3.0
    assert 345 <= rep.turned_deg(1) <= 540 and -540 <= rep.turned_deg(2) <= -345  # 25x clock: hiccups overshoot
    assert emu.servos[1].status == 6 and emu.servos[1].wheel_dds == 0  # holding


def test_safe_mode_mid_rotation_halts_everything(clock):
    emu = LSSBusEmulator((1, 2), clock=clock)
    bus = _bus(emu, clock)
    polls = []

    def on_poll():
        polls.append(1)
        if len(polls) == 2:
            emu.enter_safe_mode(2, reason=3)

    with pytest.raises(ServoFaultError, match=r"servo 2 is in SafeMode \(temperature\)") as ei:
        bus.rotate({1: 1, 2: -1}, 2 * math.pi, math.pi, on_poll=on_poll)
    assert ei.value.servo_id == 2 and ei.value.reason == "temperature"
    assert emu.servos[1].status == 6 and emu.servos[1].wheel_dds == 0  # the healthy leg was halted
    assert emu.servos[2].status == SAFE_MODE
    assert b"#254H\r" in emu.rx_log


def test_safe_mode_before_rotation_refuses(clock):
    emu = LSSBusEmulator((1,), clock=clock)
    bus = _bus(emu, clock)
    emu.enter_safe_mode(1, reason=1)
    with pytest.raises(ServoFaultError, match="current limit"):
        bus.rotate({1: 1}, math.pi, math.pi)
    assert not any(c.startswith("WD") for c in emu.servos[1].commands)


def test_missing_port():
    bus = LSSBus(LSSBusConfig(port="/dev/ttyUSB-nonexistent-9"))
    with pytest.raises(DevicePortError, match="LSS bus on /dev/ttyUSB-nonexistent-9: cannot open port"):
        bus.open()


def test_through_pty_with_real_serial(clock):
    emu = LSSBusEmulator((3,), clock=clock)
    with PtyBridge(emu) as br:
        bus = LSSBus(LSSBusConfig(port=br.port), clock=clock)
        bus.open()
        assert isinstance(bus.ser, serial.Serial)
        assert bus.query(3, "QV") == "11200"
        h = bus.health(3)
        assert h.ok and h.model == "LSS-ST1" and h.voltage_v == pytest.approx(11.2)
        emu.servos[3].garble = True
        with pytest.raises(DeviceProtocolError):
            bus.status(3)
        emu.servos[3].garble = False
        assert bus.status(3) == LSSStatus.Limp  # input buffer was flushed after the garbage
        bus.close()
    assert emu.rx_log[0] == b"#3QV\r"


def _vanish_after_next_frame(emu, vanish):
    """The adapter is unplugged right after the servo read a query, before its reply is read."""
    receive = emu.receive

    def receive_then_vanish(data):
        receive(data)
        emu.receive = receive
        vanish()
    emu.receive = receive_then_vanish


def test_port_vanishing_during_a_read_names_the_bus(clock):
    emu = LSSBusEmulator((3,), clock=clock)
    with PtyBridge(emu) as br:
        bus = LSSBus(LSSBusConfig(port=br.port, timeout_s=0.05), clock=clock)
        bus.open()
        assert bus.status(3) == LSSStatus.Limp
        emu.servos[3].mute = True
        _vanish_after_next_frame(emu, br.vanish)  # the tty hangs up
        with pytest.raises(DeviceError, match=rf"LSS bus on {br.port}: read failed \(device reports readiness to "
                                              r"read but returned no data.*\); was the adapter unplugged\?"):
            bus.status(3)
        h = bus.health(3)  # rig.check reports it instead of crashing
        assert not h.ok and "unplugged" in h.error
        bus.close()


def test_port_vanishing_in_process(clock):
    emu = LSSBusEmulator((3,), clock=clock)
    t = in_process(emu, timeout=0.05)
    bus = LSSBus(LSSBusConfig(timeout_s=0.05), transport=t, clock=clock)
    bus.open()
    _vanish_after_next_frame(emu, t.vanish)
    with pytest.raises(DeviceError, match=r"LSS bus on inproc://: read failed .*unplugged"):
        bus.position_dd(3)


def test_late_reply_is_never_taken_for_the_next_query():
    emu = LSSBusEmulator((1,), clock=Clock())  # real time: the reply delay and the read time-out compare
    bus = _bus(emu, Clock(), retries=0)
    emu.servos[1].reply_delay_s = 0.08  # after the 50 ms time-out
    with pytest.raises(DeviceTimeoutError, match="servo 1 QD: no reply within 50 ms"):
        bus.position_dd(1)
    emu.servos[1].reply_delay_s = 0.0
    bus.send(1, "MD", 900)  # turn 90 deg
    time.sleep(0.1)  # the late "*1QD0" has arrived by now
    assert bus.position_dd(1) == 900


def test_wrapped_position_full_turn_is_unwrapped(clock):
    emu = LSSBusEmulator((1, 2), clock=clock, position_wrap_dd=3600)
    bus = _bus(emu, clock)
    rep = bus.rotate({1: 1, 2: -1}, 2 * math.pi, math.pi)
    assert all(-1800 <= rep.end_dd[s] <= 1800 for s in (1, 2))  # the servo reports one turn modulo 360
    assert 345 <= rep.turned_deg(1) <= 540 and -540 <= rep.turned_deg(2) <= -345


@pytest.mark.parametrize("pty", [False, True])
def test_wrong_baud_says_check_baud(clock, pty):
    emu = LSSBusEmulator((1,), clock=clock)  # listens at 115200
    if pty:
        with PtyBridge(emu) as br:
            bus = LSSBus(LSSBusConfig(port=br.port, baud=9600, timeout_s=0.05), clock=clock)
            bus.open()
            with pytest.raises(DeviceTimeoutError, match=r"check baud \(bus.baud = 9600, LSS factory default 115200\)"):
                bus.status(1)
            bus.close()
    else:
        bus = LSSBus(LSSBusConfig(baud=9600, timeout_s=0.05), transport=in_process(emu, timeout=0.05), clock=clock)
        bus.open()
        with pytest.raises(DeviceTimeoutError, match=r"check baud"):
            bus.status(1)
    assert emu.rx_log == []  # nothing the servo could read as a frame
