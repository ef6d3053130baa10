"""Raw trials -> HDF5 datasets (state, action image, label), obstacle augmentation, torch Dataset.
Layout: docs/hdf5_layout.md."""
from .action_image import ActionImageSpec, action_image
from .convert import ConvertConfig, ConvertError, convert_dataset, split_trials
from .h5io import SCHEMA_VERSION
from .torch_dataset import DepthActionDataset, normalizer_params

__all__ = ["ActionImageSpec", "action_image", "ConvertConfig", "ConvertError", "convert_dataset",
           "split_trials", "SCHEMA_VERSION", "DepthActionDataset", "normalizer_params"]
