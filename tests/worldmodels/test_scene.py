"""Reading a predicted image: obstacles carried from the state it was predicted from."""
import numpy as np

from diffusivegrain.vision import TankGrid, poses_from_height
from diffusivegrain.worldmodels.scene import RECOVER_RADIUS_MM, observe

from .scene import render

GRID = TankGrid(96)


def soft_obstacle(h: np.ndarray, grid: TankGrid, xy, peak_mm: float, radius_mm: float = 30.0) -> np.ndarray:
    """A moved obstacle as a diffusion model tends to draw it: lower and wider than the real one."""
    X, Y = grid.xy_mm()
    u = np.hypot(X - xy[0], Y - xy[1]) / radius_mm
    return np.maximum(h, np.where(u < 1, peak_mm * np.sqrt(np.clip(1 - u * u, 0, None)), 0.0)).astype(np.float32)


def test_an_obstacle_the_detector_misses_is_found_near_where_it_was():
    previous = np.array([[300.0, 400.0], [150.0, 200.0]])
    h = render(GRID, obstacles=[(150.0, 200.0)])  # the second stays put, clearly visible
    h = soft_obstacle(h, GRID, (300.0, 365.0), peak_mm=9.0)  # the first slid 35 mm down-slope, faint
    assert len(poses_from_height(h, GRID.mm_per_px)["obstacles"]) == 1  # below the detector's peak threshold
    got = observe(h, GRID.mm_per_px, previous=previous).obstacles
    assert np.hypot(*(got[0] - [300.0, 365.0])) < 8.0
    assert np.hypot(*(got[1] - [150.0, 200.0])) < 4.0
    assert len(observe(h, GRID.mm_per_px).obstacles) == 1  # without the prior: the detector alone


def test_nothing_near_where_it_was_leaves_it_in_place():
    previous = np.array([[300.0, 400.0]])
    far = (300.0, 400.0 - RECOVER_RADIUS_MM - 40.0)
    h = soft_obstacle(np.zeros(GRID.shape, np.float32), GRID, far, peak_mm=9.0)
    got = observe(h, GRID.mm_per_px, previous=previous).obstacles
    assert np.allclose(got, previous)
    flat = observe(np.zeros(GRID.shape, np.float32), GRID.mm_per_px, previous=previous).obstacles
    assert np.allclose(flat, previous)
