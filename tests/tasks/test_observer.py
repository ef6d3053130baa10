"""The closed loop's observation: vision poses on its grid, the image at the model's grid, and
obstacle identities kept from frame to frame."""
import numpy as np

from diffusivegrain.rig.base import ActionCommand, ObstacleSpec, TrialSetup
from diffusivegrain.sim import SimConfig, SimRig
from diffusivegrain.tasks.closed_loop import Observer
from diffusivegrain.vision import TankGrid

SETUP = TrialSetup("robot", 20.0, (ObstacleSpec(200.0, 420.0), ObstacleSpec(420.0, 380.0), ObstacleSpec(300.0, 300.0)),
                   0.0, (300.0, 140.0), 5)


def test_observer_reads_poses_resamples_to_the_model_grid_and_keeps_obstacle_order():
    with SimRig(SimConfig()) as rig:
        rig.reset(SETUP)
        obs = Observer(TankGrid(96))
        s0 = obs(rig.observe(), rig.calibration())
        rig.execute(ActionCommand("AF"))
        s1 = obs(rig.observe(), rig.calibration())
        truth = [(o["x"], o["y"]) for o in rig.ground_truth()["obstacles"]]
    assert s0.height_mm.shape == (96, 96) and s0.extras["robot_mask"].shape == (96, 96)
    assert s0.mm_per_px == 600.0 / 96 and s0.extras["robot_mask"].any()
    assert np.hypot(*(s0.robot[:2] - np.array([300.0, 140.0]))) < 10.0
    assert len(s0.obstacles) == len(s1.obstacles) == 3
    # obstacle i of the second state is obstacle i of the first (tracked, not re-sorted)
    assert np.all(np.linalg.norm(s1.obstacles - s0.obstacles, axis=1) < 40.0)
    for o in s1.obstacles:
        assert min(np.hypot(o[0] - x, o[1] - y) for x, y in truth) < 10.0


def test_a_track_in_view_takes_a_detection_before_one_the_robot_may_hide():
    from diffusivegrain.tasks.closed_loop import update_tracks
    tracked = np.array([[300.0, 330.0], [300.0, 250.0]])  # in view; beside the robot (occluded)
    seen = np.array([[300.0, 235.0]])  # the first came down 95 mm, the second is hidden
    out = update_tracks(tracked, seen, np.array([False, True]))
    assert np.allclose(out, [[300.0, 235.0], [300.0, 250.0]])  # nearest-first would have swapped them


def test_a_track_gone_from_view_moves_to_where_the_robot_hides_it_an_occluded_one_stays():
    from diffusivegrain.tasks.closed_loop import update_tracks
    tracked = np.array([[300.0, 330.0], [300.0, 250.0], [100.0, 500.0]])
    hide = lambda p: np.array([300.0, 270.0]) if p[1] > 300 and p[0] > 200 else None
    out = update_tracks(tracked, np.zeros((0, 2)), np.array([False, True, False]), hide)
    assert np.allclose(out, [[300.0, 270.0], [300.0, 250.0], [100.0, 500.0]])  # far from the robot: kept
