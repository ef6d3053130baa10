"""The networks (f_e: conditional DDPM U-Net, f_r: U-Net, GRAIN, Pose-Diffusion), their configs and
the self-describing model file (``model_file``); the training loop, epoch checkpoints and training
metrics live in :mod:`diffusivegrain.training`.

Tensor convention everywhere: state (B,1,H,W), action (B,3,H,W), change / next state (B,1,H,W).
"""
from .normalizer import Normalizer, NormalizerError
from .unet import UNet, UNetConfig
from .diffusion import ConditionalDiffusion, DiffusionConfig, make_scheduler
from .base import Predictor
from .env_predictor import EnvPredictor, EnvPredictorConfig, paper_env_unet
from .robot_predictor import RobotPredictor, RobotPredictorConfig, paper_robot_unet
from .model_file import (CheckpointConfigError, CheckpointError, file_hash, load_checkpoint, load_predictor,
                         save_checkpoint)

__all__ = [
    "Normalizer", "NormalizerError", "UNet", "UNetConfig", "ConditionalDiffusion", "DiffusionConfig",
    "make_scheduler", "Predictor", "EnvPredictor", "EnvPredictorConfig", "paper_env_unet", "RobotPredictor",
    "RobotPredictorConfig", "paper_robot_unet", "CheckpointConfigError", "CheckpointError", "file_hash",
    "load_checkpoint", "load_predictor", "save_checkpoint",
]
