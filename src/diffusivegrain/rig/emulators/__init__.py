"""Byte-level emulators of the rig's serial devices, reachable in-process or through a pty.

``LSSBusEmulator`` models Lynxmotion LSS smart servos on one bus; ``GrblEmulator`` a GRBL 1.1
controller driving an XY gantry. Both take bytes and emit bytes exactly as the devices do, and have
fault-injection hooks (silence, garbage, SafeMode, ALARM mid-move). ``PtyBridge`` puts either behind
a pseudo-terminal so drivers open it with the real ``serial.Serial``.
"""
from .grbl import GrblEmulator
from .lss_bus import LSSBusEmulator, ServoState
from .pty_bridge import PtyBridge, in_process

__all__ = ["GrblEmulator", "LSSBusEmulator", "ServoState", "PtyBridge", "in_process"]
