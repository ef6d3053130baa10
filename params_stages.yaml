# Pipeline parameters: one section per stage (units: mm, degrees). The size selector is in
# params.yaml, the per-size overrides in params_sizes.yaml. In a path, ${size} stands for the size
# (as in dvc.yaml; load_params fills it in), so each size's data and models sit beside the others'.

# Simulated rig physics (the same in every size). Units: mm, degrees.
sim:
  tank_mm: [600.0, 600.0]
  frames_per_action: 1        # frames recorded during each action; the last is the settled state
  sand:
    grid_mm: 5.0
    # dry glass beads; the paper's 20 deg slope is "close to the angle of repose" (Albert et al. 1997)
    angle_of_repose_deg: 20.9       # thick flowing layers stop below this: theta_1, Forterre & Pouliquen 2003 (JFM 486)
    angle_max_stability_deg: 29.0   # static sand fails above this (Daerr & Douady 1999 hysteresis)
    # Pouliquen h_stop law: tan th_stop(h) = tan th_1 + (tan th_2 - tan th_1) / (1 + h / L), h the moving
    # layer; th_2 = 32.76 deg, L = 1.3 d (Forterre & Pouliquen 2003), d = 0.3 mm. null: thickness-independent
    thin_flow_stop_angle_deg: 32.76
    h_stop_length_mm: 0.39
    flow_depth_mm: 5.0
    relax: 0.7                      # relaxation: share of a cell's excess slope it gives per iteration
    # relaxation: a cell is at rest once its outflow in one iteration (outflow) or the excess height a
    # full relaxation would move (excess; relax is then only the pseudo-time step) is below tol_mm.
    # excess at 0.7 : 0.025 keeps the physics of outflow at 0.4 : 0.01 in 0.60-0.67x the iterations
    # (docs/simulator.md, "The flow rule's numerical settings")
    stop_rule: excess
    tol_mm: 0.025
    # relaxation (single-layer flow rule) | two_layer (rolling layer over a static bed, experimental:
    # not yet identified against the calibration targets, docs/simulator.md)
    flow_model: relaxation
    rolling_speed: 0.7              # two_layer: drift of rolling grains, cells per step per unit |grad E|
    exchange_rate: 5.0              # two_layer: bed-rolling exchange per step per unit slope excess (BCRE gamma)
    release_rate: 0.5               # two_layer: share of a static surface's excess over maximum stability failing per step
    bulk_density_g_cm3: 1.5         # two_layer: packed glass beads
    obstacle_friction_deg: 28.74    # Coulomb friction of an obstacle's base on the sand, identified in [24, 28.8]
    max_slope_deg: 24.0             # steeper slopes are refused: the model does not represent them
    groom_amplitude_mm: 1.0
    groom_wavelength_mm: 60.0
  obstacle:         # identified by benchmarks/calibrate_sim.py within declared bounds (see there)
    pla_density_g_cm3: 1.24         # printed hemispheres: PLA
    print_fill: 0.45                # solid fraction (walls + infill), identified in [0.15, 1.0]
    rock_density_g_cm3: 2.65        # rocks: granite
    embed_mm: 2.0                   # burial below the surface, identified in [0, 8]
    rft_n_cm3: 0.02                 # resistive-force coefficient (Li, Zhang & Goldman 2013), identified in [0.02, 0.5]
    restitution: 0.3                # obstacle-obstacle impacts
  leg:
    radius_mm: 30.0
    width_mm: 15.0
    hub_height_mm: 10.0
    effective_length_mm: 120.0
    plough_depth_mm: 8.0
    passes: 2
    throw_distance_mm: 25.0
    throw_spread_mm: 18.0
  robot:
    stride_mm: 56.2                 # identified against the AF fore-aft change, in [5, pi R = 94.2]
    passive_drag_ratio: 6.45        # identified against the FP and LP fore-aft changes, in [2, 20]
    com_height_mm: 30.0             # identified with it, in [30, 80]: at the lower bound (the leg hubs)
    gravity_slip_mm: 2.0
  camera:
    width: 848
    height: 480
    height_above_sand_mm: 600.0

# Which rig the capture stage drives: sim | real (the physical rig, configured below)
rig:
  type: sim
  real:
    camera:
      source: live              # live | file (play a .bag/.db3 recording instead)
      serial: ""                # "" = the only connected camera
      file: ""                  # source: file
      loop: false
      record_to: ""             # live: also record the session to this .db3
      width: 848                # 848x480 or 1280x720
      height: 480
      fps: 30
      color: false              # also stream colour, aligned to depth
      warmup_frames: 30
      frames_per_observation: 5
      frame_timeout_ms: 1000
      spatial: {magnitude: 1, smooth_alpha: 0.65, smooth_delta: 20}   # keeps obstacle heights (docs/rig.md)
      temporal: {enabled: false, smooth_alpha: 0.4, smooth_delta: 20}  # never used during actions
      hole_filling: {mode: 1}
    calibration:
      height_above_sand_mm: 600.0   # camera centre above the groomed surface, along the tank normal
      tank_size_mm: [600.0, 600.0]
      offset_mm: [0.0, 0.0]
      yaw_deg: 0.0
      tank_from_camera: null        # or a measured 4x4 matrix (mm), overriding the three above
    manipulator:                    # null when the gantry is detached (robot sessions)
      gantry:
        port: /dev/ttyACM0
        baud: 115200
        x_limits_mm: [-610.0, -1.0] # soft limits, machine mm: stock GRBL space is -$130..0, home -$27
        y_limits_mm: [-610.0, -1.0] # (docs/rig.md: set them for your machine)
        feed_mm_min: 3000
        home_on_connect: true
      bus:
        port: /dev/ttyUSB0          # LSS adapter board
        baud: 115200
      legs:
        LF: {servo_id: 1, direction: 1}    # direction: wheel-speed sign that turns the leg backward
        RF: {servo_id: 2, direction: -1}
      tank_origin_in_machine_mm: [-605.0, -605.0]  # machine xy of the tank-frame origin
      axis_signs: [1, 1]
      park_xy_mm: [300.0, 560.0]    # tank frame; the operator works below it
    robot:                          # null when no quadruped is connected
      bus: {port: /dev/ttyUSB1, baud: 115200}
      legs:
        LF: {servo_id: 1, direction: 1}
        RF: {servo_id: 2, direction: -1}
        LH: {servo_id: 3, direction: 1}
        RH: {servo_id: 4, direction: -1}
    leg_speed_rad_s: 3.141592653589793   # paper Sec. 2
    settle_s: 0.5                  # after an action, before the settled frame
    frames_during: 0               # depth frames grabbed while the legs turn
    deadman: true                  # a guard process halts the legs if capture dies (kill -9)

capture:
  seed: 0
  slope_deg: 20.0
  raw_dir: raw/${size}          # the simulator's trials: the capture stage's output (dvc repro)
  real_dir: raw_real/session_001   # where a real-rig session writes (rig.type real); then `dvc add` it (raw_real/README.md)
  workers: auto       # processes; auto = one per CPU core with the simulator (same trials as 1), 1 on a real rig
  protocols:
    pre_spacing:      # paper Sec. 3: gap 0-8 cm lateral and fore-aft, plus the lone reference
      repeats: 5
      lone_trials: 7
      gaps_cm: [0, 2, 4, 6, 8]
      radius_mm: 25.0
      leg_offset_mm: 35.3           # reference obstacle 3.5 cm up-slope of the leg's hub (identified in [35, 60])
      directions: [fore_aft, lateral]   # fore_aft: neighbour down the incline; also: fore_aft_up
    pre_robot:        # paper Sec. 3: 6 actions x 3 trials
      trials_per_action: 3
      steps: 3
    manipulator:      # paper Sec. 5.1: 60 x 3 orientations both legs + 10 x 3 x {left, right}
      both_legs_per_orientation: 60
      single_leg_per_orientation: 10
      steps: 10
      # the hub is placed this far (uniform, mm) down-slope of a random obstacle: within ~5 cm the
      # leg or the flow brings it into the leg's reach; at 20 deg the failing surface carries one
      # up to ~10 cm up-slope untouched (reports/simulator/reach.json)
      hub_lead_mm: [30.0, 100.0]
    robot:            # paper Sec. 5.1: 5 x 3 AF + 3 x 3 x 5 other actions
      af_per_orientation: 5
      other_per_orientation: 3
      steps: 14
    experiment:       # held-out robot trials, random actions (dataset-evaluation table, Table 3)
      trials: 60
      steps: 10
      layout: tasks               # tasks: the policy tasks' initial conditions (policy.geometry), in turn;
      task_seed: 1                #   drawn from this seed (the policy trials draw from policy.seed)
      # layout near_legs: 1..near_legs obstacles reach_mm up-slope of a front leg's hub, jittered
      # lateral_jitter_mm, plus up to others_max anywhere up-slope
      near_legs: 2
      reach_mm: [40.0, 80.0]
      lateral_jitter_mm: 25.0
      others_max: 0

preexperiments:     # writes reports/<size>/fig3_pre_experiments.png and pre_experiments.json
  analysis_px: 400

convert:            # raw trials -> processed/<size>/*.h5 (docs/hdf5_layout.md)
  raw_dirs: ['raw/${size}']          # raw folders read side by side: raw/${size} (simulated) and/or raw_real/<session>
  out_dir: processed/${size}
  datasets: [manipulator, robot, experiment, spacing]   # spacing: the pre-experiment spacing trials (Fig. 10, held out)
  track: {max_turn_deg: 30.0, decisive_mm: 8.0}   # robot heading through a trial (vision/track.py)
  resolution: 96                     # output images (paper: 400x400)
  vision_px: 200                     # grid on which poses are read, independent of resolution
  pairs: action                      # action (before/after each action) | consecutive (every frame pair)
  state_range_mm: [-40.0, 120.0]     # [-1, 1] normalisation of heights
  delta_range_mm: [-120.0, 120.0]    # [-1, 1] normalisation of changes
  splits: {manipulator: [0.8, 0.1, 0.1], robot: [0.8, 0.1, 0.1], experiment: [0.0, 0.5, 0.5], spacing: [0.0, 0.0, 1.0]}   # experiment: validation | test trials
  split_seed: 0
  compression: gzip1                 # masks, action images: none | gzipN (deflate: the same bytes in every run; benchmarks/bench_convert.py)
  height_compression: none           # heights: noisy int16, compression saves a third at several times the write and load cost
  workers: 2
  skip_bad: false                    # true: skip bad trials, list them in the report

augment:            # paper Sec. 4.2: obstacles stamped into the robot data, labels kept
  source: processed/${size}/robot.h5
  out: processed/${size}/robot_augmented.h5
  seed: 0
  n_min: 1
  n_max: 5
  radius_mm: [20.0, 27.0]
  rock_fraction: 0.5
  clearance_mm: 25.0
  compression: gzip1

train_env:          # f_e: conditional DDPM U-Net (paper Table 4 values; sizes override)
  data: processed/${size}/manipulator.h5
  out_dir: models/${size}/env
  normalizer: {delta_compand_mm: null}   # null: changes scaled linearly to [-1, 1]; s mm: log-companded
  unet: {base_channels: 64, channel_mults: [1, 2, 4, 8, 16], num_res_blocks: 2, dropout: 0.1, time_emb_dim: 32, activation: relu}
  diffusion: {num_train_timesteps: 150, beta_start: 0.0001, beta_end: 0.025, beta_schedule: linear, prediction_type: epsilon, loss: mse, sampler: ddpm, num_inference_steps: 150, ddim_eta: 0.0}
  window_px: null   # null: the whole image; n: learn the change in an n-pixel window centred on the action
  change_weight: 0.0   # pixels whose change exceeds change_mm weigh 1 + this in the loss (0: all alike)
  change_mm: 3.0
  train: {epochs: 100, batch_size: 1, lr: 1.0e-5, weight_decay: 1.0e-5, grad_clip: 1.0, num_workers: 0, seed: 0, amp: true, checkpoint_every: 1, keep_last: 2}
  eval: {n_samples: 64, batch_size: 16, sampler: ddim, num_inference_steps: 10, seed: 0, every: 1, n_figures: 4}

train_robot:        # f_r: U-Net (paper Table 5 values; sizes override)
  data: processed/${size}/robot_augmented.h5
  out_dir: models/${size}/robot
  normalizer: {delta_compand_mm: null}
  unet: {base_channels: 64, channel_mults: [1, 2, 4, 8], num_res_blocks: 2, dropout: 0.1, activation: relu}
  loss: mse
  train: {epochs: 50, batch_size: 1, lr: 1.0e-4, weight_decay: 1.0e-4, grad_clip: 1.0, num_workers: 0, seed: 0, amp: true, checkpoint_every: 1, keep_last: 2}
  eval: {n_samples: 64, batch_size: 16, every: 1, n_figures: 4}

train_e2e:          # E2E-Diffusion: f_e's conditional U-Net diffusion on manipulator + robot trials (whole next image)
  data: ['processed/${size}/manipulator.h5', 'processed/${size}/robot_augmented.h5']
  out_dir: models/${size}/e2e
  normalizer: {delta_compand_mm: null}
  unet: {base_channels: 64, channel_mults: [1, 2, 4, 8, 16], num_res_blocks: 2, dropout: 0.1, time_emb_dim: 32, activation: relu}
  diffusion: {num_train_timesteps: 150, beta_start: 0.0001, beta_end: 0.025, beta_schedule: linear, prediction_type: epsilon, loss: mse, sampler: ddpm, num_inference_steps: 150, ddim_eta: 0.0}
  window_px: null   # null: the whole image; n: learn the change in an n-pixel window centred on the action
  change_weight: 0.0   # pixels whose change exceeds change_mm weigh 1 + this in the loss (0: all alike)
  change_mm: 3.0
  train: {epochs: 100, batch_size: 1, lr: 1.0e-5, weight_decay: 1.0e-5, grad_clip: 1.0, num_workers: 0, seed: 0, amp: true, checkpoint_every: 1, keep_last: 2}
  eval: {n_samples: 64, batch_size: 16, sampler: ddim, num_inference_steps: 10, seed: 0, every: 1, n_figures: 4}

train_grain:        # GRAIN: ViT on depth + action image; robot head on robot data, obstacle head on manipulator data
  out_dir: models/${size}/grain
  robot: {data: 'processed/${size}/robot_augmented.h5'}
  obstacles: {data: 'processed/${size}/manipulator.h5'}
  vit: {patch: 16, dim: 768, depth: 6, heads: 6, mlp_ratio: 4.0, dropout: 0.0}   # paper-facts
  train: {epochs: 100, batch_size: 16, lr: 1.0e-4, weight_decay: 1.0e-4, grad_clip: 1.0, num_workers: 0, seed: 0, amp: true, checkpoint_every: 10, keep_last: 2, lr_schedule: cosine, warmup_steps: 100}

train_pose_diffusion:   # Pose-Diffusion: f_r and f_e retrained on poses (vector DDPMs), batch 16
  out_dir: models/${size}/pose_diffusion
  robot: {data: 'processed/${size}/robot_augmented.h5'}
  obstacles: {data: 'processed/${size}/manipulator.h5'}
  mlp: {hidden: 256, layers: 4, time_emb_dim: 32}
  diffusion: {num_train_timesteps: 150, beta_start: 0.0001, beta_end: 0.025, beta_schedule: linear, prediction_type: sample, loss: mse, sampler: ddim, num_inference_steps: 10, ddim_eta: 0.0}
  train: {epochs: 200, batch_size: 16, lr: 1.0e-3, weight_decay: 1.0e-5, grad_clip: 1.0, num_workers: 0, seed: 0, amp: false, checkpoint_every: 50, keep_last: 2, lr_schedule: cosine, warmup_steps: 100, ema_decay: 0.99}
  eval: {sampler: ddim, num_inference_steps: 10, seed: 0}

evaluate_dataset:   # Table 3 on the experiment set: validation trials for choices, test trials for the table
  data: processed/${size}/experiment.h5
  methods:          # registry name: world-model file (null: needs none)
    e2e_diffusion: models/${size}/e2e/e2e_diffusion.pt
    pose_diffusion: models/${size}/pose_diffusion/pose_diffusion.pt
    grain: models/${size}/grain/grain.pt
    diffusivegrain: models/${size}/worldmodels/diffusivegrain.pt
    diffusivegrain_no_eaa: models/${size}/worldmodels/diffusivegrain.pt
    no_change: null
  n_boot: 2000
  limit: null

fig10:              # error against obstacle gap: GRAIN's obstacle head and f_e on the spacing trials
  data: processed/${size}/spacing.h5
  diffusivegrain: models/${size}/worldmodels/diffusivegrain.pt
  grain: models/${size}/grain/grain.pt

pack_worldmodels:   # trained predictors -> self-describing world-model files
  out_dir: models/${size}/worldmodels

worldmodel:         # inference options of the image world models (Table 3, Fig. 10; the planner overrides
                    # them with planning.sampler); no retraining.
                    # Pose-Diffusion samples as trained (train_pose_diffusion.diffusion)
  # chosen on f_e's validation split (moved obstacles, no change 29.1 mm): DDIM-10 24.6, DDPM-10 22.1,
  # DDPM-20 19.9, DDPM-50 18.1 mm (README "What limits f_e"); DDPM-20 at twice DDIM-10's cost
  sampler: ddpm
  num_inference_steps: 20
  seed: 0
  batch_size: 64

planning:           # paper Sec. "Policy Planning and Execution" and appendix D (costs)
  costs: {w1: 0.6, w2: 0.4, w3: 0.8, w4: 0.2, w5: 0.4, w6: 0.6, alpha: 4.0, beta_rad: 0.7853981633974483,
          length_unit_mm: 10.0, min_distance_mm: 1.0}   # lengths in cm, the unit of the paper's MAE
  horizon: 4
  gamma: 0.8
  mode: beam                  # exhaustive (paper: all 6^4 sequences) | beam (efficient default) | greedy
  beam_width: 2               # beam: the K best partial sequences kept per level (6 + 3 * 6K steps); measured: benchmarks/bench_planner.py
  batch_size: 256             # states per world-model call
  sampler: {sampler: ddim, num_inference_steps: 3}    # f_e's sampler while planning (measured: benchmarks/bench_planner.py)

policy:             # Tables 1 and 2: closed-loop trials on the simulated rig
  seed: 0
  rollouts_dir: rollouts/${size}
  world_models: {DiffusiveGRAIN: 'models/${size}/worldmodels/diffusivegrain.pt', GRAIN: 'models/${size}/grain/grain.pt'}
  trials: {manipulation: 10, locomotion: 10, loco_manipulation: 10}   # per task and method (paper: 10)
  ood: {trials: 20, slopes_deg: [16.0, 20.0, 24.0], obstacle_kind: rock}   # per slope (paper: 20)
  slope_deg: 20.0
  # Thresholds and step limits (the paper gives none): see README "Policy tasks".
  target_half_mm: {locomotion: 30.0, loco_manipulation: 40.0}   # target squares 6 and 8 cm wide (the robot: 15 cm)
  line_ahead_mm: 170.0        # manipulation line: 17 cm up-slope of the robot's start, 11 cm beyond its front hubs
  line_tolerance_mm: 20.0     # an obstacle is below the line when its centre is < 2 cm above it (~its radius)
  line_aim_mm: 10.0           # the planner's obstacle targets: 1 cm above the line, mid-band (README "Policy tasks")
  max_steps: {manipulation: 15, locomotion: 20, loco_manipulation: 15}
  failure: {stall_steps: 3, stall_mm: 3.0, stall_deg: 3.0, wall_margin_mm: 40.0,
            stall_tasks: [locomotion]}   # a stall ends these tasks' trials only
  geometry:                   # initial conditions (README "Policy tasks"; re-chosen by benchmarks/task_feasibility.py)
    start_x_mm: [230.0, 370.0]
    start_y_mm: [110.0, 150.0]
    heading_deg: 20.0         # up-slope +- this
    obstacle_radius_mm: [20.0, 25.0]
    manipulation: {obstacles: 4, lateral_mm: 110.0, above_line_mm: [25.0, 150.0]}
    locomotion: {target_ahead_mm: [170.0, 230.0], target_side_mm: [0.0, 30.0], hazards: 2,
                 path_clearance_mm: 70.0, target_clearance_mm: 80.0}
    loco_manipulation: {target_ahead_mm: [60.0, 85.0], target_side_mm: [0.0, 30.0]}
  references: [random]        # reference rows: random (the floor, random actions) and/or simulator (the upper bound, the
                              # simulator as world model; 4-10 s per planned step on physics 7, so measured with
                              # benchmarks/task_feasibility.py rather than in every repro)
  agreement_steps: [0, 5]     # without the upper bound's row, it still plans on DiffusiveGRAIN's and GRAIN's observed
                              # states at these steps, for first-action agreement (policy_stops.md; one plan of
                              # 4-10 s per listed step of each method trial). With `simulator` in references it
                              # plans at every step
  lockstep: 8                 # trials of a batch stepped together: one world-model call per tree level for all
  filmstrip_panels: 5
  # the upper bound's rows when it is not in references: its trials as benchmarks/task_feasibility.py
  # recorded them (--out), shown while they were recorded under these settings (tasks/feasibility.py)
  upper_bound_records: ['reports/feasibility/${size}/table1.json', 'reports/feasibility/${size}/table2.json']

deploy:             # one task in closed loop on rig.type (sim; real: a person runs it); dvc's stage: the simulator
  task: locomotion
  index: 0                    # which seeded initial condition of the task
  method: DiffusiveGRAIN
  out_dir: deploy_runs/${size}
  max_steps: 20
  workspace_mm: [40.0, 560.0, 40.0, 560.0]   # x0, x1, y0, y1: the robot's centre must stay inside
