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
      - sizes
      - sim
      - rig.type
      - capture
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
