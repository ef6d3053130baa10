stages:
  capture:
    cmd: python pipeline/capture.py --no-progress
    deps:
      - pipeline/capture.py
      - src/diffusivegrain/sim
      - src/diffusivegrain/capture
      - src/diffusivegrain/raw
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
      - src/diffusivegrain/analysis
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
      - src/diffusivegrain/datasets
      - src/diffusivegrain/vision
      - src/diffusivegrain/raw
      - raw
    params:
      - convert
      - sizes.${size}.convert
    outs:
      - processed/manipulator.h5
      - processed/robot.h5
      - processed/experiment.h5
    metrics:
      - processed/convert_report.json:
          cache: false

  augment:
    cmd: python pipeline/augment.py
    deps:
      - pipeline/augment.py
      - src/diffusivegrain/datasets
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
      - src/diffusivegrain/predictors
      - processed/manipulator.h5
    params:
      - train_env
      - sizes.${size}.train_env
    outs:
      - models/env:
          persist: true   # resumes from the latest checkpoint after an interruption

  train_robot:
    cmd: python pipeline/train_robot.py
    deps:
      - pipeline/train_robot.py
      - src/diffusivegrain/predictors
      - processed/robot_augmented.h5
    params:
      - train_robot
      - sizes.${size}.train_robot
    outs:
      - models/robot:
          persist: true

  pack_worldmodels:
    cmd: python pipeline/pack_worldmodels.py
    deps:
      - pipeline/pack_worldmodels.py
      - src/diffusivegrain/worldmodels
      - src/diffusivegrain/predictors
      - src/diffusivegrain/datasets
      - src/diffusivegrain/vision
      - src/diffusivegrain/geometry.py
      - src/diffusivegrain/config.py
      - src/diffusivegrain/tracking.py
      - src/diffusivegrain/utils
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
      - src/diffusivegrain/schemas
      - src/diffusivegrain/geometry.py
      - src/diffusivegrain/config.py
      - src/diffusivegrain/tracking.py
      - src/diffusivegrain/utils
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
