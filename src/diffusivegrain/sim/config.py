"""Typed simulator configuration (params section ``sim``, params_stages.yaml)."""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class SandConfig:
    grid_mm: float = 5.0
    # Dry glass beads (the paper's 0.3 mm beads; its Phi = 20 deg is "close to the angle of repose",
    # Albert et al. 1997, Phys. Rev. E 56, R6271): thick flowing layers stop at theta_1 = 20.9 deg
    # (Forterre & Pouliquen 2003, J. Fluid Mech. 486, glass beads), the h_stop law's thick-layer
    # limit below. Thinner moving layers stop at steeper slopes.
    angle_of_repose_deg: float = 20.9  # thick flowing layers stop below this slope (theta_1)
    angle_max_stability_deg: float = 29.0  # static sand starts to flow above this slope
    # Steepest tank slope the model represents. Between the angle of repose and the angle of
    # maximum stability a groomed bed is metastable; above ~24 deg here grooming's relief sets off
    # tank-wide avalanches, so a steeper trial would silently run on another slope: refused.
    max_slope_deg: float = 24.0
    # Pouliquen's h_stop law for agitated sand: tan theta_stop(h) = tan theta_1 +
    # (tan theta_2 - tan theta_1) / (1 + h / L), h the moving-layer thickness, capped at
    # angle_max_stability_deg; theta_2 = 32.76 deg, L = 1.3 d (Forterre & Pouliquen 2003, glass
    # beads), L = 0.39 mm for d = 0.3 mm (h_stop = 1.2 mm at 24 deg). null/0: thickness-independent.
    thin_flow_stop_angle_deg: float = 32.76
    h_stop_length_mm: float | None = 0.39
    # relaxation: single-layer flow rule (sim/sand.py); two_layer: a rolling layer over a static bed
    # (sim/two_layer.py; not yet identified, so not the default: docs/simulator.md)
    flow_model: str = "relaxation"
    flow_depth_mm: float = 5.0  # relaxation: thickness of the flowing surface layer (~15 grain diameters)
    relax: float = 0.7  # relaxation: the share of a cell's excess slope it gives per iteration
    # relaxation: when a cell is at rest. outflow: its outflow in one iteration is below tol_mm;
    # excess: the excess height a full relaxation would move is below tol_mm (tol_mm / relax of the
    # outflow rule's), so relax is only the pseudo-time step (benchmarks/flow_numerics.py)
    stop_rule: str = "excess"
    tol_mm: float = 0.025
    obstacle_friction_deg: float = 28.74  # Coulomb friction of a rock/PLA base on glass beads; identified
    # two_layer: rolling grains drift at rolling_speed x |grad E| cells per step; exchange_rate: the
    # bed-rolling exchange per step per unit slope excess (BCRE's gamma, in steps); release_rate:
    # share of a static surface's excess height over maximum stability that fails per step
    rolling_speed: float = 0.7
    exchange_rate: float = 5.0
    release_rate: float = 0.5
    bulk_density_g_cm3: float = 1.5  # two_layer: packed glass beads; a lighter body floats on the flow
    groom_amplitude_mm: float = 1.0  # random perturbation of the groomed surface
    groom_wavelength_mm: float = 60.0


@dataclass(frozen=True)
class ObstacleConfig:
    """Make-up and mechanics of the obstacles (declared bounds and sources: benchmarks/calibrate_sim.py)."""

    pla_density_g_cm3: float = 1.24  # printed hemispheres: PLA (NatureWorks Ingeo 4043D datasheet)
    print_fill: float = 0.45  # solid fraction of a printed hemisphere (walls + infill); identified
    rock_density_g_cm3: float = 2.65  # irregular rocks: granite
    embed_mm: float = 2.0  # burial of a placed obstacle below the sand surface; identified
    # granular resistive-force coefficient (Li, Zhang & Goldman 2013): horizontal stress per depth
    # on a face moving through the sand; drag of the flowing layer and resistance of the buried
    # part are F = rft_n_cm3 * width * depth^2 / 2; identified
    rft_n_cm3: float = 0.02
    restitution: float = 0.3  # obstacle-obstacle impacts in sand: estimate, not identified


@dataclass(frozen=True)
class LegConfig:
    radius_mm: float = 30.0  # C-leg, 6.0 cm diameter
    width_mm: float = 15.0
    hub_height_mm: float = 10.0  # rotation centre above the sand
    effective_length_mm: float = 120.0  # effective action region along the heading (paper Sec. 4.1)
    plough_depth_mm: float = 8.0  # furrow depth behind the arc as the leg leaves the sand
    passes: int = 2  # the rotating leg re-digs sand that slides back into its path during a sweep
    pass_settle_chunks: int = 3
    throw_distance_mm: float = 25.0  # sand flung beyond the end of the furrow
    throw_spread_mm: float = 18.0


@dataclass(frozen=True)
class RobotConfig:
    width_mm: float = 150.0
    length_mm: float = 150.0
    leg_x_mm: float = 67.5  # lateral offset of leg centres
    leg_y_mm: float = 60.0  # fore-aft offset of leg centres
    stride_mm: float = 56.2  # forward travel of a rotating leg per interaction before slip; identified
    passive_drag_ratio: float = 6.45  # planted leg resistance / rotating (fluidising) leg resistance; identified
    gravity_slip_mm: float = 2.0  # down-slope slip per interaction with all legs rotating, at 20 deg
    slip_per_deg: float = 0.03  # extra slip per degree of local up-hill pitch beyond the slope
    loose_slip_per_mm: float = 0.02  # extra slip per mm of disturbed sand under the leg
    stride_noise: float = 0.12  # granular variability of each leg's stride
    # centre of mass above the leg contacts, identified in [30, 80] mm: the leg hubs (where the
    # four servos sit) to the chassis top; the fit lies at the hubs
    com_height_mm: float = 30.0
    body_height_mm: float = 80.0
    head_height_mm: float = 110.0


@dataclass(frozen=True)
class ManipulatorConfig:
    leg_spacing_mm: float = 150.0
    motor_height_mm: float = 70.0
    bar_height_mm: float = 95.0


@dataclass(frozen=True)
class CameraConfig:
    width: int = 848
    height: int = 480
    fx: float = 427.0
    fy: float = 427.0
    height_above_sand_mm: float = 600.0
    baseline_mm: float = 50.0
    subpixel: float = 0.08  # stereo matching RMS error in pixels (noise ~ z^2)
    wall_height_mm: float = 50.0  # tank rim above the sand (20 cm deep tank, ~15 cm of sand)
    dropout: float = 0.002  # random invalid pixels
    fps: float = 15.0


@dataclass(frozen=True)
class SimConfig:
    tank_mm: tuple[float, float] = (600.0, 600.0)
    sand: SandConfig = field(default_factory=SandConfig)
    obstacle: ObstacleConfig = field(default_factory=ObstacleConfig)
    leg: LegConfig = field(default_factory=LegConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    manipulator: ManipulatorConfig = field(default_factory=ManipulatorConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    frames_per_action: int = 1  # frames captured during each action (the last is the settled state)

    @classmethod
    def from_dict(cls, d: dict | None) -> "SimConfig":
        """From params section ``sim`` (checked by the params schema, :mod:`diffusivegrain.config`)."""
        from ..config import validate_section

        validate_section("sim", d)
        subs = {"sand": SandConfig, "obstacle": ObstacleConfig, "leg": LegConfig, "robot": RobotConfig,
                "manipulator": ManipulatorConfig, "camera": CameraConfig}
        kw = {k: subs[k](**v) if k in subs else v for k, v in (d or {}).items()}
        if "tank_mm" in kw:
            kw["tank_mm"] = tuple(float(x) for x in kw["tank_mm"])
        return cls(**kw)
