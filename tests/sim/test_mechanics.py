"""Rigid-body mechanics of the obstacles and the robot's traction: mass, friction, contacts, slip."""
import math

import numpy as np
import pytest

from diffusivegrain.rig import ActionCommand, ObstacleSpec, TrialSetup
from diffusivegrain.sim import SimConfig, SimRig
from diffusivegrain.sim.config import ObstacleConfig
from diffusivegrain.sim.obstacles import Obstacle, collide, impact


def test_mass_follows_size_and_make_up():
    solid = Obstacle.make(0, 0, "hemisphere", 25.0, 0, ObstacleConfig(print_fill=1.0))
    assert solid.mass_g == pytest.approx(2 / 3 * math.pi * 25.0**3 * 1.24e-3)  # 40.6 g of PLA
    printed = Obstacle.make(0, 0, "hemisphere", 25.0, 0, ObstacleConfig(print_fill=0.25))
    assert printed.mass_g == pytest.approx(0.25 * solid.mass_g)
    rock = Obstacle.make(0, 0, "rock", 25.0, 3)
    assert rock.density_g_cm3 == 2.65 and rock.mass_g > printed.mass_g


def test_an_impact_conserves_momentum_and_follows_the_restitution():
    a, b = Obstacle(100.0, 100.0, 20.0), Obstacle(100.0, 141.0, 20.0)  # 1 mm apart along +y
    for e in (0.0, 0.5, 1.0):
        d = impact([a, b], 0, 0.0, 1.0, 10.0, e)
        v_a = math.copysign(math.sqrt(abs(d[0, 1] - 1.0)), d[0, 1] - 1.0)  # slide length = v^2
        v_b = math.sqrt(d[1, 1])
        v0 = math.sqrt(10.0 - 1.0)
        assert v_a + v_b == pytest.approx(v0)  # equal masses: momentum
        assert v_b - v_a == pytest.approx(e * v0)  # separation speed = e x approach speed
    assert impact([a, b], 0, 1.0, 0.0, 10.0, 0.5)[1].tolist() == [0.0, 0.0]  # moving away: no impact


def test_a_pushed_obstacle_stops_against_one_the_push_cannot_start():
    a, b = Obstacle(100.0, 100.0, 20.0), Obstacle(100.0, 140.0, 20.0)  # touching
    free = np.array([[0.0, 5.0], [0.0, 0.0]])
    d = free.copy()
    collide([a, b], d, damping=np.array([1.0, 0.0]), slack=np.array([0.0, 10.0]))  # needs 10 N, gets 5
    assert d.tolist() == [[0.0, 0.0], [0.0, 0.0]]
    d = free.copy()
    collide([a, b], d, damping=np.array([1.0, 0.0]), slack=np.array([0.0, 2.0]))  # 5 N push, 2 N to start
    assert d[0, 1] == pytest.approx(3.0) and d[1, 1] == pytest.approx(3.0)
    d = free.copy()
    collide([a, b], d, damping=np.array([1.0, 1.0]), slack=np.array([0.0, 0.0]))  # both dragged: share
    assert d[0, 1] == pytest.approx(2.5) and d[1, 1] == pytest.approx(2.5)


def lone_displacement(sim: dict, seed: int = 5) -> float:
    rig = SimRig(SimConfig.from_dict(sim))
    rig.connect()
    rig.reset(TrialSetup("manipulator", 20.0, (ObstacleSpec(300.0, 330.0),), 0.0, None, seed))
    o0 = rig.ground_truth()["obstacles"][0]
    rig.execute(ActionCommand("left", (375.0, 285.0), 0.0))
    o1 = rig.ground_truth()["obstacles"][0]
    return math.hypot(o1["x"] - o0["x"], o1["y"] - o0["y"])


def _flow_move(make_up: dict, cover: float, base_mm: float, push_mm: float = 0.0, moved_layer_mm: float = 0.0,
               slope: float = 20.0) -> float:
    """One chunk of the flow's force balance on a lone obstacle on a ``slope`` bed: the grains under a
    ``cover`` share of its footprint moved ``base_mm`` down-slope (footprint mean), the grains
    stopped at its rim ``push_mm``; the moving layer beside it is ``moved_layer_mm`` thick."""
    from diffusivegrain.sim.sand import FlowAtRocks
    from diffusivegrain.sim.world import SimWorld

    cfg = SimConfig.from_dict({"obstacle": make_up})
    world = SimWorld(cfg, slope, np.random.default_rng(0))
    world.place_obstacle(Obstacle.make(300.0, 300.0, "hemisphere", 25.0, 0, cfg.obstacle))
    world.sand.h_rest[:] = world.sand.h - moved_layer_mm
    flow = FlowAtRocks(np.array([[0.0, -(base_mm + push_mm)]]), np.array([[0.0, -base_mm]]), np.array([cover]))
    disp, _, _ = world._flow_mechanics(flow)
    return -float(disp[0, 1])


def test_grains_flowing_from_under_an_obstacle_carry_it_whatever_its_mass():
    """The base rests on the grains: where most of the footprint flows, the obstacle rides them
    (friction on the base is the drive, so the mass cancels); on a level bed, where little of it
    flows, the base on static sand holds it. On 20 deg the weight's down-slope part helps: a body
    5 deg short of sliding starts with a fifth of its base on flowing grains."""
    light, solid = {"print_fill": 0.25, "rft_n_cm3": 0.15}, {"print_fill": 1.0, "rft_n_cm3": 0.15}
    carried = _flow_move(light, cover=0.9, base_mm=9.0)  # the flowing cells' grains moved 10 mm
    assert 8.0 < carried <= 10.0
    assert _flow_move(solid, cover=0.9, base_mm=9.0) == pytest.approx(carried, rel=1e-6)
    assert _flow_move(light, cover=0.2, base_mm=2.0) > 0.0
    level = _flow_move(light, cover=0.9, base_mm=9.0, slope=0.0)
    assert 0.0 < level < 10.0
    assert _flow_move(light, cover=0.2, base_mm=2.0, slope=0.0) == 0.0
    deep = _flow_move({**light, "embed_mm": 8.0}, cover=0.9, base_mm=9.0, slope=0.0)  # below the flowing layer
    assert deep < level


def test_heavier_and_deeper_obstacles_resist_the_push_of_the_flow_more():
    """Sand stopped against an obstacle pushes its face (resistive force, no grains under it
    flow): the base friction and the burial resist, so mass and depth hold it back."""
    layer, rft = 6.0, {"rft_n_cm3": 0.15}
    light = _flow_move({"print_fill": 0.25, **rft}, cover=0.0, base_mm=0.0, push_mm=10.0, moved_layer_mm=layer)
    heavy = _flow_move({"print_fill": 1.0, **rft}, cover=0.0, base_mm=0.0, push_mm=10.0, moved_layer_mm=layer)
    buried = _flow_move({"print_fill": 0.25, "embed_mm": 7.0, **rft}, cover=0.0, base_mm=0.0, push_mm=10.0,
                        moved_layer_mm=layer)
    assert light > 1.0
    assert heavy < 0.8 * light and buried < 0.8 * light


def test_an_untouched_obstacle_rides_the_avalanche_up_slope_of_an_excavation():
    """At 20 deg an obstacle 80 mm up-slope of the gantry leg's hub, which the leg never touches,
    is carried down by the failing surface (the paper's title; the calibration target is the
    median over terrains, this is one terrain)."""
    rig = SimRig(SimConfig())
    rig.connect()
    rig.reset(TrialSetup("manipulator", 20.0, (ObstacleSpec(300.0, 330.0),), 0.0, None, 101))
    o0 = rig.ground_truth()["obstacles"][0]
    res = rig.execute(ActionCommand("left", (375.0, 250.0), 0.0, park_after=True))
    o1 = rig.ground_truth()["obstacles"][0]
    assert not any(e.startswith("leg_obstacle_contact") for e in res.events)
    assert o0["y"] - o1["y"] > 10.0


@pytest.mark.parametrize("slope", [16.0, 20.0, 24.0])
def test_an_obstacle_slides_where_its_support_is_steeper_than_its_base_friction(slope):
    """On a level-surfaced (groomed) bed the support's incline is the tank's: the obstacle holds
    with a friction angle just above the slope and slides just below it. The test is on the
    incline's tangent, so it fails if the along-surface gradient (the incline's sine) were used."""
    import dataclasses

    base = SimConfig()
    for friction, slides in ((slope + 0.4, False), (slope - 0.4, True)):
        cfg = dataclasses.replace(base, sand=dataclasses.replace(base.sand, obstacle_friction_deg=friction))
        rig = SimRig(cfg)
        rig.connect()
        rig.reset(TrialSetup("manipulator", slope, (ObstacleSpec(300.0, 300.0),), 0.0, None, 0))
        world = rig._require()
        world.sand.h[:] = world.sand.h.mean()  # a flat surface: only the tank's tilt remains
        sx, sy = world._support_slide(world.obstacles[0])
        assert (math.hypot(sx, sy) > 0.0) == slides, friction
        if slides:
            assert sy < 0.0 and abs(sx) < 1e-9  # straight down-slope


def test_the_simulator_defaults_are_the_configured_params():
    """Benchmarks and calibration build ``SimConfig()``; it must be the simulator the stages run."""
    from pathlib import Path

    from diffusivegrain.config import load_params

    params = load_params(Path(__file__).resolve().parents[2] / "params.yaml")
    assert SimConfig.from_dict(params["sim"]) == SimConfig()


def test_an_obstacle_on_the_furrow_is_ploughed_along():
    rig = SimRig(SimConfig())
    rig.connect()
    # 60 mm behind the hub, on the furrow the leg ploughs (not on its arc chord)
    rig.reset(TrialSetup("manipulator", 20.0, (ObstacleSpec(300.0, 220.0),), 0.0, None, 2))
    o0 = rig.ground_truth()["obstacles"][0]
    res = rig.execute(ActionCommand("left", (375.0, 280.0), 0.0))
    o1 = rig.ground_truth()["obstacles"][0]
    assert "leg_obstacle_contact:LF:0" in res.events
    assert o1["y"] < o0["y"] - 3.0  # moved backward, down the furrow


@pytest.mark.parametrize("slope", [25.0, 28.0, -1.0])
def test_slopes_the_model_cannot_represent_are_refused(slope):
    rig = SimRig(SimConfig())
    rig.connect()
    with pytest.raises(ValueError, match=r"sim\.sand\.max_slope_deg"):
        rig.reset(TrialSetup("robot", slope, (), 0.0, (300.0, 180.0), 0))


def test_the_robot_slips_more_as_the_slope_nears_repose():
    fore_aft = {}
    for slope in (16.0, 20.0, 24.0):
        rig = SimRig(SimConfig())
        rig.connect()
        rig.reset(TrialSetup("robot", slope, (), 0.0, (300.0, 180.0), 4))
        y0 = rig.ground_truth()["robot"][1]
        for _ in range(2):
            rig.execute(ActionCommand("AF"))
        fore_aft[slope] = rig.ground_truth()["robot"][1] - y0  # facing up-slope
    assert fore_aft[16.0] > fore_aft[20.0] > fore_aft[24.0] > 0


def _configured(params: dict, key: str) -> float:
    """The params value of an identified parameter: ``sim.<section>.<name>`` or ``pre_spacing.<name>``."""
    section, _, name = key.rpartition(".")
    if section == "pre_spacing":
        return params["capture"]["protocols"]["pre_spacing"][name]
    return params["sim"][section.split(".")[1]][name]


def test_identified_parameters_lie_inside_their_declared_bounds(monkeypatch):
    import importlib.util
    import sys
    from pathlib import Path

    from diffusivegrain.config import load_params

    root = Path(__file__).resolve().parents[2]
    spec = importlib.util.spec_from_file_location("calibrate_sim", root / "benchmarks" / "calibrate_sim.py")
    cal = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "calibrate_sim", cal)
    spec.loader.exec_module(cal)
    params = load_params(root / "params.yaml")
    for p in cal.PARAMS:
        value = _configured(params, p.key)
        assert p.low <= value <= p.high, p.key
        assert p.source


def test_the_committed_simulator_reports_describe_the_configured_simulator():
    """reports/simulator/ (docs/simulator.md) must be regenerated when the physics or an identified
    value changes: ``calibrate_sim.py --no-fit --json ...``, ``sim_reach.py --json ...`` and
    ``sand_tradeoff.py --json ...``."""
    import json
    from pathlib import Path

    from diffusivegrain.config import load_params
    from diffusivegrain.sim.rig import PHYSICS_VERSION

    root = Path(__file__).resolve().parents[2]
    cal = json.loads((root / "reports" / "simulator" / "calibration.json").read_text())
    reach = json.loads((root / "reports" / "simulator" / "reach.json").read_text())
    tradeoff = json.loads((root / "reports" / "simulator" / "sand_tradeoff.json").read_text())
    assert cal["physics_version"] == reach["physics_version"] == tradeoff["physics_version"] == PHYSICS_VERSION
    assert cal["values"] == "configured (params.yaml)"
    params = load_params(root / "params.yaml")
    for key, entry in cal["parameters"].items():
        assert entry["value"] == pytest.approx(_configured(params, key)), key
    assert reach["theta_1_deg"] == params["sim"]["sand"]["angle_of_repose_deg"]
    sand = params["sim"]["sand"]
    assert tradeoff["configured"] == {"theta_1_deg": sand["angle_of_repose_deg"],
                                      "theta_2_deg": sand["thin_flow_stop_angle_deg"],
                                      "h_stop_length_mm": sand["h_stop_length_mm"]}


def test_the_chassis_keeps_obstacles_out_from_under_it():
    """The chassis rides lower than an obstacle's top: one slid against the robot's front, or
    walked onto, ends beside the body's footprint, never under it (the camera must see it)."""
    rig = SimRig(SimConfig())
    rig.connect()
    # heading +y (up-slope); the obstacle's centre 10 mm inside the 150 mm chassis' front face
    rig.reset(TrialSetup("robot", 20.0, (ObstacleSpec(300.0, 300.0 + 75.0 - 10.0, "hemisphere", 22.0),),
                         0.0, (300.0, 300.0), 3))
    world = rig._require()
    ob = world.obstacles[0]
    ob.x, ob.y = 300.0, 365.0
    assert world.clear_robot_body() == [0]
    assert ob.y == pytest.approx(300.0 + 75.0 + ob.max_radius) and ob.x == pytest.approx(300.0)
    assert world.clear_robot_body() == []  # already clear: nothing moves
    pushed = False
    for _ in range(3):  # walk forward into it
        res = rig.execute(ActionCommand("AF"))
        pushed |= "chassis_obstacle_contact:0" in res.events
        gt = rig.ground_truth()
        rx, ry, phi = gt["robot"]
        o = gt["obstacles"][0]
        u = (o["x"] - rx) * math.sin(phi) - (o["y"] - ry) * math.cos(phi)
        v = (o["x"] - rx) * math.cos(phi) + (o["y"] - ry) * math.sin(phi)
        gap = math.hypot(max(abs(u) - 75.0, 0.0), max(abs(v) - 75.0, 0.0))
        assert gap >= o["radius"] - 1e-6
    assert pushed  # walking onto it is recorded as the chassis' contact
