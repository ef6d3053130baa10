"""raw/manifest.json: a session that captures some protocols keeps the other protocols' entries."""
import hashlib

from diffusivegrain.capture import build_plan, run_capture
from diffusivegrain.raw import load_manifest
from diffusivegrain.sim import SimConfig, SimRig

PROTOCOLS = {
    "manipulator": {"both_legs_per_orientation": 1, "single_leg_per_orientation": 0, "steps": 1,
                    "orientations_deg": [0]},
    "robot": {"af_per_orientation": 1, "other_per_orientation": 0, "steps": 1, "orientations_deg": [0]},
}


def _plan(*names):
    return build_plan({"seed": 0, "slope_deg": 20.0, "protocols": {n: PROTOCOLS[n] for n in names}})


def _digests(root):
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file() and p.name != "manifest.json"}


def test_a_robot_only_session_keeps_the_manipulator_entries(tmp_path):
    with SimRig(SimConfig()) as rig:
        first = run_capture(rig, _plan("manipulator"), tmp_path, "smoke", progress=False)
        before = _digests(tmp_path)
        second = run_capture(rig, _plan("robot"), tmp_path, "smoke", progress=False)
    man = load_manifest(tmp_path)
    assert man["protocols"] == {"manipulator": first.captured, "robot": second.captured}
    assert set(man["sources"]) == {"manipulator", "robot"} and man["sources"]["robot"]["size"] == "smoke"
    after = _digests(tmp_path)
    assert {k: after[k] for k in before} == before  # the manipulator trials are untouched


def test_recapturing_a_protocol_replaces_its_own_list(tmp_path):
    with SimRig(SimConfig()) as rig:
        run_capture(rig, _plan("manipulator", "robot"), tmp_path, "smoke", progress=False)
        again = run_capture(rig, _plan("robot"), tmp_path, "default", progress=False)
    man = load_manifest(tmp_path)
    assert man["protocols"]["robot"] == again.skipped and len(man["protocols"]["manipulator"]) == 1
    assert man["sources"]["robot"]["size"] == "default" and man["sources"]["manipulator"]["size"] == "smoke"
