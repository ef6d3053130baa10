"""f_e (conditional DDPM U-Net) and f_r (U-Net) predictors, their training and checkpoints.

Tensor convention everywhere: state (B,1,H,W), action (B,3,H,W), change / next state (B,1,H,W).
"""
from .normalizer import Normalizer, NormalizerError
from .unet import UNet, UNetConfig
from .diffusion import ConditionalDiffusion, DiffusionConfig, make_scheduler
from .base import Predictor
from .env_predictor import EnvPredictor, EnvPredictorConfig, paper_env_unet
from .robot_predictor import RobotPredictor, RobotPredictorConfig, paper_robot_unet
from .checkpoint import (CheckpointConfigError, CheckpointError, file_hash, latest_checkpoint, load_checkpoint,
                         load_predictor, save_checkpoint)

__all__ = [
    "Normalizer", "NormalizerError", "UNet", "UNetConfig", "ConditionalDiffusion", "DiffusionConfig",
    "make_scheduler", "Predictor", "EnvPredictor", "EnvPredictorConfig", "paper_env_unet", "RobotPredictor",
    "RobotPredictorConfig", "paper_robot_unet", "CheckpointConfigError", "CheckpointError", "file_hash",
    "latest_checkpoint", "load_checkpoint", "load_predictor", "save_checkpoint",
]
