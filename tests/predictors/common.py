from diffusivegrain.predictors import (DiffusionConfig, EnvPredictor, EnvPredictorConfig, Normalizer,
                                       RobotPredictor, RobotPredictorConfig, UNetConfig)

from .synthetic import NORM


def tiny_env(base: int = 8, steps: int = 20, **unet) -> EnvPredictor:
    u = UNetConfig(5, 1, base, unet.pop("channel_mults", [1, 2]), 1, 0.0, 16, **unet)
    d = DiffusionConfig(num_train_timesteps=steps, num_inference_steps=steps)
    return EnvPredictor(EnvPredictorConfig(u, d), Normalizer.from_dict(NORM))


def tiny_robot(base: int = 8, **unet) -> RobotPredictor:
    u = UNetConfig(4, 1, base, unet.pop("channel_mults", [1, 2]), 1, 0.0, None, **unet)
    return RobotPredictor(RobotPredictorConfig(u), Normalizer.from_dict(NORM))
