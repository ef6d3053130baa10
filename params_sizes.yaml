# Per-size overrides, deep-merged over the sections of params_stages.yaml; params.yaml's
# `size:` picks one. Every size names every stage section it may override, so dvc.yaml can
# depend on sizes.<size>.<section>.
sizes:
  paper:
    sim:
      frames_per_action: 10   # video-like sub-action frames: ~24k manipulator images (paper: 24,590)
    capture: {}
    convert: {resolution: 400, pairs: consecutive, compression: gzip1}   # 178 vs 226 kB/frame with lzf (bench_convert.py)
    augment: {}
    train_env: {}
    train_robot: {}
  default:
    sim: {}
    augment: {}
    convert: {resolution: 96}
    train_env:       # chosen by measurement, see the #5 closing note: x0 prediction + MSE (L1 gave the
                     # per-pixel median, which drops the moved obstacle; epsilon left noise that hid
                     # 98 % of obstacles), companded changes, cosine LR + weight EMA
      normalizer: {delta_compand_mm: 10.0}
      unet: {base_channels: 8, num_res_blocks: 1}
      diffusion: {prediction_type: sample, loss: mse}
      train: {epochs: 30, batch_size: 4, lr: 5.0e-4, lr_schedule: cosine, warmup_steps: 50, ema_decay: 0.995}
      eval: {every: 10, n_samples: null}
    train_robot:     # chosen by measurement, see the #5 closing note: companded changes, cosine LR +
                     # weight EMA, 50 epochs x 68 batches of 4 (42 robot trials)
      normalizer: {delta_compand_mm: 10.0}
      unet: {base_channels: 8}
      train: {epochs: 50, batch_size: 4, lr: 1.0e-3, lr_schedule: cosine, warmup_steps: 50, ema_decay: 0.99}
      eval: {every: 10, n_samples: null}
    capture:
      protocols:
        pre_spacing: {repeats: 3, lone_trials: 3, directions: [fore_aft, lateral, fore_aft_up]}
        manipulator: {both_legs_per_orientation: 24, single_leg_per_orientation: 4, steps: 8}   # 96 trials
        robot: {af_per_orientation: 4, other_per_orientation: 2, steps: 8}                       # 42 trials
        experiment: {trials: 12, steps: 8}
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
    capture:
      protocols:
        pre_spacing: {repeats: 1, lone_trials: 1, gaps_cm: [0, 8]}
        pre_robot: {trials_per_action: 1, steps: 1}
        manipulator: {both_legs_per_orientation: 1, single_leg_per_orientation: 0, steps: 3}
        robot: {af_per_orientation: 1, other_per_orientation: 0, steps: 3}
        experiment: {trials: 2, steps: 3}
