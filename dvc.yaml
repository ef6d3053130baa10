# Pipeline stages. Params: params.yaml (size), params_stages.yaml (sections), params_sizes.yaml (per-size).
# Outputs with persist: true resume in place (raw trials, training checkpoints).
# Every output lies in its size's folder (raw/${size}, processed/${size}, models/${size}, rollouts/${size},
# deploy_runs/${size}, reports/${size}), and every stage ends with a one-item matrix over the size, so
# dvc.lock keeps one entry per stage and size (capture@default, capture@smoke, ...): switching back to a
# size whose entries still match its code, params and outputs runs nothing.
stages:
  capture:
    cmd: python pipeline/capture.py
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
    - params_stages.yaml:
      - sim
      - rig
      - capture
      - policy.seed               # the experiment set starts from the policy tasks' layouts
      - policy.geometry
      - policy.target_half_mm
      - policy.line_ahead_mm
    - params_sizes.yaml:
      - sizes.${size}.sim
      - sizes.${size}.capture
    outs:
    - raw/${size}:
        persist: true
    matrix:
      size:
      - ${size}
  preexperiments:
    cmd: python pipeline/preexperiments.py
    deps:
    - pipeline/preexperiments.py
    - src/diffusivegrain/__init__.py
    - src/diffusivegrain/stats.py
    - src/diffusivegrain/analysis
    - src/diffusivegrain/config.py
    - src/diffusivegrain/geometry.py
    - src/diffusivegrain/raw
    - src/diffusivegrain/reporting
    - src/diffusivegrain/rig
    - src/diffusivegrain/tracking.py
    - src/diffusivegrain/utils
    - src/diffusivegrain/vision
    - raw/${size}
    params:
    - size
    - params_stages.yaml:
      - preexperiments
    outs:
    - reports/${size}/fig3_pre_experiments.png:
        cache: false
    - reports/${size}/pre_experiments.json:
        cache: false
    - reports/${size}/fig3_ratio_vs_gap.csv:
        cache: false
    - reports/${size}/fig3_pre_experiments.md:
        cache: false
    matrix:
      size:
      - ${size}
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
    - src/diffusivegrain/capture
    - src/diffusivegrain/sim
    - src/diffusivegrain/reporting
    - raw/${size}
    - raw_real
    params:
    - params_stages.yaml:
      - convert
    - params_sizes.yaml:
      - sizes.${size}.convert
    outs:
    - processed/${size}/manipulator.h5
    - processed/${size}/robot.h5
    - processed/${size}/experiment.h5
    - processed/${size}/spacing.h5
    - reports/${size}/convert_report.json:
        cache: false
    matrix:
      size:
      - ${size}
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
    - processed/${size}/robot.h5
    params:
    - params_stages.yaml:
      - augment
    - params_sizes.yaml:
      - sizes.${size}.augment
    outs:
    - processed/${size}/robot_augmented.h5
    - reports/${size}/fig_augmentation.png:
        cache: false
    matrix:
      size:
      - ${size}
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
    - processed/${size}/manipulator.h5
    params:
    - params_stages.yaml:
      - train_env
    - params_sizes.yaml:
      - sizes.${size}.train_env
    outs:
    - models/${size}/env:
        persist: true
    - reports/${size}/train_env_metrics.json:
        cache: false
    matrix:
      size:
      - ${size}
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
    - processed/${size}/robot_augmented.h5
    - processed/${size}/robot.h5
    params:
    - params_stages.yaml:
      - train_robot
    - params_sizes.yaml:
      - sizes.${size}.train_robot
    outs:
    - models/${size}/robot:
        persist: true
    - reports/${size}/train_robot_metrics.json:
        cache: false
    matrix:
      size:
      - ${size}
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
    - models/${size}/env
    - models/${size}/robot
    - processed/${size}/manipulator.h5
    - processed/${size}/robot_augmented.h5
    - processed/${size}/robot.h5
    params:
    - params_stages.yaml:
      - pack_worldmodels
      - train_env.data
      - train_env.out_dir
      - train_robot.data
      - train_robot.out_dir
    outs:
    - models/${size}/worldmodels
    matrix:
      size:
      - ${size}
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
    - processed/${size}/manipulator.h5
    - processed/${size}/robot_augmented.h5
    - processed/${size}/robot.h5
    params:
    - params_stages.yaml:
      - train_e2e
    - params_sizes.yaml:
      - sizes.${size}.train_e2e
    outs:
    - models/${size}/e2e:
        persist: true
    - reports/${size}/train_e2e_metrics.json:
        cache: false
    matrix:
      size:
      - ${size}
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
    - processed/${size}/manipulator.h5
    - processed/${size}/robot_augmented.h5
    - processed/${size}/robot.h5
    params:
    - params_stages.yaml:
      - train_grain
    - params_sizes.yaml:
      - sizes.${size}.train_grain
    outs:
    - models/${size}/grain:
        persist: true
    - reports/${size}/train_grain_metrics.json:
        cache: false
    matrix:
      size:
      - ${size}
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
    - processed/${size}/manipulator.h5
    - processed/${size}/robot_augmented.h5
    - processed/${size}/robot.h5
    params:
    - params_stages.yaml:
      - train_pose_diffusion
    - params_sizes.yaml:
      - sizes.${size}.train_pose_diffusion
    outs:
    - models/${size}/pose_diffusion:
        persist: true
    - reports/${size}/train_pose_diffusion_metrics.json:
        cache: false
    matrix:
      size:
      - ${size}
  evaluate_dataset:
    cmd: python pipeline/evaluate_dataset.py
    deps:
    - pipeline/evaluate_dataset.py
    - src/diffusivegrain/__init__.py
    - src/diffusivegrain/stats.py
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
    - processed/${size}/experiment.h5
    - models/${size}/worldmodels
    - models/${size}/e2e
    - models/${size}/grain
    - models/${size}/pose_diffusion
    params:
    - params_stages.yaml:
      - evaluate_dataset
      - worldmodel
    - params_sizes.yaml:
      - sizes.${size}.evaluate_dataset
      - sizes.${size}.worldmodel
    outs:
    - reports/${size}/table3.md:
        cache: false
    - reports/${size}/table3.csv:
        cache: false
    - reports/${size}/table3.tex:
        cache: false
    - reports/${size}/table3_metrics.json:
        cache: false
    matrix:
      size:
      - ${size}
  fig10:
    cmd: python pipeline/fig10.py
    deps:
    - pipeline/fig10.py
    - src/diffusivegrain/__init__.py
    - src/diffusivegrain/stats.py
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
    - processed/${size}/spacing.h5
    - raw/${size}
    - models/${size}/worldmodels
    - models/${size}/grain
    params:
    - params_stages.yaml:
      - fig10
      - worldmodel
      - capture.raw_dir
    - params_sizes.yaml:
      - sizes.${size}.worldmodel
    outs:
    - reports/${size}/fig10_error_vs_gap.png:
        cache: false
    - reports/${size}/fig10_metrics.json:
        cache: false
    matrix:
      size:
      - ${size}
  policy:
    cmd: python pipeline/policy.py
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
    - models/${size}/grain
    - models/${size}/worldmodels
    - reports/feasibility
    params:
    - size
    - params_stages.yaml:
      - sim
      - planning
      - policy
      - worldmodel
    - params_sizes.yaml:
      - sizes.${size}.sim
      - sizes.${size}.planning
      - sizes.${size}.policy
      - sizes.${size}.worldmodel
    outs:
    - rollouts/${size}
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
    - reports/${size}/policy_metrics.json:
        cache: false
    - reports/${size}/policy_stops.md:
        cache: false
    matrix:
      size:
      - ${size}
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
    - models/${size}/grain
    - models/${size}/worldmodels
    params:
    - size
    - params_stages.yaml:
      - sim
      - planning
      - policy
      - deploy
      - worldmodel
    - params_sizes.yaml:
      - sizes.${size}.sim
      - sizes.${size}.planning
      - sizes.${size}.policy
      - sizes.${size}.deploy
      - sizes.${size}.worldmodel
    outs:
    - deploy_runs/${size}
    matrix:
      size:
      - ${size}
  report:
    cmd: python pipeline/report.py
    deps:
    - pipeline/report.py
    - src/diffusivegrain/__init__.py
    - src/diffusivegrain/reporting
    - src/diffusivegrain/geometry.py
    - src/diffusivegrain/rig
    - src/diffusivegrain/utils
    - src/diffusivegrain/config.py
    - src/diffusivegrain/tracking.py
    - raw/${size}/manifest.json
    - reports/${size}/fig3_pre_experiments.png
    - reports/${size}/pre_experiments.json
    - reports/${size}/fig3_ratio_vs_gap.csv
    - reports/${size}/fig3_pre_experiments.md
    - reports/${size}/convert_report.json
    - reports/${size}/fig_augmentation.png
    - models/${size}/env
    - models/${size}/robot
    - reports/${size}/train_env_metrics.json
    - reports/${size}/train_robot_metrics.json
    - reports/${size}/train_e2e_metrics.json
    - reports/${size}/train_grain_metrics.json
    - reports/${size}/train_pose_diffusion_metrics.json
    - reports/${size}/table3.md
    - reports/${size}/table3.csv
    - reports/${size}/fig10_error_vs_gap.png
    - reports/${size}/table1.md
    - reports/${size}/table1.csv
    - reports/${size}/table2.md
    - reports/${size}/table2.csv
    - reports/${size}/policy_stops.md
    - reports/${size}/fig_policy_filmstrips.png
    - reports/${size}/fig_ood_filmstrips.png
    params:
    - size
    - params_stages.yaml:
      - capture.seed
      - convert
      - augment.seed
      - train_env
      - train_robot
    - params_sizes.yaml:
      - sizes.${size}.convert
      - sizes.${size}.train_env
      - sizes.${size}.train_robot
    outs:
    - reports/${size}/README.md:
        cache: false
    - reports/${size}/fig13_env_predictions.png:
        cache: false
    - reports/${size}/fig14_robot_predictions.png:
        cache: false
    metrics:
    - reports/${size}/summary.json:
        cache: false
    matrix:
      size:
      - ${size}
plots:
- Fig. 3 displacement ratio against gap:
    x: gap_cm
    y:
      reports/${size}/fig3_ratio_vs_gap.csv:
      - fore_aft
      - lateral
      - paper_fore_aft
