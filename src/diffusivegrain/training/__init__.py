"""Training: the fit loop (``loop``), its epoch checkpoints and resume check (``checkpoints``) and
the validation metrics (``metrics``), beside the stage orchestration that runs them (``stages``,
``pose_stages``, ``pose_data``: params -> datasets -> fit -> metrics -> model files). The networks,
their configs and the model file stay in :mod:`diffusivegrain.predictors`, which needs nothing from here."""
