"""Physical sanity of the height-field sand model."""
import math

import numpy as np
import pytest

from diffusivegrain.sim.config import SandConfig, SimConfig
from diffusivegrain.sim.sand import SandBed
from diffusivegrain.sim.world import SimWorld


def world(slope, seed=0):
    w = SimWorld(SimConfig(), slope, np.random.default_rng(seed))
    w.groom()
    return w


@pytest.mark.parametrize("slope", [16.0, 20.0, 24.0])
def test_idle_groomed_slope_stays_put(slope):
    w = world(slope)
    before = w.sand.h.copy()
    for _ in range(20):  # idle: nothing excavates, the perturbed groomed surface must not creep
        it, moved = w.sand.settle()
        assert moved == 0.0
    np.testing.assert_array_equal(w.sand.h, before)


def test_volume_is_conserved_through_excavation_and_avalanche():
    w = world(20.0)
    from diffusivegrain.sim.obstacles import Obstacle

    w.place_obstacle(Obstacle.make(300, 340, "hemisphere", 25, 0))
    v0 = w.sand.volume_mm3
    w.carve_leg(300, 270, math.pi / 2, 10.0)
    w.settle()
    assert w.sand.volume_mm3 + w.sand.lost_mm3 == pytest.approx(v0, abs=1e-3 * abs(w.sand.dx**2))


def test_sand_thrown_out_of_the_tank_is_counted_as_lost():
    w = world(20.0)
    v0 = w.sand.volume_mm3
    w.carve_leg(300, 40, math.pi / 2, 10.0)  # throws backward, past the down-slope wall
    assert w.sand.lost_mm3 > 0
    assert w.sand.volume_mm3 + w.sand.lost_mm3 == pytest.approx(v0, abs=1e-6)


def disturbed_area(slope):
    w = world(slope, seed=3)
    h0 = w.sand.h.copy()
    w.carve_leg(300, 250, math.pi / 2, 10.0)
    w.settle()
    up = w.sand.h - h0
    rows = np.nonzero((np.abs(up) > 0.5).any(axis=1))[0]
    return float((np.abs(up) > 0.5).sum()), float(rows.max() * w.sand.dx)


def test_runout_grows_with_slope():
    (a16, top16), (a20, top20), (a24, top24) = (disturbed_area(s) for s in (16.0, 20.0, 24.0))
    assert a16 < a20 < a24
    assert top16 <= top20 < top24  # the avalanche retrogresses further up-slope on steeper slopes


def test_hysteresis_between_repose_and_max_stability():
    cfg = SandConfig()
    bed = SandBed((200, 200), 5.0, 0.0, cfg.angle_of_repose_deg, cfg.angle_max_stability_deg, 5.0)
    y = (np.arange(bed.ny) + 0.5) * bed.dx
    for angle, should_move in ((cfg.angle_of_repose_deg + 2, False), (cfg.angle_max_stability_deg + 4, True)):
        bed.h[:] = np.tan(math.radians(angle)) * (200 - y)[:, None]  # a pile face at `angle`
        bed.flowing[:] = 0
        _, moved = bed.settle()
        assert (moved > 0) == should_move, angle
    steep = np.diff(bed.h[:, bed.nx // 2]) / bed.dx
    assert math.degrees(math.atan(np.abs(steep).max())) < cfg.angle_max_stability_deg


def test_nothing_runs_away_at_24_deg():
    """Repeated excavation on the steepest slope: the avalanche stops, its deposit stays a bounded
    run-out that never reaches the bottom wall, and up-slope it only strips a thin layer.

    24 deg is above the thick-layer stopping angle theta_1 = 20.9 deg, so the failure retrogresses
    up-slope (Daerr & Douady's up-slope propagating avalanche) until the moving layer is thinner
    than h_stop(24 deg) ~ 1.2 mm: a sheet a few h_stop thick, not a collapse of the slope."""
    extent = {}
    for slope in (20.0, 24.0):
        w = world(slope, seed=3)
        h0 = w.sand.h.copy()
        v0 = w.sand.volume_mm3
        for _ in range(3):
            w.carve_leg(300, 400, math.pi / 2, 10.0)
            w.settle()
            assert not w.sand.is_flowing()
        assert w.sand.volume_mm3 + w.sand.lost_mm3 == pytest.approx(v0, abs=1e-3 * w.sand.dx**2)
        d = w.sand.h - h0
        moved = np.abs(d) > 0.5
        rows = np.nonzero(moved.any(axis=1))[0] * w.sand.dx
        far_up = d[int(round(500 / w.sand.dx)):]  # 10 cm and more up-slope of the leg
        extent[slope] = (rows.min(), int(moved.sum()), float(-far_up.min()))
    lo24, area24, strip24 = extent[24.0]
    assert lo24 >= 60.0  # the deposit ends above the bottom wall (y = 0): nothing piles up there
    assert extent[20.0][0] > lo24 and area24 < 2 * extent[20.0][1]  # longer on 24 deg, but bounded
    assert strip24 < 5.0 and extent[20.0][2] < 0.5  # a thin sheet (~3 h_stop) on 24 deg, none on 20 deg


def _sand_past_a_rock(with_rock: bool) -> tuple[float, float, float]:
    """A heap released up-slope of a fixed rock: sand reaching the rock's shadow (the strip right
    below it), and the volumes before and after."""
    from diffusivegrain.sim.obstacles import Obstacle, rock_map

    cfg = SandConfig()
    bed = SandBed((300, 300), 5.0, 20.0, cfg.angle_of_repose_deg, cfg.angle_max_stability_deg, 5.0,
                  relax=cfg.relax, tol_mm=cfg.tol_mm, thin_stop_angle_deg=cfg.thin_flow_stop_angle_deg,
                  h_stop_length_mm=cfg.h_stop_length_mm, stop_rule=cfg.stop_rule)
    X, Y = np.meshgrid((np.arange(bed.nx) + 0.5) * 5.0, (np.arange(bed.ny) + 0.5) * 5.0)
    bed.h[:] = np.clip(25.0 - np.hypot(X - 150, Y - 230) * 0.6, 0, None)  # a 25 mm heap
    v0 = bed.volume_mm3
    rocks = rock_map([Obstacle.make(150, 170, "hemisphere", 30, 0)], bed.h, 5.0) if with_rock else None
    bed.seed_unstable()
    bed.relax(rocks)
    shadow = (np.abs(X - 150) < 15) & (Y > 95) & (Y < 135)
    return float(bed.h[shadow].sum() * 25.0), v0, bed.volume_mm3


def test_a_rock_shields_the_sand_behind_it():
    behind_free, v0, v1 = _sand_past_a_rock(False)
    behind_rock, w0, w1 = _sand_past_a_rock(True)
    assert behind_free > 300.0  # the heap's runout reaches the strip on bare sand
    assert behind_rock < 0.5 * behind_free  # the rock stops it or sends it round
    assert v1 == pytest.approx(v0) and w1 == pytest.approx(w0)


def test_a_dropped_heap_rests_at_the_angle_of_repose():
    w = SimWorld(SimConfig(), 0.0, np.random.default_rng(0))
    X, Y = np.meshgrid((np.arange(w.sand.nx) + 0.5) * w.sand.dx, (np.arange(w.sand.ny) + 0.5) * w.sand.dx)
    w.sand.h[:] = np.clip(60.0 - np.hypot(X - 300, Y - 300), 0, None) * 2.0  # a 63 deg, 120 mm cone
    v0 = w.sand.volume_mm3
    w.sand.settle()
    gy, gx = np.gradient(w.sand.h, w.sand.dx)
    flank = (w.sand.h > 3.0) & (w.sand.h < w.sand.h.max() - 3.0)
    angle = math.degrees(math.atan(np.median(np.hypot(gx, gy)[flank])))
    assert 21.0 <= angle <= 23.0  # glass beads: 21-23 deg for a heap's face
    assert w.sand.volume_mm3 == pytest.approx(v0)


def _pit_deposit(stop_rule: str, relax: float, tol_mm: float) -> np.ndarray:
    cfg = SandConfig()
    bed = SandBed((300, 300), 5.0, 20.0, cfg.angle_of_repose_deg, cfg.angle_max_stability_deg, 5.0, relax=relax,
                  tol_mm=tol_mm, thin_stop_angle_deg=cfg.thin_flow_stop_angle_deg,
                  h_stop_length_mm=cfg.h_stop_length_mm, stop_rule=stop_rule)
    bed.h[28:32, 25:35] -= 20.0  # a pit 20 mm deep, 50 x 20 mm, mid-bed
    v0 = bed.volume_mm3
    bed.seed_unstable()
    bed.relax()
    assert not bed.is_flowing() and bed.volume_mm3 == pytest.approx(v0, abs=1e-6)
    return bed.h


@pytest.mark.parametrize("stop_rule, tol_mm, same", [("excess", 0.025, True), ("outflow", 0.01, False)])
def test_with_the_excess_stop_rule_the_deposit_does_not_depend_on_the_pseudo_time_step(stop_rule, tol_mm, same):
    """relax 0.2 and 0.7 settle a pit alike when a cell stops by the excess a full relaxation would
    move; by its outflow per iteration (which relax scales) the deposit depends on relax."""
    a, b = _pit_deposit(stop_rule, 0.2, tol_mm), _pit_deposit(stop_rule, 0.7, tol_mm)
    changed = (np.abs(a) > 0.5) | (np.abs(b) > 0.5)
    alike = (np.abs(a - b)[changed].mean() < 0.2
             and abs(int((np.abs(a) > 0.5).sum()) - int((np.abs(b) > 0.5).sum())) <= 0.05 * changed.sum())
    assert alike == same
