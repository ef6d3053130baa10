"""Byte-level emulators of the rig's serial devices, reachable in-process or through a pty.

``LSSBusEmulator`` models Lynxmotion LSS smart servos on one bus (LSS-ST1 manual); ``GrblEmulator``
a stock GRBL 1.1h controller driving an XY gantry (each behaviour cites the firmware source file it
follows). Both take bytes and emit bytes as the devices do, and have fault-injection hooks (silence,
garbage, noise, late replies, SafeMode, ALARM mid-move). ``PtyBridge`` puts either behind a
pseudo-terminal so drivers open it with the real ``serial.Serial``; ``vanish()`` there, or on the
in-process transport, unplugs the port.
"""
from .grbl import GrblEmulator
from .lss_bus import LSSBusEmulator, ServoState
from .pty_bridge import PtyBridge, in_process

__all__ = ["GrblEmulator", "LSSBusEmulator", "ServoState", "PtyBridge", "in_process"]
