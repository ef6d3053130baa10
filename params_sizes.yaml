# Per-size overrides, deep-merged over the sections of params_stages.yaml; params.yaml's
# `size:` picks one. Every size names every stage section it may override, so dvc.yaml can
# depend on sizes.<size>.<section>.
sizes:
  paper:
    sim:
      frames_per_action: 10   # video-like sub-action frames, for figures; the predictors learn whole actions
    capture: {}
    convert: {resolution: 400, pairs: action}   # storage measured with benchmarks/bench_convert.py: docs/hdf5_layout.md
    augment: {}
    train_env: {}
    train_robot: {}
    train_e2e: {}
    train_grain: {}
    train_pose_diffusion: {}
    evaluate_dataset: {}
    worldmodel: {sampler: ddpm, num_inference_steps: 150}   # the paper's sampler (Table 4)
    planning: {mode: exhaustive, sampler: {sampler: ddpm, num_inference_steps: 150}}   # the paper's planner
    policy: {}
    deploy: {}
  default:
    sim: {}
    augment: {}
    convert: {resolution: 96}
    train_env:       # chosen on f_e's validation split (docs/fe_tuning.md): x0 prediction + MSE, companded
                     # changes, cosine LR + weight EMA, learnt in a 48 px window on the action (the gantry
                     # legs' pits and the obstacles they move lie inside it; most of the robot's moved
                     # obstacles 90 mm or more up-slope do not: README "What limits f_e"), 16 channels,
                     # four levels, 60 epochs
                     # (20: 0.59x no change on moved obstacles, 40: 0.43x, 60: 0.37x), pixels changing
                     # > 3 mm weighted 5x in the loss (lost obstacles 3.5 / 3.1 % on seeds 0 / 1, against
                     # 3.5 / 6.3 % unweighted); scored with the world models' DDPM-20 sampler
      normalizer: {delta_compand_mm: 10.0}
      window_px: 48
      change_weight: 4.0
      change_mm: 3.0
      unet: {base_channels: 16, channel_mults: [1, 2, 4, 8], num_res_blocks: 1}
      diffusion: {prediction_type: sample, loss: mse}
      train: {epochs: 60, batch_size: 4, lr: 5.0e-4, lr_schedule: cosine, warmup_steps: 50, ema_decay: 0.995}
      eval: {every: 20, n_samples: null, sampler: ddpm, num_inference_steps: 20}
    train_robot:     # chosen by measurement (benchmarks/train_variant.py): companded changes, cosine LR +
                     # weight EMA, 30 epochs x 68 batches of 4 (42 robot trials). In a 50-epoch run the
                     # validation position error was 0.152 cm at epoch 30 and 0.150 at 50 (no change 0.665)
      normalizer: {delta_compand_mm: 10.0}
      unet: {base_channels: 8}
      train: {epochs: 30, batch_size: 4, lr: 1.0e-3, lr_schedule: cosine, warmup_steps: 50, ema_decay: 0.99}
      eval: {every: 10, n_samples: null}
    train_e2e:       # f_e's recipe on both datasets (each epoch 1.5x f_e's samples), chosen on its own
                     # validation split (docs/baseline_tuning.md): the 48 px window, 16 channels and 60
                     # epochs gave 1.45 cm on moved obstacles by epoch 30, against 2.76 for the whole-image,
                     # 8-channel, 20-epoch recipe before; f_e's change-weighted loss gave no clear gain here
      normalizer: {delta_compand_mm: 10.0}
      window_px: 48
      unet: {base_channels: 16, channel_mults: [1, 2, 4, 8], num_res_blocks: 1}
      diffusion: {prediction_type: sample, loss: mse}
      train: {epochs: 60, batch_size: 4, lr: 5.0e-4, lr_schedule: cosine, warmup_steps: 50, ema_decay: 0.995}
      eval: {every: 30, n_samples: null, sampler: ddpm, num_inference_steps: 20}
    train_grain:     # scaled down for the CPU: 36 patches of 16 px at 96 px; epochs chosen per network on its
                     # validation split (docs/baseline_tuning.md): obstacles 40, robot 200 (0.78 cm against
                     # 0.97 at 40)
      vit: {dim: 128, depth: 4, heads: 4}
      train: {epochs: 40, batch_size: 16, lr: 5.0e-4, ema_decay: 0.99}
      robot: {train: {epochs: 200}}
    train_pose_diffusion:   # 50 epochs, chosen on each network's validation split (docs/baseline_tuning.md):
                            # at 200 both overfit (moved obstacles 1.96 cm against 1.74 at 50; robot 0.47 / 0.45)
      train: {epochs: 50}
    evaluate_dataset: {}
    worldmodel: {}
    planning: {}
    policy:
      ood: {trials: 10}   # per slope and row; Table 1 keeps 10 per task and row (the paper's count)
    deploy: {}
    capture:
      protocols:
        pre_spacing: {repeats: 3, lone_trials: 3, directions: [fore_aft, lateral, fore_aft_up]}
        manipulator: {both_legs_per_orientation: 24, single_leg_per_orientation: 4, steps: 8}   # 96 trials
        robot: {af_per_orientation: 4, other_per_orientation: 2, steps: 8}                       # 42 trials
        experiment: {trials: 64, steps: 8}     # 32 validation + 32 test trials
  smoke:
    sim: {}
    augment: {}
    convert: {resolution: 32}
    train_env:
      unet: {base_channels: 4, channel_mults: [1, 2], num_res_blocks: 1}
      train: {epochs: 1, batch_size: 4, lr: 1.0e-3, max_train_batches: 4, max_val_batches: 2}
      eval: {n_samples: 4, num_inference_steps: 5, n_figures: 2}
    train_robot:
      unet: {base_channels: 4, channel_mults: [1, 2], num_res_blocks: 1}
      train: {epochs: 1, batch_size: 4, lr: 1.0e-3, max_train_batches: 4, max_val_batches: 2}
      eval: {n_samples: 4, n_figures: 2}
    train_e2e:
      unet: {base_channels: 4, channel_mults: [1, 2], num_res_blocks: 1}
      train: {epochs: 1, batch_size: 4, lr: 1.0e-3, max_train_batches: 4, max_val_batches: 2}
      eval: {n_samples: 4, num_inference_steps: 5, n_figures: 2}
    train_grain:
      vit: {dim: 32, depth: 1, heads: 2}
      train: {epochs: 1, max_train_batches: 4, max_val_batches: 2}
    train_pose_diffusion:
      mlp: {hidden: 32, layers: 1}
      train: {epochs: 1, max_train_batches: 4, max_val_batches: 2}
    evaluate_dataset: {n_boot: 200, limit: 8}
    worldmodel: {num_inference_steps: 5}
    planning: {beam_width: 2, sampler: {num_inference_steps: 2}}
    policy:
      trials: {manipulation: 1, locomotion: 1, loco_manipulation: 1}
      ood: {trials: 1, slopes_deg: [20.0]}
      max_steps: {manipulation: 3, locomotion: 3, loco_manipulation: 3}
    deploy: {max_steps: 3}
    capture:
      protocols:
        pre_spacing: {repeats: 1, lone_trials: 1, gaps_cm: [0, 8]}
        pre_robot: {trials_per_action: 1, steps: 1}
        manipulator: {both_legs_per_orientation: 1, single_leg_per_orientation: 0, steps: 3}
        robot: {af_per_orientation: 1, other_per_orientation: 0, steps: 3}
        experiment: {trials: 4, steps: 3}
