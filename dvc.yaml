stages:
  capture:
    cmd: python pipeline/capture.py --no-progress
    deps:
      - pipeline/capture.py
      - src/diffusivegrain/__init__.py
      - src/diffusivegrain/capture
      - src/diffusivegrain/config.py
      - src/diffusivegrain/geometry.py
      - src/diffusivegrain/raw
      - src/diffusivegrain/rig
      - src/diffusivegrain/sim
      - src/diffusivegrain/tracking.py
      - src/diffusivegrain/utils
    params:
      - size
      - sim
      - sizes.${size}.sim
      - rig.type
      - capture
      - sizes.${size}.capture
    outs:
      - raw:
          persist: true   # resumes: trials already complete are kept and skipped

  preexperiments:
    cmd: python pipeline/preexperiments.py
    deps:
      - pipeline/preexperiments.py
      - src/diffusivegrain/__init__.py
      - src/diffusivegrain/analysis
      - src/diffusivegrain/config.py
      - src/diffusivegrain/geometry.py
      - src/diffusivegrain/raw
      - src/diffusivegrain/reporting
      - src/diffusivegrain/rig
      - src/diffusivegrain/tracking.py
      - src/diffusivegrain/utils
      - src/diffusivegrain/vision
      - raw
    params:
      - preexperiments
    outs:
      - reports/fig3_pre_experiments.png:
          cache: false
    metrics:
      - reports/pre_experiments.json:
          cache: false

  convert:
    cmd: python pipeline/convert.py
    deps:
      - pipeline/convert.py
      - src/diffusivegrain/__init__.py
      - src/diffusivegrain/config.py
      - src/diffusivegrain/datasets
      - src/diffusivegrain/geometry.py
      - src/diffusivegrain/raw
      - src/diffusivegrain/rig
      - src/diffusivegrain/tracking.py
      - src/diffusivegrain/utils
      - src/diffusivegrain/vision
      - raw
    params:
      - convert
      - sizes.${size}.convert
    outs:
      - processed/manipulator.h5
      - processed/robot.h5
      - processed/experiment.h5
      - processed/spacing.h5
    metrics:
      - processed/convert_report.json:
          cache: false

  augment:
    cmd: python pipeline/augment.py
    deps:
      - pipeline/augment.py
      - src/diffusivegrain/__init__.py
      - src/diffusivegrain/config.py
      - src/diffusivegrain/datasets
      - src/diffusivegrain/geometry.py
      - src/diffusivegrain/raw
      - src/diffusivegrain/rig
      - src/diffusivegrain/tracking.py
      - src/diffusivegrain/utils
      - src/diffusivegrain/vision
      - processed/robot.h5
    params:
      - augment
      - sizes.${size}.augment
    outs:
      - processed/robot_augmented.h5
      - reports/fig_augmentation.png:
          cache: false

  train_env:
    cmd: python pipeline/train_env.py
    deps:
      - pipeline/train_env.py
      - src/diffusivegrain/__init__.py
      - src/diffusivegrain/config.py
      - src/diffusivegrain/datasets
      - src/diffusivegrain/geometry.py
      - src/diffusivegrain/predictors
      - src/diffusivegrain/raw
      - src/diffusivegrain/rig
      - src/diffusivegrain/tracking.py
      - src/diffusivegrain/training
      - src/diffusivegrain/utils
      - src/diffusivegrain/vision
      - processed/manipulator.h5
    params:
      - train_env
      - sizes.${size}.train_env
    outs:
      - models/env:
          persist: true   # resumes from the latest checkpoint after an interruption
    metrics:
      - reports/${size}/train_env_metrics.json:
          cache: false

  train_robot:
    cmd: python pipeline/train_robot.py
    deps:
      - pipeline/train_robot.py
      - src/diffusivegrain/__init__.py
      - src/diffusivegrain/config.py
      - src/diffusivegrain/datasets
      - src/diffusivegrain/geometry.py
      - src/diffusivegrain/predictors
      - src/diffusivegrain/raw
      - src/diffusivegrain/rig
      - src/diffusivegrain/tracking.py
      - src/diffusivegrain/training
      - src/diffusivegrain/utils
      - src/diffusivegrain/vision
      - processed/robot_augmented.h5
    params:
      - train_robot
      - sizes.${size}.train_robot
    outs:
      - models/robot:
          persist: true
    metrics:
      - reports/${size}/train_robot_metrics.json:
          cache: false

  pack_worldmodels:
    cmd: python pipeline/pack_worldmodels.py
    deps:
      - pipeline/pack_worldmodels.py
      - src/diffusivegrain/__init__.py
      - src/diffusivegrain/config.py
      - src/diffusivegrain/datasets
      - src/diffusivegrain/geometry.py
      - src/diffusivegrain/predictors
      - src/diffusivegrain/raw
      - src/diffusivegrain/rig
      - src/diffusivegrain/tracking.py
      - src/diffusivegrain/utils
      - src/diffusivegrain/vision
      - src/diffusivegrain/worldmodels
      - models/env
      - models/robot
      - processed/manipulator.h5
      - processed/robot_augmented.h5
    params:
      - pack_worldmodels
      - train_env.data
      - train_env.out_dir
      - train_robot.data
      - train_robot.out_dir
    outs:
      - models/worldmodels

  train_e2e:
    cmd: python pipeline/train_e2e.py
    deps:
      - pipeline/train_e2e.py
      - src/diffusivegrain/__init__.py
      - src/diffusivegrain/config.py
      - src/diffusivegrain/datasets
      - src/diffusivegrain/geometry.py
      - src/diffusivegrain/predictors
      - src/diffusivegrain/raw
      - src/diffusivegrain/rig
      - src/diffusivegrain/tracking.py
      - src/diffusivegrain/training
      - src/diffusivegrain/utils
      - src/diffusivegrain/vision
      - src/diffusivegrain/worldmodels
      - processed/manipulator.h5
      - processed/robot_augmented.h5
    params:
      - train_e2e
      - sizes.${size}.train_e2e
    outs:
      - models/e2e:
          persist: true
    metrics:
      - reports/${size}/train_e2e_metrics.json:
          cache: false

  train_grain:
    cmd: python pipeline/train_grain.py
    deps:
      - pipeline/train_grain.py
      - src/diffusivegrain/__init__.py
      - src/diffusivegrain/config.py
      - src/diffusivegrain/datasets
      - src/diffusivegrain/geometry.py
      - src/diffusivegrain/predictors
      - src/diffusivegrain/raw
      - src/diffusivegrain/rig
      - src/diffusivegrain/tracking.py
      - src/diffusivegrain/training
      - src/diffusivegrain/utils
      - src/diffusivegrain/vision
      - src/diffusivegrain/worldmodels
      - processed/manipulator.h5
      - processed/robot_augmented.h5
    params:
      - train_grain
      - sizes.${size}.train_grain
    outs:
      - models/grain:
          persist: true
    metrics:
      - reports/${size}/train_grain_metrics.json:
          cache: false

  train_pose_diffusion:
    cmd: python pipeline/train_pose_diffusion.py
    deps:
      - pipeline/train_pose_diffusion.py
      - src/diffusivegrain/__init__.py
      - src/diffusivegrain/config.py
      - src/diffusivegrain/datasets
      - src/diffusivegrain/geometry.py
      - src/diffusivegrain/predictors
      - src/diffusivegrain/raw
      - src/diffusivegrain/rig
      - src/diffusivegrain/tracking.py
      - src/diffusivegrain/training
      - src/diffusivegrain/utils
      - src/diffusivegrain/vision
      - src/diffusivegrain/worldmodels
      - processed/manipulator.h5
      - processed/robot_augmented.h5
    params:
      - train_pose_diffusion
      - sizes.${size}.train_pose_diffusion
    outs:
      - models/pose_diffusion:
          persist: true
    metrics:
      - reports/${size}/train_pose_diffusion_metrics.json:
          cache: false

  evaluate_dataset:
    cmd: python pipeline/evaluate_dataset.py
    deps:
      - pipeline/evaluate_dataset.py
      - src/diffusivegrain/__init__.py
      - src/diffusivegrain/config.py
      - src/diffusivegrain/datasets
      - src/diffusivegrain/evaluation
      - src/diffusivegrain/geometry.py
      - src/diffusivegrain/predictors
      - src/diffusivegrain/raw
      - src/diffusivegrain/reporting
      - src/diffusivegrain/rig
      - src/diffusivegrain/tracking.py
      - src/diffusivegrain/utils
      - src/diffusivegrain/vision
      - src/diffusivegrain/worldmodels
      - processed/experiment.h5
      - models/worldmodels
      - models/e2e
      - models/grain
      - models/pose_diffusion
    params:
      - evaluate_dataset
      - sizes.${size}.evaluate_dataset
      - worldmodel
    outs:
      - reports/${size}/table3.md:
          cache: false
      - reports/${size}/table3.csv:
          cache: false
      - reports/${size}/table3.tex:
          cache: false
    metrics:
      - reports/${size}/table3_metrics.json:
          cache: false

  fig10:
    cmd: python pipeline/fig10.py
    deps:
      - pipeline/fig10.py
      - src/diffusivegrain/__init__.py
      - src/diffusivegrain/config.py
      - src/diffusivegrain/datasets
      - src/diffusivegrain/evaluation
      - src/diffusivegrain/geometry.py
      - src/diffusivegrain/predictors
      - src/diffusivegrain/raw
      - src/diffusivegrain/reporting
      - src/diffusivegrain/rig
      - src/diffusivegrain/tracking.py
      - src/diffusivegrain/utils
      - src/diffusivegrain/vision
      - src/diffusivegrain/worldmodels
      - processed/spacing.h5
      - raw
      - models/worldmodels
      - models/grain
    params:
      - fig10
      - worldmodel
      - capture.raw_dir
    outs:
      - reports/${size}/fig10_error_vs_gap.png:
          cache: false
    metrics:
      - reports/${size}/fig10_metrics.json:
          cache: false

  policy:
    cmd: python pipeline/policy.py --no-progress
    deps:
      - pipeline/policy.py
      - src/diffusivegrain/__init__.py
      - src/diffusivegrain/planning
      - src/diffusivegrain/tasks
      - src/diffusivegrain/worldmodels
      - src/diffusivegrain/predictors
      - src/diffusivegrain/datasets
      - src/diffusivegrain/vision
      - src/diffusivegrain/sim
      - src/diffusivegrain/rig
      - src/diffusivegrain/capture
      - src/diffusivegrain/raw
      - src/diffusivegrain/schemas
      - src/diffusivegrain/reporting
      - src/diffusivegrain/geometry.py
      - src/diffusivegrain/config.py
      - src/diffusivegrain/tracking.py
      - src/diffusivegrain/utils
      - models/grain
      - models/worldmodels
    params:
      - size
      - sim
      - sizes.${size}.sim
      - planning
      - sizes.${size}.planning
      - policy
      - sizes.${size}.policy
      - worldmodel
    outs:
      - rollouts
      - reports/${size}/table1.md:
          cache: false
      - reports/${size}/table1.csv:
          cache: false
      - reports/${size}/table1.tex:
          cache: false
      - reports/${size}/table2.md:
          cache: false
      - reports/${size}/table2.csv:
          cache: false
      - reports/${size}/table2.tex:
          cache: false
      - reports/${size}/fig_policy_filmstrips.png:
          cache: false
      - reports/${size}/fig_ood_filmstrips.png:
          cache: false
      - reports/${size}/policy_trials.json:
          cache: false
    metrics:
      - reports/${size}/policy_metrics.json:
          cache: false

  deploy:
    cmd: python pipeline/deploy.py
    deps:
      - pipeline/deploy.py
      - src/diffusivegrain/__init__.py
      - src/diffusivegrain/deploy.py
      - src/diffusivegrain/planning
      - src/diffusivegrain/tasks
      - src/diffusivegrain/worldmodels
      - src/diffusivegrain/predictors
      - src/diffusivegrain/datasets
      - src/diffusivegrain/vision
      - src/diffusivegrain/sim
      - src/diffusivegrain/rig
      - src/diffusivegrain/capture
      - src/diffusivegrain/raw
      - src/diffusivegrain/reporting
      - src/diffusivegrain/schemas
      - src/diffusivegrain/geometry.py
      - src/diffusivegrain/config.py
      - src/diffusivegrain/tracking.py
      - src/diffusivegrain/utils
      - models/grain
      - models/worldmodels
    params:
      - size
      - sim
      - sizes.${size}.sim
      - planning
      - sizes.${size}.planning
      - policy
      - sizes.${size}.policy
      - deploy
      - sizes.${size}.deploy
      - worldmodel
    outs:
      - deploy_runs
