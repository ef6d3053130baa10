"""GRBL 1.1h: the emulator against the firmware's documented behaviour, and the client against the emulator."""
from __future__ import annotations

import dataclasses
import threading
import time

import pytest

from diffusivegrain.rig.emulators import GrblEmulator, PtyBridge, in_process
from diffusivegrain.rig.errors import (
    DeviceError, DevicePortError, DeviceProtocolError, DeviceTimeoutError, GantryAlarmError, GantryCommandError,
    GantryLimitError,
)
from diffusivegrain.rig.grbl import GrblClient, GrblConfig, parse_status


@pytest.fixture
def grbl(clock):
    g = GrblEmulator(clock=clock, homing_s=0.2)  # stock 1.1h settings; $22=1, $130/$131=700
    yield g
    g.close()


def _client(g, clock, **kw):
    cfg = GrblConfig(boot_wait_s=0.2, banner_timeout_s=1.0, command_timeout_s=1.0, **kw)
    c = GrblClient(cfg, transport=in_process(g, timeout=0.05), clock=clock)
    c.open()
    return c


def _wait(pred, timeout=3.0):
    t = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < t, "timed out"
        time.sleep(0.002)


def _talk(g):
    out = []
    g.emit = out.append
    return out


def _lines(out):
    return b"".join(out).decode().split("\r\n")


# --- emulator ------------------------------------------------------------------------------
def test_emulator_speaks_grbl_bytes(grbl):
    out = _talk(grbl)
    grbl.boot()
    grbl.receive(b"?")
    grbl.receive(b"G0 X10\n")
    _wait(lambda: len(out) >= 3)
    assert out[0] == b"\r\nGrbl 1.1h ['$' for help]\r\n[MSG:'$H'|'$X' to unlock]\r\n"
    assert out[1].startswith(b"<Alarm|MPos:0.000,0.000,0.000|FS:0,0") and out[1].endswith(b">\r\n")
    assert out[2] == b"error:9\r\n"  # locked in alarm
    grbl.receive(b"$X\n")
    _wait(lambda: len(out) >= 4)
    assert out[3] == b"[MSG:Caution: Unlocked]\r\nok\r\n"
    grbl.receive(b"G1 X-5\nG5 X-1\nG0 X-\n")
    _wait(lambda: len(out) >= 7)
    assert out[4:7] == [b"error:22\r\n", b"error:20\r\n", b"error:2\r\n"]
    grbl.receive(b"$G\r\n")  # protocol.c: '\r' and '\n' each end a line; the empty one is acked too
    _wait(lambda: len(out) >= 9)
    assert out[7].startswith(b"[GC:") and out[8] == b"ok\r\n"


def test_emulator_stock_machine_space_and_soft_limit(grbl):
    """limits.c: homing sets -$27; system.c: a target above 0 or below -$130 is ALARM:2 (critical)."""
    out = _talk(grbl)
    grbl.receive(b"$H\n")
    _wait(lambda: b"ok\r\n" in out)
    assert grbl.mpos == [-1.0, -1.0, -1.0] and grbl.state == "Idle"
    grbl.receive(b"$$\n")
    _wait(lambda: out[-1].endswith(b"ok\r\n") and len(out) >= 2)
    settings = _lines(out[1:])
    assert "$110=500.000" in settings and "$120=10.000" in settings and "$27=1.000" in settings
    grbl.receive(b"G53 G0 X10 Y-5\n")  # positive target: outside machine space
    _wait(lambda: grbl.alarms == [2])
    assert out[-2:] == [b"ALARM:2\r\n", b"[MSG:Reset to continue]\r\n"] and grbl.critical
    grbl.receive(b"?$X\n")  # nothing but a reset is processed
    time.sleep(0.05)
    assert out[-1] == b"[MSG:Reset to continue]\r\n"
    grbl.receive(b"\x18")
    assert out[-1].startswith(b"\r\nGrbl 1.1h") and grbl.state == "Alarm"


def test_emulator_feed_hold_and_reset_alarms(grbl, clock):
    """protocol.c feed hold: Hold:1 while braking, Hold:0 stopped, '!' at Idle -> Hold:0;
    motion_control.c mc_reset: reset while moving/braking -> ALARM:3, during homing -> ALARM:6."""
    out = _talk(grbl)
    grbl.receive(b"$H\n")
    _wait(lambda: grbl.state == "Home")
    grbl.receive(b"\x18")
    assert grbl.alarms == [6] and grbl.state == "Alarm"
    grbl.receive(b"$H\n")
    _wait(lambda: grbl.state == "Idle")
    grbl.receive(b"!")
    assert grbl.state == "Hold:0"
    grbl.receive(b"~")
    assert grbl.state == "Idle"
    grbl.receive(b"G53 G1 X-300 F500\n")
    _wait(lambda: grbl.mpos[0] < -20)
    grbl.receive(b"!")
    assert grbl.state == "Hold:1"
    grbl.receive(b"~")  # resume is refused until the hold completes
    assert grbl.state == "Hold:1"
    x_hold = grbl.mpos[0]
    _wait(lambda: grbl.state == "Hold:0")
    # 500 mm/min braking at 10 mm/s^2 runs on (8.33 mm/s)^2 / 20 = 3.5 mm
    assert 2.0 < x_hold - grbl.mpos[0] < 5.0
    x_held = grbl.mpos[0]
    grbl.receive(b"\x18")  # at Hold:0: position kept, no alarm
    assert grbl.alarms == [6] and grbl.state == "Idle" and grbl.mpos[0] == x_held
    grbl.receive(b"G53 G1 X-300 F500\n")
    _wait(lambda: grbl.state == "Run")
    grbl.receive(b"!")
    grbl.receive(b"\x18")  # still braking
    assert grbl.alarms == [6, 3] and grbl.state == "Alarm"
    assert out[-1].endswith(b"[MSG:'$H'|'$X' to unlock]\r\n")


def test_emulator_work_offsets_and_wco_reports(grbl):
    """gcode.c: G90 targets are work coordinates, G53 machine; report.c: WCO only every 10 idle reports."""
    out = _talk(grbl)
    grbl.receive(b"$H\nG92 X0 Y0\nG90 G0 X-10 Y-20\nG4 P0\n$#\n")
    _wait(lambda: out and out[-1].startswith(b"[G54"))
    assert grbl.mpos[:2] == pytest.approx([-11.0, -21.0])
    assert b"[G92:-1.000,-1.000,0.000]" in out[-1]
    grbl.receive(b"$10=0\n")
    time.sleep(0.02)
    del out[:]
    for _ in range(12):
        grbl.receive(b"?")
    reports = [o for o in out if o.startswith(b"<")]
    assert reports[0].startswith(b"<Idle|WPos:-10.000,-20.000,-1.000|")
    assert [b"WCO:-1.000,-1.000,0.000" in r for r in reports] == [True] + [False] * 9 + [True, False]


def test_emulator_receive_buffer_holds_127_bytes(grbl):
    """serial.c: RX_BUFFER_SIZE 128; the ISR drops bytes while it is full."""
    _talk(grbl)
    grbl.receive(b"$H\n")  # blocks the executor until homing ends
    _wait(lambda: grbl.state == "Home")
    grbl.receive(b"G4 P0.01\n" * 20)  # 180 bytes streamed without waiting for acks
    assert grbl.rx_dropped == 180 - 127  # 14 whole lines and one byte fit
    _wait(lambda: grbl.state == "Idle")
    time.sleep(0.05)
    assert grbl.rx_lines[:15] == ["$H"] + ["G4 P0.01"] * 14


def test_emulator_banner_when_port_opens(grbl):
    t = in_process(grbl)
    assert not t.is_open
    t.open()  # DTR resets the Arduino
    time.sleep(0.01)
    assert t.read(64).startswith(b"\r\nGrbl 1.1h ['$' for help]\r\n")


# --- client --------------------------------------------------------------------------------
def test_status_parse():
    s = parse_status("<Run|WPos:1.000,2.000,0.000|FS:500,0|WCO:10.000,20.000,0.000>")
    assert s.state == "Run" and s.mpos == (11.0, 22.0, 0.0)
    assert parse_status("<Idle|WPos:1.000,2.000,0.000|FS:0,0>", wco=(5.0, 5.0, 0.0)).mpos == (6.0, 7.0, 0.0)
    with pytest.raises(ValueError, match="no work offset known"):
        parse_status("<Idle|WPos:1.000,2.000,0.000|FS:0,0>")


def test_connect_home_move_stock_firmware(grbl, clock):
    c = _client(grbl, clock)  # the banner arrives when the port opens
    assert b"\x18" not in grbl.rx_realtime
    assert c.version.startswith("[VER:1.1h") and c.settings[110] == 500.0 and c.wco == (0.0, 0.0, 0.0)
    assert c.status().state == "Alarm"
    c.home()
    assert c.status().xy == (-1.0, -1.0)
    st = c.move_to(-60.0, -30.0)
    assert st.state == "Idle" and st.xy == pytest.approx((-60.0, -30.0))
    assert "G21 G53 G1 X-60.000 Y-30.000 F3000" in grbl.rx_lines and "G4 P0.01" in grbl.rx_lines
    with pytest.raises(GantryCommandError, match=r"'G5' -> error:20"):
        c.send("G5")
    with pytest.raises(GantryLimitError, match=r"GRBL gantry on inproc://: target \(10.0, -10.0\) mm is outside"):
        c.move_to(10.0, -10.0)
    assert not any("X10" in l for l in grbl.rx_lines)  # refused before sending
    assert grbl.alarms == []
    c.close()


def test_no_banner_at_open_soft_resets(clock):
    g = GrblEmulator(clock=clock, homing_s=0.2, reset_on_open=False)  # a board without the DTR reset
    try:
        c = _client(g, clock)
        assert g.rx_realtime[0] == b"\x18" and c.version.startswith("[VER:1.1h")
        c.close()
    finally:
        g.close()


def test_limits_outside_machine_space_refused_at_connect(grbl, clock):
    with pytest.raises(GantryLimitError, match=r"x_limits_mm \(0.0, 600.0\) leave GRBL machine space -700.000..0 "
                                               r"\(\$130=700.000\)"):
        _client(grbl, clock, x_limits_mm=(0.0, 600.0), y_limits_mm=(0.0, 600.0))
    assert not any(l.startswith("G") for l in grbl.rx_lines)


def test_home_outside_limits_refused(grbl, clock):
    c = _client(grbl, clock, x_limits_mm=(-600.0, -100.0))
    with pytest.raises(GantryLimitError, match=r"after homing MPos \(-1.000, -1.000\) mm lies outside the configured "
                                               r"limits x \(-600.0, -100.0\).*docs/rig.md"):
        c.home()
    c.close()


def test_homing_disabled_is_named(clock):
    g = GrblEmulator(clock=clock, homing_enabled=False)
    try:
        c = _client(g, clock)
        with pytest.raises(DeviceError, match=r"homing is disabled on the controller \(\$22=0\)"):
            c.home()
        c.close()
    finally:
        g.close()


def test_work_offsets_never_shift_moves(grbl, clock):
    """A G54 offset in EEPROM, a G92 set mid-session, and $10=0 (WPos reports, WCO only now and then)."""
    grbl.g54 = [-101.0, -101.0, 0.0]
    grbl.settings[10] = 0
    c = _client(grbl, clock)
    c.home()
    assert c.wco == (-101.0, -101.0, 0.0)
    st = c.move_to(-50.0, -40.0)
    assert grbl.mpos[:2] == pytest.approx([-50.0, -40.0]) and st.xy == pytest.approx((-50.0, -40.0))
    c.send("G92 X0 Y0")  # the next report carries the new WCO
    for _ in range(12):  # most reports carry no WCO: the client keeps the last one
        assert c.status().xy == pytest.approx((-50.0, -40.0))
    assert c.move_to(-60.0, -45.0).xy == pytest.approx((-60.0, -45.0))
    assert grbl.mpos[:2] == pytest.approx([-60.0, -45.0])
    c.close()


def test_move_time_out_uses_the_max_rate(grbl, clock):
    """A commanded F3000 runs at $110/$111 (stock 500 mm/min; 20 here so the 25x clock shows it):
    a 10 mm move takes 30 s, not the 0.2 s the commanded feed suggests."""
    grbl.settings[110] = grbl.settings[111] = 20.0
    c = _client(grbl, clock)
    c.config = dataclasses.replace(c.config, command_timeout_s=0.3)
    c.home()
    st = c.move_to(-11.0, -1.0)
    assert st.xy == pytest.approx((-11.0, -1.0))
    c.close()


def test_move_time_out_feed_holds(grbl, clock):
    c = _client(grbl, clock)
    c.home()
    grbl.settings[110] = grbl.settings[111] = 100.0  # slower than the client was told
    with pytest.raises(DeviceTimeoutError, match="motion not finished, gantry feed-held"):
        c.move_to(-101.0, -1.0)
    assert grbl.rx_realtime[-1] == b"!" and grbl.state.startswith("Hold")
    assert c.abort() == []
    assert grbl.alarms == [] and grbl.state == "Idle"  # held, then reset at Hold:0: position kept
    c.close()


def test_noise_line_before_ok_is_tolerated(grbl, clock):
    c = _client(grbl, clock)
    grbl.noise = b"\x00\xfeGrb?\r\n"
    assert c.send("$G")[0].startswith("[GC:")
    assert c.send("$G")[0].startswith("[GC:")  # still in step
    assert c.unparsed[-1].endswith("Grb?")
    c.close()


def test_garbage_instead_of_ok_and_silence_time_out(grbl, clock):
    c = _client(grbl, clock)
    grbl.garbage = b"\xfe\x13k?oK\r\n"
    with pytest.raises(DeviceTimeoutError, match=r"no ok/error for '\$G'"):
        c.send("$G", timeout=0.5)
    with pytest.raises(DeviceProtocolError, match="out of step"):
        c.send("$G")
    c.soft_reset()
    assert c.send("$G")[0].startswith("[GC:")
    grbl.silent = True
    with pytest.raises(DeviceTimeoutError, match=r"GRBL gantry on inproc://: no ok/error for '\$G' within 0.2 s"):
        c.send("$G", timeout=0.2)
    c.close()


def test_alarm_mid_move_fails_the_wait(grbl, clock):
    c = _client(grbl, clock)
    c.home()
    grbl.alarm_on_move = (1, 0.5)  # hard limit half way
    with pytest.raises(GantryAlarmError, match=r"ALARM:1 during 'G4 P0.01'") as ei:
        c.move_to(-101.0, -1.0)
    assert ei.value.code == 1
    assert grbl.state == "Alarm" and grbl.critical
    assert -70 < grbl.mpos[0] < -30  # stopped about half way
    with pytest.raises(GantryAlarmError):  # nothing is sent while alarmed
        c.move_to(-10.0, -10.0)
    assert c.abort() == []  # an alarmed gantry is stopped: reset at once
    assert grbl.rx_realtime[-2:] == [b"!", b"\x18"] and not grbl.critical
    c.home()
    assert c.move_to(-10.0, -10.0).xy == pytest.approx((-10.0, -10.0))
    c.close()


def test_abort_during_move_waits_for_hold_complete(grbl, clock):
    """Reset only at Hold:0: no ALARM:3, the position is kept and the gantry moves on without homing."""
    c = _client(grbl, clock)
    c.home()
    err = []
    th = threading.Thread(target=lambda: err.append(pytest.raises(Exception, c.move_to, -301.0, -1.0)))
    th.start()
    _wait(lambda: grbl.state == "Run" and grbl.mpos[0] < -20.0)
    assert c.abort() == []
    th.join(2)
    assert not th.is_alive() and err  # the pending move failed at once
    assert grbl.rx_realtime.count(b"!") == 1 and grbl.rx_realtime[-1] == b"\x18"
    assert grbl.alarms == [] and c.alarm is None and grbl.state == "Idle"
    x = round(grbl.mpos[0], 3)
    assert -301 < x < -20
    assert c.move_to(x - 5.0, -1.0).xy == pytest.approx((x - 5.0, -1.0))
    c.close()


def test_abort_when_already_held_resets_at_once(grbl, clock):
    c = _client(grbl, clock)
    c.home()
    c.feed_hold()
    _wait(lambda: grbl.state == "Hold:0")
    n = grbl.rx_realtime.count(b"?")
    t0 = clock.monotonic()
    assert c.abort() == []
    assert grbl.rx_realtime.count(b"?") - n == 1 and clock.monotonic() - t0 < 0.5
    assert grbl.alarms == [] and grbl.state == "Idle"
    c.close()


def test_missing_port_and_not_grbl():
    with pytest.raises(DevicePortError, match="GRBL gantry on /dev/ttyACM-missing: cannot open port"):
        GrblClient(GrblConfig(port="/dev/ttyACM-missing")).open()
    with pytest.raises(DeviceTimeoutError, match="no 'Grbl' banner"):
        GrblClient(GrblConfig(port="loop://", boot_wait_s=0.05, banner_timeout_s=0.1)).open()


def test_through_pty(grbl, clock):
    with PtyBridge(grbl) as br:
        c = GrblClient(GrblConfig(port=br.port, boot_wait_s=0.05), clock=clock)
        c.open()
        c.home()
        assert c.move_to(-50.0, -60.0).xy == pytest.approx((-50.0, -60.0))
        c.close()
