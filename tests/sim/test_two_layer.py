"""Sanity checks of the two-layer flow (sim/two_layer.py): rest, growth, conservation, isotropy, riding."""
import dataclasses
import math

import numpy as np
import pytest

from diffusivegrain.sim import SimConfig
from diffusivegrain.sim.obstacles import Obstacle
from diffusivegrain.sim.two_layer import TwoLayerBed
from diffusivegrain.sim.world import SimWorld

CFG = SimConfig()
TWO_LAYER = dataclasses.replace(CFG, sand=dataclasses.replace(CFG.sand, flow_model="two_layer"))


def bed(slope_deg: float, size=(300.0, 300.0)) -> TwoLayerBed:
    s = TWO_LAYER.sand
    return TwoLayerBed(size, s.grid_mm, slope_deg, s.angle_of_repose_deg, s.angle_max_stability_deg,
                       s.thin_flow_stop_angle_deg, s.h_stop_length_mm, s.rolling_speed, s.exchange_rate,
                       s.release_rate)


def pour(b: TwoLayerBed, rows: slice, cols: slice, depth_mm: float) -> None:
    b.add_rolling(rows, cols, np.full((rows.stop - rows.start, cols.stop - cols.start), depth_mm))


@pytest.mark.parametrize("slope", [0.0, 16.0, 20.0])
def test_a_rolling_layer_on_a_bed_below_repose_comes_to_rest(slope):
    b = bed(slope)
    pour(b, slice(40, 45), slice(28, 33), 6.0)  # edges steeper than maximum stability
    steps, rolled = b.settle()
    assert rolled > 0
    assert steps < b.max_steps
    assert not b.is_flowing()
    assert b.r.max() == 0.0  # every rolling grain captured


@pytest.mark.parametrize("slope, erodes", [(24.0, True), (16.0, False)])
def test_a_thick_rolling_layer_erodes_a_bistable_bed_and_is_captured_by_a_shallow_one(slope, erodes):
    """Between the thick-layer angle and maximum stability (Daerr & Douady 1999) a thick rolling
    layer erodes the static bed beneath it; below the thick-layer angle it deposits."""
    b = bed(slope)
    pour(b, slice(30, 50), slice(20, 40), 3.0)
    bed0 = (b.h - b.r)[40, 30]
    b.relax(max_iters=3)
    change = (b.h - b.r)[40, 30] - bed0
    assert (change < -1e-3) if erodes else (change > 1e-3)


def test_a_static_face_steeper_than_maximum_stability_fails_by_itself():
    b = bed(0.0)
    X = (np.arange(b.nx) + 0.5) * b.dx
    b.h[:] = np.clip(150.0 - X, 0.0, None) * math.tan(math.radians(40.0))  # a 40 deg face, no rolling grains
    b.seed_unstable()
    b.relax(max_iters=2)
    assert b.r.sum() > 0.0  # released grains
    b.settle()
    gx = np.diff(b.h, axis=1) / b.dx
    assert np.degrees(np.arctan(np.abs(gx).max())) < TWO_LAYER.sand.angle_max_stability_deg + 2.0


def test_volume_is_conserved_with_the_rolling_layer_counted():
    w = SimWorld(TWO_LAYER, 20.0, np.random.default_rng(3))
    w.groom()
    w.carve_leg(300.0, 300.0, math.pi / 2, TWO_LAYER.leg.hub_height_mm)
    v0 = w.sand.volume_mm3 + w.sand.lost_mm3
    for _ in range(4):  # mid-flow: part of the sand is rolling
        w.sand.relax(max_iters=5)
        assert w.sand.r.sum() > 0
        assert w.sand.volume_mm3 + w.sand.lost_mm3 == pytest.approx(v0, abs=1e-6 * abs(v0) + 1e-6)
    w.settle()
    assert w.sand.volume_mm3 + w.sand.lost_mm3 == pytest.approx(v0, abs=1e-6 * abs(v0) + 1e-6)


def test_a_disturbance_on_a_level_bed_spreads_round():
    b = bed(0.0)
    c = b.nx // 2
    X, Y = np.meshgrid(np.arange(b.nx) - c + 0.5, np.arange(b.ny) - c + 0.5)
    b.h[:] = np.clip(6.0 - np.hypot(X, Y), 0.0, None) * 4.0  # a steep cone, 6 cells across
    b.seed_unstable()
    b.settle()
    h = b.h
    np.testing.assert_allclose(h, h.T, atol=1e-9)  # x <-> y
    np.testing.assert_allclose(h, h[::-1, ::-1], atol=1e-9)
    rho = np.hypot(X, Y)
    edge = rho[h > 0.5]
    # the foot of the pile along the axes and along the diagonals lies within one cell
    on_axis = rho[(h > 0.5) & ((np.abs(X) < 1) | (np.abs(Y) < 1))].max()
    on_diag = rho[(h > 0.5) & (np.abs(np.abs(X) - np.abs(Y)) < 1)].max()
    assert abs(on_axis - on_diag) <= 1.0
    assert edge.max() > 6.0  # it did spread


def test_a_hemisphere_on_flowing_sand_rides_it_and_granite_lags():
    moved = {}
    for kind, fill in (("light", 0.25), ("granite", None)):
        # the mechanism at a light print and a low resistive-force coefficient: the identified
        # values (calibrated under the relaxation flow) keep a hemisphere put in this experimental flow
        cfg = dataclasses.replace(TWO_LAYER, obstacle=dataclasses.replace(TWO_LAYER.obstacle, print_fill=fill or 1.0,
                                                                          rft_n_cm3=0.05))
        w = SimWorld(cfg, 20.0, np.random.default_rng(5))
        w.groom()
        ob = Obstacle.make(300.0, 300.0, "hemisphere", 25.0, 0, cfg.obstacle)
        if fill is None:
            ob.density_g_cm3 = cfg.obstacle.rock_density_g_cm3
        w.place_obstacle(ob)
        # a thick rolling layer around and up-slope of it
        rows, cols = slice(50, 72), slice(52, 68)
        w.sand.add_rolling(rows, cols, np.full((22, 16), 4.0))
        x0, y0 = ob.x, ob.y
        w.settle()
        moved[kind] = (ob.x - x0, ob.y - y0)
    light, heavy = moved["light"], moved["granite"]
    assert light[1] < -2.0  # carried down-slope
    assert abs(light[0]) < abs(light[1])
    assert math.hypot(*heavy) < 0.5 * math.hypot(*light)
