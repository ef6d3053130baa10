# The paper's reported numbers (Hu, Wu, Qian, Seita; CoRL 2025), the one place every table reads them.
# source: "paper" = the LaTeX text; "draft" = the authors' public plot scripts (not in the paper text).
table1:   # policy execution, 10 trials per task and method; MAE in cm (mean +- std), success %
  source: paper
  rows:
    - {task: manipulation, method: GRAIN, mae_cm: 2.71, mae_std_cm: 0.91, success: 0.60, trials: 10}
    - {task: manipulation, method: DiffusiveGRAIN, mae_cm: 2.03, mae_std_cm: 0.84, success: 0.80, trials: 10}
    - {task: locomotion, method: GRAIN, mae_cm: 1.34, mae_std_cm: 0.46, success: 0.80, trials: 10}
    - {task: locomotion, method: DiffusiveGRAIN, mae_cm: 1.21, mae_std_cm: 0.38, success: 0.90, trials: 10}
    - {task: loco_manipulation, method: GRAIN, mae_cm: 3.24, mae_std_cm: 1.24, success: 0.20, trials: 10}
    - {task: loco_manipulation, method: DiffusiveGRAIN, mae_cm: 2.31, mae_std_cm: 0.98, success: 0.70, trials: 10}
table2:   # out of distribution: loco-manipulation with real rocks, DiffusiveGRAIN, 20 trials per slope
  source: paper
  rows:
    - {slope_deg: 16, mae_cm: 2.61, mae_std_cm: 1.02, success: 0.65, trials: 20}
    - {slope_deg: 20, mae_cm: 2.39, mae_std_cm: 0.96, success: 0.70, trials: 20}
    - {slope_deg: 24, mae_cm: 2.57, mae_std_cm: 0.92, success: 0.65, trials: 20}
table3:   # experiment dataset, MAE in cm (mean +- std)
  source: paper
  rows:
    - {method: E2E-Diffusion, obstacle_cm: 3.81, obstacle_std_cm: 1.25, robot_cm: 2.25, robot_std_cm: 0.96}
    - {method: Pose-Diffusion, obstacle_cm: 5.04, obstacle_std_cm: 1.66, robot_cm: 2.94, robot_std_cm: 1.03}
    - {method: GRAIN, obstacle_cm: 2.91, obstacle_std_cm: 0.88, robot_cm: 1.26, robot_std_cm: 0.41}
    - {method: DiffusiveGRAIN, obstacle_cm: 2.44, obstacle_std_cm: 0.78, robot_cm: 1.17, robot_std_cm: 0.32}
    - {method: DiffusiveGRAIN without EAA, obstacle_cm: 2.80, obstacle_std_cm: 0.84, robot_cm: 1.17, robot_std_cm: 0.32}
fig10:    # prediction error (cm) against the gap between two obstacles (cm)
  source: draft
  gaps_cm: [0, 2, 4, 6, 8]
  GRAIN: [4.66, 3.98, 2.45, 1.91, 1.78]
  DiffusiveGRAIN: [2.71, 2.05, 2.12, 1.83, 1.74]
fig3:     # pre-experiments
  fore_aft_ratio: {source: paper, by_gap_cm: {0: 0.42, 2: 0.67}}
  robot_fore_aft_cm: {source: draft, AF: 2.61, RP: 0.62, LP: 0.59, FP: 0.26, LFE: 0.16, RFE: 0.15}
table4:   # f_e hyperparameters
  source: paper
  diffusion_steps: 150
  beta_schedule: "linear (0.0001 -> 0.025)"
  sampler: DDPM
  base_channels: 64
  channel_mults: [1, 2, 4, 8, 16]
  num_res_blocks: 2
  dropout: 0.1
  time_emb_dim: 32
  activation: ReLU
  optimizer: AdamW
  lr: 1.0e-5
  weight_decay: 1.0e-5
  batch_size: 1
  resolution: 400
  normalization: "[-1, 1]"
table5:   # f_r hyperparameters
  source: paper
  base_channels: 64
  channel_mults: [1, 2, 4, 8]
  num_res_blocks: 2
  activation: ReLU
  dropout: 0.1
  optimizer: AdamW
  lr: 1.0e-4
  weight_decay: 1.0e-4
  batch_size: 1
  resolution: 400
  normalization: "[-1, 1]"
costs:    # Sec. 4.4 and appendix D
  source: paper
  w1: 0.6
  w2: 0.4
  alpha: 4.0
  beta_rad: 0.7853981633974483
  w3: 0.8
  w4: 0.2
  w5: 0.4
  w6: 0.6
  horizon: 4
  gamma: 0.8
data:
  source: paper
  manipulator_trials: 240
  manipulator_images: 24590
  robot_trials: 60
  robot_images: 13480
  pre_experiment_trials: 75
