# The pipeline's size. This file holds the selector alone, so switching touches one line:
#   paper    the paper's trial counts, 400x400, Tables 4/5 (meant for a GPU)
#   default  runs end to end on a 2-core, 24 GiB laptop CPU
#   smoke    CI, minutes
# Switch:       dvc exp run -S size=smoke     (or edit the line below and run dvc repro)
# Go back:      dvc exp run -S size=default   (or: git checkout params.yaml && dvc checkout && dvc repro)
# Stage settings: params_stages.yaml; per-size overrides: params_sizes.yaml.
size: default
