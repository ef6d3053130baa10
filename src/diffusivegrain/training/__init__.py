"""Training orchestration (params -> datasets -> fit -> metrics -> model files), kept apart from the
model code in :mod:`diffusivegrain.predictors`."""
