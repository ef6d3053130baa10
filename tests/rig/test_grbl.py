"""GRBL 1.1: emulator bytes, client sorting/acks, homing, limits, ALARM, abort; in-process and pty."""
from __future__ import annotations

import threading
import time

import pytest

from diffusivegrain.rig.emulators import GrblEmulator, PtyBridge, in_process
from diffusivegrain.rig.errors import (
    DevicePortError, DeviceProtocolError, DeviceTimeoutError, GantryAlarmError, GantryCommandError, GantryLimitError,
)
from diffusivegrain.rig.grbl import GrblClient, GrblConfig, parse_status


@pytest.fixture
def grbl(clock):
    g = GrblEmulator(clock=clock, homing_s=0.2)
    yield g
    g.close()


def _client(g, clock, **kw):
    cfg = GrblConfig(boot_wait_s=0.05, banner_timeout_s=1.0, command_timeout_s=1.0, **kw)
    c = GrblClient(cfg, transport=in_process(g, timeout=0.05), clock=clock)
    c.open()
    return c


def _wait(pred, timeout=2.0):
    t = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < t, "timed out"
        time.sleep(0.002)


def test_emulator_speaks_grbl_bytes(grbl):
    out = []
    grbl.emit = out.append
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
    grbl.receive(b"G1 X5\nG5 X1\nG0 X-\n")
    _wait(lambda: len(out) >= 7)
    assert out[4:7] == [b"error:22\r\n", b"error:20\r\n", b"error:2\r\n"]


def test_status_parse():
    s = parse_status("<Run|WPos:1.000,2.000,0.000|FS:500,0|WCO:10.000,20.000,0.000>")
    assert s.state == "Run" and s.mpos == (11.0, 22.0, 0.0)


def test_banner_soft_reset_home_move(grbl, clock):
    c = _client(grbl, clock)  # no banner at open: the client soft-resets and gets one
    assert grbl.rx_realtime[0] == b"\x18"
    assert c.version.startswith("[VER:1.1h")
    assert c.status().state == "Alarm"
    c.home()
    assert c.status().state == "Idle"
    st = c.move_to(200.0, 100.0)
    assert st.state == "Idle" and st.xy == pytest.approx((200.0, 100.0))
    assert "G90 G21 G1 X200.000 Y100.000 F3000" in grbl.rx_lines and "G4 P0.01" in grbl.rx_lines
    with pytest.raises(GantryCommandError, match=r"'G5' -> error:20"):
        c.send("G5")
    with pytest.raises(GantryLimitError, match=r"GRBL gantry on inproc://: target \(700.0, 10.0\) mm is outside"):
        c.move_to(700.0, 10.0)
    assert not any("X700" in l for l in grbl.rx_lines)  # refused before sending
    c.close()


def test_alarm_mid_move_fails_the_wait(grbl, clock):
    c = _client(grbl, clock)
    c.home()
    grbl.alarm_on_move = (1, 0.5)  # hard limit half way
    with pytest.raises(GantryAlarmError, match=r"ALARM:1 during 'G4 P0.01'") as ei:
        c.move_to(400.0, 400.0)
    assert ei.value.code == 1
    assert grbl.state == "Alarm" and grbl.critical
    assert 100 < grbl.mpos[0] < 300  # stopped about half way
    with pytest.raises(GantryAlarmError):  # nothing is sent while alarmed
        c.move_to(10.0, 10.0)
    c.abort()
    assert grbl.rx_realtime[-2:] == [b"!", b"\x18"] and not grbl.critical
    c.home()
    assert c.move_to(10.0, 10.0).xy == pytest.approx((10.0, 10.0))
    c.close()


def test_abort_during_move_feed_holds_then_resets(grbl, clock):
    c = _client(grbl, clock, feed_mm_min=1000.0)
    c.home()
    err = []
    th = threading.Thread(target=lambda: err.append(pytest.raises(Exception, c.move_to, 500.0, 0.0)))
    th.start()
    _wait(lambda: grbl.state == "Run" and grbl.mpos[0] > 1.0)
    c.abort()
    th.join(2)
    assert not th.is_alive() and err  # the pending move failed at once
    assert grbl.rx_realtime.count(b"!") == 1 and grbl.rx_realtime[-1] == b"\x18"
    assert c.alarm == 3  # reset while moving: must re-home
    assert 0 < grbl.mpos[0] < 500
    c.close()


def test_garbage_and_timeout(grbl, clock):
    c = _client(grbl, clock)
    grbl.garbage = b"\xfe\x13k?oK\r\n"
    with pytest.raises(DeviceProtocolError, match=r"garbled reply"):
        c.send("$G")
    with pytest.raises(DeviceProtocolError, match="out of step"):
        c.send("$G")
    c.soft_reset()
    assert c.send("$G")[0].startswith("[GC:")
    grbl.silent = True
    with pytest.raises(DeviceTimeoutError, match=r"GRBL gantry on inproc://: no ok/error for '\$G' within 0.2 s"):
        c.send("$G", timeout=0.2)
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
        assert c.move_to(50.0, 60.0).xy == pytest.approx((50.0, 60.0))
        c.close()
