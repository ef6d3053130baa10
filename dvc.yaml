stages:
  capture:
    cmd: python pipeline/capture.py
    deps:
      - pipeline/capture.py
      - src/diffusivegrain/sim
      - src/diffusivegrain/capture
      - src/diffusivegrain/raw
    params:
      - size
      - params_stages.yaml:
          - sim
          - rig
          - capture
      - params_sizes.yaml:
          - sizes.${size}.sim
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
      - src/diffusivegrain/reporting
      - raw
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

  convert:
    cmd: python pipeline/convert.py
    deps:
      - pipeline/convert.py
      - src/diffusivegrain/datasets
      - src/diffusivegrain/vision
      - src/diffusivegrain/raw
      - raw
      - raw_real   # real-rig sessions (dvc add raw_real/<session>); read when convert.raw_dirs names them
    params:
      - params_stages.yaml:
          - convert
      - params_sizes.yaml:
          - sizes.${size}.convert
    outs:
      - processed/manipulator.h5
      - processed/robot.h5
      - processed/experiment.h5
      - reports/${size}/convert_report.json:
          cache: false

  augment:
    cmd: python pipeline/augment.py
    deps:
      - pipeline/augment.py
      - src/diffusivegrain/datasets
      - processed/robot.h5
    params:
      - params_stages.yaml:
          - augment
      - params_sizes.yaml:
          - sizes.${size}.augment
    outs:
      - processed/robot_augmented.h5
      - reports/${size}/fig_augmentation.png:
          cache: false

  train_env:
    cmd: python pipeline/train_env.py
    deps:
      - pipeline/train_env.py
      - src/diffusivegrain/predictors
      - processed/manipulator.h5
    params:
      - params_stages.yaml:
          - train_env
      - params_sizes.yaml:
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
      - processed/robot.h5            # the augmented file's samples are references into it
    params:
      - params_stages.yaml:
          - train_robot
      - params_sizes.yaml:
          - sizes.${size}.train_robot
    outs:
      - models/robot:
          persist: true

  report:
    cmd: python pipeline/report.py
    deps:
      - pipeline/report.py
      - src/diffusivegrain/reporting
      - src/diffusivegrain/utils
      - src/diffusivegrain/config.py
      - src/diffusivegrain/tracking.py
      - raw/manifest.json
      - reports/${size}/fig3_pre_experiments.png
      - reports/${size}/pre_experiments.json
      - reports/${size}/fig3_ratio_vs_gap.csv
      - reports/${size}/convert_report.json
      - reports/${size}/fig_augmentation.png
      - models/env
      - models/robot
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

plots:
  - Fig. 3 displacement ratio against gap:
      x: gap_cm
      y:
        reports/${size}/fig3_ratio_vs_gap.csv: [fore_aft, lateral, paper_fore_aft]
