"""Deploy: the simulator reaches an easy target; the real-rig code path runs against the device
emulators with a file-playback camera (a recording of simulator frames); every abort path leaves
every servo halted and limp."""
import os
import signal
from pathlib import Path

import pytest
import yaml

from diffusivegrain import deploy as deploy_mod
from diffusivegrain.config import load_params, read_raw_params
from diffusivegrain.planning import CostWeights
from diffusivegrain.raw import RawTrial
from diffusivegrain.raw.format import INCOMPLETE_DIR
from diffusivegrain.rig.base import ActionCommand
from diffusivegrain.rig.emulators import realsense_synth
from diffusivegrain.rig.emulators.bench import EmulatedBench
from diffusivegrain.rig.emulators.lss_bus import LIMP, SAFE_MODE
from diffusivegrain.rig.errors import OperatorAbort
from diffusivegrain.rig.real_rig import RealRig
from diffusivegrain.rig.transport import ScaledClock
from diffusivegrain.sim import SimConfig, SimRig
from diffusivegrain.tasks.trials import policy_trials

from planning.doubles import KinematicModel

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def params(tmp_path, monkeypatch):
    raw = read_raw_params(REPO / "params.yaml")
    raw["size"] = "smoke"
    raw["deploy"].update({"task": "locomotion", "index": 0, "max_steps": 3, "out_dir": str(tmp_path / "runs")})
    raw["sizes"]["smoke"]["deploy"] = {}
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(raw))
    monkeypatch.chdir(tmp_path)
    return load_params("params.yaml")


def _halted(bench) -> None:
    for s in bench.all_servos():
        assert s.status in (LIMP, SAFE_MODE) and s.wheel_dds == 0, f"servo {s.servo_id} status {s.status}"
        if any(c.startswith("WD") for c in s.commands):  # it moved: halted, then limp, after its last wheel command
            last = max(i for i, c in enumerate(s.commands) if c.startswith("WD"))
            tail = s.commands[last + 1:]
            assert "H" in tail and "L" in tail[tail.index("H"):], f"servo {s.servo_id}: {s.commands[-6:]}"


def test_sim_deploy_reaches_an_easy_locomotion_target(params):
    params["deploy"]["max_steps"] = 20
    params["deploy"]["index"] = 4  # easy: the target 19 cm nearly straight ahead (start heading -3 deg)
    params["policy"]["geometry"]["locomotion"]["hazards"] = 0  # and nothing in the way
    said = []
    rec = deploy_mod.deploy(params, SimRig(SimConfig()), KinematicModel(), "k" * 16, real=False, say=said.append)
    assert rec["success"] and rec["gt_success"] and rec["stop_reason"] == "success"
    trial = RawTrial(rec["path"])
    assert trial.meta["rig"]["type"] == "sim" and len(trial.steps) == rec["steps"] >= 1
    assert all("plan" in s for s in trial.steps)
    assert said[0].startswith("deploy: locomotion #4") and "success (images): True" in said[-1]


@pytest.fixture
def sim_recording(params, tmp_path, monkeypatch):
    """A RealSense recording of the simulator running the deploy trial (AF actions)."""
    trial = policy_trials("locomotion", 1, params["policy"]["seed"], 20.0, "DiffusiveGRAIN", params["policy"],
                          CostWeights())[0]
    frames = []
    with SimRig(SimConfig()) as rig:
        rig.reset(trial.spec.setup)
        frames.append(rig.observe().depth)
        for _ in range(5):
            rig.execute(ActionCommand("AF"))
            frames.append(rig.observe().depth)
    monkeypatch.setattr(realsense_synth, "synthetic_depth", lambda w, h, k, base_mm=600: frames[min(k, len(frames) - 1)])
    return realsense_synth.write_synthetic_db3(tmp_path / "sim.db3", n_frames=len(frames) + 6)


def _real_rig(bench, clock, answers):
    asked = []

    def prompt(text):
        asked.append(text)
        a = answers(text, len(asked))
        return a

    rig = RealRig(bench.config(), prompt=prompt, say=lambda s: None, transports=bench.transports, clock=clock)
    return rig, prompt, asked


def test_real_rig_deploy_runs_steps_through_the_devices(params, sim_recording):
    clock = ScaledClock(25.0)
    with EmulatedBench(pty=False, clock=clock, db3=sim_recording, manipulator=False, homing_s=0.2) as bench:
        rig, prompt, asked = _real_rig(bench, clock, lambda t, n: "yes" if t.startswith("Type yes") else "")
        rec = deploy_mod.deploy(params, rig, KinematicModel(), "k" * 16, real=True, prompt=prompt, say=lambda s: None)
        trial = RawTrial(rec["path"])
        assert trial.meta["rig"]["type"] == "real" and len(trial.steps) >= 1
        assert any(t.startswith("Press Enter when the setup is ready") for t in asked)  # the rig's operator flow
        assert sum(t.startswith("step ") for t in asked) == max(len(trial.steps) - 1, 0)  # asked between steps
        assert all(st["commanded"]["legs"] for st in trial.steps)  # the servos were driven
        _halted(bench)


def test_operator_declines_the_start_nothing_moves(params, sim_recording):
    clock = ScaledClock(25.0)
    with EmulatedBench(pty=False, clock=clock, db3=sim_recording, manipulator=False, homing_s=0.2) as bench:
        rig, prompt, _ = _real_rig(bench, clock, lambda t, n: "no")
        with pytest.raises(OperatorAbort):
            deploy_mod.deploy(params, rig, KinematicModel(), "k" * 16, real=True, prompt=prompt, say=lambda s: None)
        assert not any(c.startswith("WD") for s in bench.all_servos() for c in s.commands)
        _halted(bench)
    assert not list(Path(params["deploy"]["out_dir"]).glob("*/*/*/trial.json"))


def test_abort_between_steps_stops_and_halts(params, sim_recording):
    clock = ScaledClock(25.0)
    with EmulatedBench(pty=False, clock=clock, db3=sim_recording, manipulator=False, homing_s=0.2) as bench:
        rig, prompt, _ = _real_rig(bench, clock,
                                   lambda t, n: "yes" if t.startswith("Type yes") else ("q" if t.startswith("step 1") else ""))
        rec = deploy_mod.deploy(params, rig, KinematicModel(), "k" * 16, real=True, prompt=prompt, say=lambda s: None)
        assert rec["stop_reason"] == "operator_abort" and rec["steps"] == 1
        _halted(bench)


def test_sigterm_mid_run_halts_every_servo_and_keeps_the_frames(params, sim_recording):
    clock = ScaledClock(25.0)

    def answers(text, n):
        if text.startswith("Type yes"):
            return "yes"
        if text.startswith("step 1"):
            os.kill(os.getpid(), signal.SIGTERM)  # as `kill <pid>` from another shell
        return ""

    previous = signal.getsignal(signal.SIGTERM)
    with EmulatedBench(pty=False, clock=clock, db3=sim_recording, manipulator=False, homing_s=0.2) as bench:
        rig, prompt, _ = _real_rig(bench, clock, answers)
        with pytest.raises(KeyboardInterrupt):
            deploy_mod.deploy(params, rig, KinematicModel(), "k" * 16, real=True, prompt=prompt, say=lambda s: None)
        _halted(bench)
    assert signal.getsignal(signal.SIGTERM) == previous  # the handler is restored
    kept = list(Path(params["deploy"]["out_dir"]).glob(f"*/{INCOMPLETE_DIR}/*"))
    assert len(kept) == 1 and (kept[0] / "INCOMPLETE.txt").exists()
