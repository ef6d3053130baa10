"""World models: one interface (``WorldModel.step``) that image and pose methods both implement.

Methods are chosen by name (``get(name)``, ``names()``); a trained one is one self-describing file
(``load_world_model(path)``, ``WorldModel.save(path)``).
"""
from .base import SystemState, WorldModel
from .registry import UnknownWorldModelError, get, names, register
from .spec import InputSpec, InputSpecError
from .modelfile import WorldModelFileError, load_world_model, read_world_model_file, save_world_model
from .scene import observe
from . import diffusive_grain, e2e_diffusion, grain, no_change, pose_diffusion  # noqa: F401  (registers the methods)
from .diffusive_grain import DiffusiveGRAIN, DiffusiveGRAINNoEAA
from .e2e_diffusion import E2EDiffusion
from .grain import GRAIN
from .no_change import NoChange
from .pose_diffusion import PoseDiffusion

__all__ = ["SystemState", "WorldModel", "UnknownWorldModelError", "get", "names", "register", "InputSpec",
           "InputSpecError", "WorldModelFileError", "load_world_model", "read_world_model_file", "save_world_model",
           "observe", "DiffusiveGRAIN", "DiffusiveGRAINNoEAA", "E2EDiffusion", "GRAIN", "NoChange", "PoseDiffusion"]
