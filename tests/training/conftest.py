from predictors.conftest import _seed, env_ds, robot_ds  # noqa: F401  the same fixtures as the predictors' tests
