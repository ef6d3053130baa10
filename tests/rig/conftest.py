"""Fixtures: a synthetic RealSense .db3 (written once per session) and emulated benches."""
from __future__ import annotations

import pytest

from diffusivegrain.rig.emulators.bench import EmulatedBench
from diffusivegrain.rig.emulators.realsense_synth import write_synthetic_db3
from diffusivegrain.rig.transport import ScaledClock

SPEED = 25.0  # emulated time runs 25x faster: one 2 s leg turn takes 80 ms
FAST_GANTRY = {110: 6000.0, 111: 6000.0, 120: 500.0, 121: 500.0}  # a tuned machine: keeps the tests short


@pytest.fixture(scope="session")
def db3(tmp_path_factory):
    """848x480 z16, 1 mm units, 10 frames of the known pattern ``synthetic_depth``."""
    return write_synthetic_db3(tmp_path_factory.mktemp("rs") / "synthetic.db3", n_frames=10)


@pytest.fixture(scope="session")
def db3_color(tmp_path_factory):
    return write_synthetic_db3(tmp_path_factory.mktemp("rsc") / "synthetic_color.db3", n_frames=6, color=True)


@pytest.fixture
def clock():
    return ScaledClock(SPEED)


@pytest.fixture
def bench(db3, clock):
    """Every device in-process."""
    with EmulatedBench(pty=False, clock=clock, db3=db3, homing_s=0.2, grbl_settings=FAST_GANTRY) as b:
        yield b


@pytest.fixture
def pty_bench(db3, clock):
    """Every serial device behind its own pty (real serial.Serial)."""
    with EmulatedBench(pty=True, clock=clock, db3=db3, homing_s=0.2, grbl_settings=FAST_GANTRY) as b:
        yield b


def auto_confirm(log: list[str] | None = None):
    def prompt(text: str) -> str:
        if log is not None:
            log.append(text)
        return ""
    return prompt
