"""Pipeline parameters: one typed schema, checked once at load.

The params are the top-level keys of three files side by side (a key may live in one only):
``params.yaml`` (the ``size`` selector alone, so ``dvc exp run -S size=smoke`` edits one line),
``params_stages.yaml`` (one section per stage) and ``params_sizes.yaml`` (``sizes.<size>``: overrides
deep-merged over the sections). :func:`load_params` merges the chosen size and validates the result
against :class:`Params`; it returns a plain dict. Every section is one model below with
``extra="forbid"``: a key that is not declared, a wrong type or a value out of range fails with its
key path (``capture.protocols.pre_spacing.gaps_cm[1]: must be >= 0, got -2``).
"""
from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from .utils.errors import ProjectError
from .utils.repo import SIZE_PLACEHOLDER, size_path

PARAM_FILES = ("params.yaml", "params_stages.yaml", "params_sizes.yaml")


class ParamsError(ProjectError, ValueError):
    """The params are malformed; the message names the file and the key path."""

    hint = "fix that key in params_stages.yaml or params_sizes.yaml"


def _fill_size(node: Any, params: dict) -> Any:
    """``node`` with every path that holds ``${size}`` put in the size's folder (``utils.repo.size_path``)."""
    if isinstance(node, dict):
        return {k: _fill_size(v, params) for k, v in node.items()}
    if isinstance(node, list):
        return [_fill_size(v, params) for v in node]
    if isinstance(node, str) and SIZE_PLACEHOLDER in node:
        return str(size_path(params, node))
    return node


def deep_merge(base: dict, override: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in override.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


# --- value types ---------------------------------------------------------------------------------
# Fields default to None, meaning "not given: the library's default applies"; a given value (an
# explicit null included, unless the type allows it) is always checked.
Pos = Annotated[float, Field(gt=0)]
NonNeg = Annotated[float, Field(ge=0)]
PosInt = Annotated[int, Field(ge=1)]
NonNegInt = Annotated[int, Field(ge=0)]
Fraction = Annotated[float, Field(ge=0, le=1)]
Pair = Annotated[list[float], Field(min_length=2, max_length=2)]
PosPair = Annotated[list[Pos], Field(min_length=2, max_length=2)]
# HDF5 image compression: deflate (gzipN) or none. No LZF: liblzf leaves its hash table
# uninitialised, so the same data compress to different bytes in different processes.
Compression = Annotated[str, Field(pattern=r"^(none|gzip[0-9])$")]
Slope = Annotated[float, Field(ge=0, le=35)]


class Section(BaseModel):
    """Base of every params model: unknown keys, strings for numbers and NaN are refused."""
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


# --- sim -----------------------------------------------------------------------------------------
class SandParams(Section):
    grid_mm: Pos = None
    angle_of_repose_deg: Pos = None
    angle_max_stability_deg: Annotated[float, Field(gt=0, lt=90)] = None
    thin_flow_stop_angle_deg: Annotated[float, Field(gt=0, lt=90)] = None
    h_stop_length_mm: NonNeg | None = None
    flow_depth_mm: Pos = None
    relax: Annotated[float, Field(gt=0, le=1)] = None
    tol_mm: Pos = None
    stop_rule: Literal["outflow", "excess"] = None
    flow_model: Literal["relaxation", "two_layer"] = None
    rolling_speed: Annotated[float, Field(gt=0, le=2)] = None
    exchange_rate: Pos = None
    release_rate: Annotated[float, Field(gt=0, le=1)] = None
    bulk_density_g_cm3: Pos = None
    obstacle_friction_deg: Annotated[float, Field(gt=0, lt=90)] = None
    max_slope_deg: Annotated[float, Field(gt=0, lt=90)] = None
    groom_amplitude_mm: NonNeg = None
    groom_wavelength_mm: Pos = None


class ObstacleParams(Section):
    pla_density_g_cm3: Pos = None
    print_fill: Annotated[float, Field(gt=0, le=1)] = None
    rock_density_g_cm3: Pos = None
    embed_mm: NonNeg = None
    rft_n_cm3: Pos = None
    restitution: Annotated[float, Field(ge=0, le=1)] = None


class LegParams(Section):
    radius_mm: Pos = None
    width_mm: Pos = None
    hub_height_mm: float = None
    effective_length_mm: Pos = None
    plough_depth_mm: NonNeg = None
    passes: PosInt = None
    pass_settle_chunks: PosInt = None
    throw_distance_mm: NonNeg = None
    throw_spread_mm: NonNeg = None


class SimRobotParams(Section):
    width_mm: Pos = None
    length_mm: Pos = None
    leg_x_mm: Pos = None
    leg_y_mm: Pos = None
    stride_mm: NonNeg = None
    passive_drag_ratio: Pos = None
    gravity_slip_mm: NonNeg = None
    slip_per_deg: NonNeg = None
    loose_slip_per_mm: NonNeg = None
    stride_noise: NonNeg = None
    com_height_mm: Pos = None
    body_height_mm: Pos = None
    head_height_mm: Pos = None


class SimManipulatorParams(Section):
    leg_spacing_mm: Pos = None
    motor_height_mm: Pos = None
    bar_height_mm: Pos = None


class SimCameraParams(Section):
    width: PosInt = None
    height: PosInt = None
    fx: Pos = None
    fy: Pos = None
    height_above_sand_mm: Pos = None
    baseline_mm: Pos = None
    subpixel: NonNeg = None
    wall_height_mm: NonNeg = None
    dropout: Fraction = None
    fps: Pos = None


class SimParams(Section):
    tank_mm: PosPair = None
    frames_per_action: PosInt = None
    sand: SandParams = None
    obstacle: ObstacleParams = None
    leg: LegParams = None
    robot: SimRobotParams = None
    manipulator: SimManipulatorParams = None
    camera: SimCameraParams = None

    @model_validator(mode="after")
    def _angles(self):
        s = self.sand
        if s is not None and None not in (s.angle_of_repose_deg, s.angle_max_stability_deg) \
                and s.angle_of_repose_deg > s.angle_max_stability_deg:
            raise ValueError("sand.angle_of_repose_deg: must not exceed sand.angle_max_stability_deg")
        if s is not None and None not in (s.angle_of_repose_deg, s.thin_flow_stop_angle_deg) \
                and s.thin_flow_stop_angle_deg < s.angle_of_repose_deg:
            raise ValueError("sand.thin_flow_stop_angle_deg: must not be below sand.angle_of_repose_deg")
        return self


# --- rig -----------------------------------------------------------------------------------------
class RigParams(Section):
    type: Literal["sim", "real"] = None
    real: dict[str, Any] = None  # typed by the drivers' own configs (rig/real_rig.py), checked here at load

    @model_validator(mode="after")
    def _real_rig(self):
        if self.real is not None:
            from .rig.real_rig import real_rig_config_from_params

            real_rig_config_from_params(self.real, where="real")
        return self


# --- capture -------------------------------------------------------------------------------------
class ProtocolParams(Section):
    enabled: bool = None
    slope_deg: Slope = None


class PreSpacingParams(ProtocolParams):
    repeats: PosInt
    lone_trials: PosInt
    gaps_cm: list[NonNeg] = None
    radius_mm: Annotated[float, Field(ge=1)]
    leg_offset_mm: NonNeg
    directions: list[Literal["fore_aft", "lateral", "fore_aft_up"]] = None


class PreRobotParams(ProtocolParams):
    trials_per_action: PosInt
    steps: PosInt


class ManipulatorProtocolParams(ProtocolParams):
    both_legs_per_orientation: NonNegInt
    single_leg_per_orientation: NonNegInt
    steps: PosInt
    orientations_deg: list[float] = None
    hub_lead_mm: Annotated[list[NonNeg], Field(min_length=2, max_length=2)] = None

    @model_validator(mode="after")
    def _lead_ordered(self):
        if self.hub_lead_mm is not None and self.hub_lead_mm[0] > self.hub_lead_mm[1]:
            raise ValueError("hub_lead_mm: [low, high] with low <= high")
        return self


class RobotProtocolParams(ProtocolParams):
    af_per_orientation: NonNegInt
    other_per_orientation: NonNegInt
    steps: PosInt
    orientations_deg: list[float] = None


class ExperimentProtocolParams(ProtocolParams):
    trials: NonNegInt
    steps: PosInt
    obstacle_kind: Literal["hemisphere", "rock"] = None
    layout: Literal["tasks", "near_legs"] = None
    task_seed: NonNegInt = None
    near_legs: PosInt = None
    reach_mm: Annotated[list[NonNeg], Field(min_length=2, max_length=2)] = None
    lateral_jitter_mm: NonNeg = None
    others_max: NonNegInt = None

    @model_validator(mode="after")
    def _reach_ordered(self):
        if self.reach_mm is not None and self.reach_mm[0] > self.reach_mm[1]:
            raise ValueError("reach_mm: [low, high] with low <= high")
        return self


class ProtocolsParams(Section):
    pre_spacing: PreSpacingParams = None
    pre_robot: PreRobotParams = None
    manipulator: ManipulatorProtocolParams = None
    robot: RobotProtocolParams = None
    experiment: ExperimentProtocolParams = None


class CaptureParams(Section):
    seed: int = None
    slope_deg: Slope = None
    raw_dir: str = None
    real_dir: str = None
    workers: PosInt | Literal["auto"] = None
    protocols: ProtocolsParams = None

    @model_validator(mode="after")
    def _some_protocol(self):
        if self.protocols is not None and not self.protocols.model_fields_set:
            raise ValueError("protocols: must name at least one protocol")
        return self

    def slopes(self) -> dict[str, float]:
        """``key path -> slope`` for the capture slope and each protocol's own."""
        out = {"capture.slope_deg": self.slope_deg if self.slope_deg is not None else 20.0}
        for name in (self.protocols.model_fields_set if self.protocols else ()):
            s = getattr(self.protocols, name).slope_deg
            if s is not None:
                out[f"capture.protocols.{name}.slope_deg"] = s
        return out


# --- analysis and datasets -----------------------------------------------------------------------
class PreexperimentsParams(Section):
    analysis_px: PosInt = None


Splits = Annotated[list[NonNeg], Field(min_length=3, max_length=3)]


class TrackParams(Section):
    max_turn_deg: Pos = None
    decisive_mm: Pos = None


class ConvertParams(Section):
    raw_dirs: Annotated[list[str], Field(min_length=1)] = None  # default: [capture.raw_dir]
    out_dir: str = None
    datasets: list[Literal["manipulator", "robot", "experiment", "spacing"]] = None
    resolution: Annotated[int, Field(ge=8, le=4096)] = None
    vision_px: Annotated[int, Field(ge=8, le=4096)] = None
    pairs: Literal["action", "consecutive"] = None
    state_range_mm: Pair = None
    delta_range_mm: Pair = None
    splits: dict[Literal["manipulator", "robot", "experiment", "spacing"], Splits] = None
    split_seed: int = None
    compression: Compression | None = None
    height_compression: Compression | None = None
    workers: PosInt = None
    skip_bad: bool = None
    track: TrackParams = None

    @model_validator(mode="after")
    def _ranges(self):
        for key in ("state_range_mm", "delta_range_mm"):
            r = getattr(self, key)
            if r is not None and not r[0] < r[1]:
                raise ValueError(f"{key}: must be [low, high] with low < high, got {r}")
        for name, f in (self.splits or {}).items():
            if sum(f) <= 0:
                raise ValueError(f"splits.{name}: the fractions must not all be 0, got {f}")
        return self


class AugmentParams(Section):
    source: str = None
    out: str = None
    seed: int = None
    n_min: PosInt = None
    n_max: PosInt = None
    radius_mm: PosPair = None
    rock_fraction: Fraction = None
    clearance_mm: NonNeg = None
    wall_margin_mm: NonNeg = None
    noise_mm: NonNeg = None
    compression: Compression | None = None

    @model_validator(mode="after")
    def _counts(self):
        if None not in (self.n_min, self.n_max) and self.n_min > self.n_max:
            raise ValueError(f"n_min: must not exceed n_max ({self.n_max}), got {self.n_min}")
        return self


# --- predictors ----------------------------------------------------------------------------------
# The fields of predictors.unet.UNetConfig, predictors.diffusion.DiffusionConfig and training.loop.TrainConfig
# (their own checks run when the stage builds them; these check the keys and types at load).
class NormalizerParams(Section):
    delta_compand_mm: Pos | None = None


class UNetParams(Section):
    base_channels: PosInt = None
    channel_mults: Annotated[list[PosInt], Field(min_length=1)] = None
    num_res_blocks: PosInt = None
    dropout: Annotated[float, Field(ge=0, lt=1)] = None
    time_emb_dim: PosInt | None = None
    activation: Literal["relu", "silu", "gelu"] = None
    norm_groups: PosInt = None


class DiffusionParams(Section):
    num_train_timesteps: PosInt = None
    beta_start: Pos = None
    beta_end: Pos = None
    beta_schedule: str = None
    prediction_type: Literal["epsilon", "sample"] = None
    clip_sample: bool = None
    loss: Literal["mse", "l1"] = None
    sampler: Literal["ddpm", "ddim", "dpm"] = None
    num_inference_steps: PosInt = None
    ddim_eta: NonNeg = None


class TrainParams(Section):
    epochs: PosInt = None
    batch_size: PosInt = None
    lr: Pos = None
    weight_decay: NonNeg = None
    grad_clip: Pos | None = None
    num_workers: NonNegInt = None
    seed: int = None
    amp: bool = None
    checkpoint_every: PosInt = None
    keep_last: PosInt = None
    max_train_batches: PosInt | None = None
    max_val_batches: PosInt | None = None
    device: str | None = None
    hflip: bool = None
    num_threads: PosInt | None = None
    lr_schedule: Literal["constant", "cosine"] = None
    warmup_steps: NonNegInt = None
    lr_min_ratio: Fraction = None
    ema_decay: Annotated[float, Field(gt=0, lt=1)] | None = None


class EvalParams(Section):
    n_samples: PosInt | None = None
    batch_size: PosInt = None
    sampler: Literal["ddpm", "ddim", "dpm"] = None
    num_inference_steps: PosInt = None
    seed: int = None
    every: PosInt = None
    n_figures: NonNegInt = None
    mm_per_px: Pos = None
    n_baseline_samples: PosInt = None


class TrainEnvParams(Section):
    data: str = None
    out_dir: str = None
    normalizer: NormalizerParams = None
    unet: UNetParams = None
    diffusion: DiffusionParams = None
    window_px: Annotated[int, Field(ge=8)] | None = None
    change_weight: NonNeg = None     # extra loss weight of pixels that change more than change_mm
    change_mm: Pos = None
    train: TrainParams = None
    eval: EvalParams = None


class TrainRobotParams(Section):
    data: str = None
    out_dir: str = None
    normalizer: NormalizerParams = None
    unet: UNetParams = None
    loss: Literal["mse", "l1"] = None
    train: TrainParams = None
    eval: EvalParams = None


# --- baselines, world models, dataset evaluation ---------------------------------------------------
class TrainE2EParams(TrainEnvParams):
    data: Annotated[list[str], Field(min_length=1)] = None


class DataParams(Section):
    data: str = None


class PartParams(DataParams):
    """One network of a two-part baseline: its data, and training settings merged over the section's."""
    train: TrainParams = None


class ViTParams(Section):
    patch: PosInt = None
    dim: PosInt = None
    depth: PosInt = None
    heads: PosInt = None
    mlp_ratio: Pos = None
    dropout: Annotated[float, Field(ge=0, lt=1)] = None


class TrainGrainParams(Section):
    out_dir: str = None
    robot: PartParams = None
    obstacles: PartParams = None
    vit: ViTParams = None
    loss: Literal["mse", "l1"] = None
    train: TrainParams = None


class MLPParams(Section):
    hidden: PosInt = None
    layers: PosInt = None
    time_emb_dim: PosInt = None


class TrainPoseDiffusionParams(Section):
    out_dir: str = None
    robot: PartParams = None
    obstacles: PartParams = None
    mlp: MLPParams = None
    diffusion: DiffusionParams = None
    train: TrainParams = None
    eval: EvalParams = None


class EvaluateDatasetParams(Section):
    data: str = None
    methods: dict[str, str | None] = None
    n_boot: PosInt = None
    limit: PosInt | None = None


class Fig10Params(Section):
    data: str = None
    diffusivegrain: str = None
    grain: str = None


class PackWorldModelsParams(Section):
    out_dir: str = None


class WorldModelParams(Section):
    sampler: Literal["ddpm", "ddim", "dpm"] = None
    num_inference_steps: PosInt = None
    seed: int = None
    batch_size: PosInt = None
    device: str | None = None


# --- planning, policy execution, deploy ------------------------------------------------------------
class CostParams(Section):
    w1: NonNeg = None
    w2: NonNeg = None
    w3: NonNeg = None
    w4: NonNeg = None
    w5: NonNeg = None
    w6: NonNeg = None
    alpha: NonNeg = None
    beta_rad: Annotated[float, Field(gt=0, le=3.141592653589793)] = None
    length_unit_mm: Pos = None
    min_distance_mm: Pos = None


class SamplerParams(Section):
    sampler: Literal["ddpm", "ddim", "dpm"] = None
    num_inference_steps: PosInt = None


class PlanningParams(Section):
    costs: CostParams = None
    horizon: PosInt = None
    gamma: Annotated[float, Field(gt=0, le=1)] = None
    mode: Literal["exhaustive", "beam", "greedy"] = None
    beam_width: PosInt = None
    batch_size: PosInt = None
    sampler: SamplerParams = None


class TaskCounts(Section):
    manipulation: NonNegInt = None
    locomotion: NonNegInt = None
    loco_manipulation: NonNegInt = None


class TargetHalves(Section):
    """Half the side of each target-reaching task's success square, mm."""
    locomotion: Pos = None
    loco_manipulation: Pos = None


class OodParams(Section):
    trials: NonNegInt = None
    slopes_deg: list[Slope] = None
    obstacle_kind: Literal["hemisphere", "rock"] = None


class FailureParams(Section):
    stall_steps: PosInt = None
    stall_tasks: list[Literal["manipulation", "locomotion", "loco_manipulation"]] = None  # where a stall ends a trial
    stall_mm: NonNeg = None
    stall_deg: NonNeg = None
    wall_margin_mm: NonNeg = None


def _check_range(key: str, r) -> None:
    if r is not None and r[0] > r[1]:
        raise ValueError(f"{key}: the first value must not exceed the second, got {r}")


NonNegPair = Annotated[list[NonNeg], Field(min_length=2, max_length=2)]


class ManipulationGeometry(Section):
    obstacles: PosInt = None
    lateral_mm: Pos = None            # obstacles within this either side of the robot's start
    above_line_mm: NonNegPair = None  # the band up-slope of the target line the obstacles lie in (centres a radius inside)


class LocomotionGeometry(Section):
    target_ahead_mm: Pair = None      # target centre up-slope of the start
    target_side_mm: NonNegPair = None  # |lateral offset| of the target centre (either side)
    hazards: NonNegInt = None
    path_clearance_mm: NonNeg = None  # hazards keep this far from the straight path
    target_clearance_mm: NonNeg = None  # ... and from the target centre


class LocoManipulationGeometry(Section):
    target_ahead_mm: Pair = None
    target_side_mm: NonNegPair = None


class PolicyGeometry(Section):
    start_x_mm: Pair = None
    start_y_mm: Pair = None
    heading_deg: NonNeg = None        # start heading up-slope +- this
    obstacle_radius_mm: PosPair = None
    manipulation: ManipulationGeometry = None
    locomotion: LocomotionGeometry = None
    loco_manipulation: LocoManipulationGeometry = None

    @model_validator(mode="after")
    def _ranges(self):
        _check_range("start_x_mm", self.start_x_mm)
        _check_range("start_y_mm", self.start_y_mm)
        _check_range("obstacle_radius_mm", self.obstacle_radius_mm)
        for task in ("manipulation", "locomotion", "loco_manipulation"):
            sec = getattr(self, task)
            for k in ("above_line_mm", "target_ahead_mm", "target_side_mm"):
                if sec is not None and k in type(sec).model_fields:
                    _check_range(f"{task}.{k}", getattr(sec, k))
        return self


class PolicyParams(Section):
    seed: int = None
    rollouts_dir: str = None
    world_models: dict[str, str] = None
    trials: TaskCounts = None
    ood: OodParams = None
    slope_deg: Slope = None
    target_half_mm: TargetHalves = None
    line_ahead_mm: Pos = None
    line_tolerance_mm: NonNeg = None
    line_aim_mm: NonNeg = None        # the planner's obstacle targets: this far above the line, inside the tolerance
    max_steps: TaskCounts = None
    failure: FailureParams = None
    geometry: PolicyGeometry = None
    references: list[Literal["simulator", "random"]] = None
    agreement_steps: list[NonNegInt] = None  # steps where the upper bound also plans on the methods' states
    lockstep: PosInt = None           # trials of a batch stepped together, one world-model call per tree level
    filmstrip_panels: PosInt = None
    upper_bound_records: list[str] = None  # feasibility files whose upper-bound trials the tables show

    @model_validator(mode="after")
    def _starts_outside_targets(self):
        """No obstacle starts inside its target region, no robot inside its target square."""
        if self.line_aim_mm is not None and self.line_tolerance_mm is not None \
                and self.line_aim_mm > self.line_tolerance_mm:
            raise ValueError(f"line_aim_mm ({self.line_aim_mm}) must not exceed line_tolerance_mm "
                             f"({self.line_tolerance_mm}): the planner would aim outside the success band")
        g = self.geometry
        if g is None:
            return self
        m, lo, lm = g.manipulation, g.locomotion, g.loco_manipulation
        radius = g.obstacle_radius_mm
        if m is not None and m.above_line_mm is not None and radius is not None:
            low, high = m.above_line_mm
            if self.line_tolerance_mm is not None and low + radius[0] <= self.line_tolerance_mm:
                raise ValueError(f"geometry.manipulation.above_line_mm: the lowest centre, {low} + the smallest "
                                 f"radius {radius[0]} mm above the line, must exceed line_tolerance_mm "
                                 f"({self.line_tolerance_mm}), or an obstacle may start on target")
            if high - low < 2 * radius[1]:
                raise ValueError(f"geometry.manipulation.above_line_mm: the band {m.above_line_mm} is narrower than "
                                 f"the largest obstacle ({2 * radius[1]} mm across, obstacle_radius_mm)")
        for key, sec in (("locomotion", lo), ("loco_manipulation", lm)):
            half = getattr(self.target_half_mm, key) if self.target_half_mm is not None else None
            if sec is None or half is None or sec.target_ahead_mm is None or sec.target_side_mm is None:
                continue
            # the target lies along the start heading, so the square turns with it: a start outside
            # its circumscribed circle is outside the square at any heading
            nearest = math.hypot(max(sec.target_ahead_mm[0], 0.0), sec.target_side_mm[0])
            if nearest <= half * math.sqrt(2):
                raise ValueError(f"geometry.{key}: target_ahead_mm {sec.target_ahead_mm} and target_side_mm "
                                 f"{sec.target_side_mm} put the nearest target {nearest:.1f} mm from the start, "
                                 f"within {half * math.sqrt(2):.1f} mm (the target square's half-diagonal, "
                                 f"target_half_mm.{key} {half}): the robot may start inside its target square")
        return self


class DeployParams(Section):
    task: Literal["manipulation", "locomotion", "loco_manipulation"] = None
    index: NonNegInt = None
    method: str = None
    out_dir: str = None
    max_steps: PosInt = None
    workspace_mm: Annotated[list[float], Field(min_length=4, max_length=4)] = None


# --- the whole file ------------------------------------------------------------------------------
class Params(Section):
    """params after the size's overrides. A new section: one model above and one field here."""
    size: str
    sim: SimParams = None
    rig: RigParams = None
    capture: CaptureParams = None
    preexperiments: PreexperimentsParams = None
    convert: ConvertParams = None
    augment: AugmentParams = None
    train_env: TrainEnvParams = None
    train_robot: TrainRobotParams = None
    train_e2e: TrainE2EParams = None
    train_grain: TrainGrainParams = None
    train_pose_diffusion: TrainPoseDiffusionParams = None
    pack_worldmodels: PackWorldModelsParams = None
    evaluate_dataset: EvaluateDatasetParams = None
    fig10: Fig10Params = None
    worldmodel: WorldModelParams = None
    planning: PlanningParams = None
    policy: PolicyParams = None
    deploy: DeployParams = None

    @model_validator(mode="after")
    def _across_sections(self):
        real = self.rig is not None and self.rig.type == "real"
        if real and self.capture is not None and isinstance(self.capture.workers, int) and self.capture.workers > 1:
            raise ValueError(f"capture.workers: {self.capture.workers} needs rig.type sim; "
                             "a real rig captures one trial at a time")
        if not real and self.capture is not None:
            sand = self.sim.sand if self.sim is not None and self.sim.sand is not None else SandParams()
            limit = sand.max_slope_deg if sand.max_slope_deg is not None else 24.0
            for key, slope in self.capture.slopes().items():
                if slope > limit:
                    raise ValueError(f"{key}: {slope} must not exceed sim.sand.max_slope_deg ({limit}), "
                                     "the steepest slope the simulated sand represents")
        return self


SECTIONS: dict[str, type[Section]] = {
    name: f.annotation for name, f in Params.model_fields.items() if name != "size"}


def _describe(e: ValidationError, prefix: str = "") -> str:
    """``key.path: message, got value`` per bad key; the members of a union are joined with "or"."""
    found: dict[str, tuple[list[str], Any]] = {}
    for err in e.errors():
        path = prefix
        for part in err["loc"]:
            if isinstance(part, int):
                path += f"[{part}]"
            elif part == "[key]" or part in ("int", "float", "str", "bool") or part.startswith(
                    ("literal[", "constrained-", "function-", "list[", "dict[")):
                continue  # a dict key's or a union member's tag, not a key
            else:
                path += f".{part}" if path else part
        msg = err["msg"].replace("Input should be", "must be").replace("Value error, ", "")
        msg = msg.replace("String should", "must").replace("List should", "must").replace(" after validation", "")
        got = err.get("input", None) if err["type"] not in ("value_error", "missing", "extra_forbidden") else None
        key, sep, rest = msg.partition(": ")
        if err["type"] == "value_error" and sep and " " not in key:  # "sub.key: message" from a check
            path, msg = f"{path}.{key}" if path else key, rest
        msg = {"extra_forbidden": "unknown key", "missing": "missing"}.get(err["type"], msg)
        if err["loc"] and err["loc"][-1] == "[key]":
            msg = f"unknown key ({msg.replace('must be', 'known:')})"
            got = None
        found.setdefault(path, ([], got))[0].append(msg)
    out = []
    for path, (msgs, got) in found.items():
        msgs = list(dict.fromkeys(msgs))
        text = msgs[0] + "".join(" or " + m.removeprefix("must be ") for m in msgs[1:])
        out.append(f"{path or '<root>'}: {text}" + (f", got {got!r}" if got is not None else ""))
    return "; ".join(out)


def validate_section(name: str, values: dict | None) -> None:
    """Check one section on its own (for library callers that take a section's dict)."""
    try:
        SECTIONS[name].model_validate(values or {})
    except ValidationError as e:
        raise ParamsError(f"params: {_describe(e, name)}") from None


def _read(path: Path) -> dict:
    try:
        raw = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ParamsError(f"{path}: not found (run from the repo root)") from None
    except yaml.YAMLError as e:
        raise ParamsError(f"{path}: not valid YAML ({e})") from None
    if not isinstance(raw, dict):
        raise ParamsError(f"{path}: expected a mapping at top level")
    return raw


def _read_all(path: Path) -> tuple[dict, dict]:
    raw, origin = {}, {}
    for p in [path] + [path.with_name(n) for n in PARAM_FILES[1:] if path.with_name(n) != path]:
        if p != path and not p.exists():
            continue
        for k, v in _read(p).items():
            if k in raw:
                raise ParamsError(f"{p}: '{k}' is also set in {origin[k]}; a key lives in one params file")
            raw[k], origin[k] = v, p
    return raw, origin


def read_raw_params(path: str | Path = "params.yaml") -> dict[str, Any]:
    """The three params files' top-level keys in one dict, unmerged and unchecked (``size``,
    the sections and ``sizes``): what a test or a script edits and writes back as one file."""
    return copy.deepcopy(_read_all(Path(path))[0])


def load_params(path: str | Path = "params.yaml", size: str | None = None) -> dict[str, Any]:
    """Params with the size's overrides applied, checked; ``params["size"]`` names the size.

    ``path`` is the selector file; ``params_stages.yaml`` and ``params_sizes.yaml`` beside it are read
    when present. ``size`` overrides the selector. A path holding ``${size}`` (``models/${size}/env``)
    comes back in the size's folder (``models/default/env``), as dvc.yaml's outputs are.
    """
    path = Path(path)
    raw, origin = _read_all(path)
    size = size if size is not None else raw.get("size")
    sizes = raw.pop("sizes", None) or {}
    if not isinstance(sizes, dict) or not all(isinstance(v, dict) for v in sizes.values()):
        raise ParamsError(f"{origin.get('sizes', path)}: 'sizes' must map each size to its overrides")
    if size not in sizes:
        raise ParamsError(f"{origin.get('size', path)}: size {size!r} is not one of {sorted(sizes)} "
                          f"(defined in {origin.get('sizes', 'sizes')}); go back with: dvc exp run -S size=default")
    base = {k: v for k, v in raw.items() if k != "size"}
    files = ", ".join(sorted({str(origin[k].name) for k in origin}))
    # Every value is checked, also one that the size's overrides replace: the sections as written
    # first, then the merge.
    sections = ", ".join(sorted({str(origin[k].name) for k in base}))
    _check({**base, "size": size}, f"{sections}, before the size overrides")
    unknown = set(sizes[size]) - set(base)
    if unknown:
        raise ParamsError(f"{origin['sizes']}: sizes.{size} overrides section(s) {sorted(unknown)} "
                          "that no params file defines")
    merged = deep_merge(base, sizes[size])
    merged["size"] = size
    merged = _fill_size(merged, merged)
    _check(merged, f"{files}, size {size}")
    return merged


def _check(values: dict, where: str) -> None:
    try:
        Params.model_validate(values)
    except ValidationError as e:
        raise ParamsError(f"params ({where}): {_describe(e)}") from None
