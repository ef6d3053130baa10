"""PyTorch view of a converted (or augmented) HDF5 file.

The file is opened lazily on first access in each process and the handle is dropped when
pickled, so the Dataset is safe with DataLoader workers under fork and spawn.
"""
from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import torch
from torch.utils.data import Dataset

from .h5io import SCHEMA_VERSION, SampleReader, open_h5


def _norm(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
    return np.clip((x - lo) * (2.0 / (hi - lo)) - 1.0, -1.0, 1.0).astype(np.float32)


def normalizer_params(h5_path: str | Path) -> dict[str, tuple[float, float]]:
    """The two fixed affine ranges the predictors' Normalizer is built from (and mm_per_px)."""
    with open_h5(h5_path) as f:
        return {"state_range_mm": tuple(map(float, f.attrs["state_range_mm"])),
                "delta_range_mm": tuple(map(float, f.attrs["delta_range_mm"])),
                "mm_per_px": float(f.attrs["mm_per_px"])}


class DepthActionDataset(Dataset):
    """Items: dict of tensors

    - ``state`` (1, H, W) float32: I_t normalised with state_range_mm, in [-1, 1]
    - ``action`` (3, H, W) float32: RGB action image in [-1, 1] (black background = -1)
    - ``target`` (1, H, W) float32: I_{t+1} - I_t normalised with delta_range_mm, in [-1, 1]
    - ``action_id`` int64 scalar: 0..5 LFE RFE LP RP FP AF, 6..8 manipulator both / left / right
    - ``state_mm``, ``next_state_mm`` (1, H, W) float32 in mm; ``robot_mask`` (1, H, W) bool (p_t)
    - ``index`` int64: the sample's row in the file

    ``normalizer``: anything with ``state_to_norm`` / ``delta_to_norm`` (the predictors'
    Normalizer, e.g. with companded changes); default: the file's two affine ranges.
    """

    def __init__(self, h5_path: str | Path, split: str | None = "train", with_mm: bool = True, normalizer=None):
        self.path = str(h5_path)
        self.normalizer = normalizer
        self.split = split
        self.with_mm = with_mm
        with open_h5(self.path) as f:
            v = int(f.attrs.get("schema_version", -1))
            if v != SCHEMA_VERSION:
                raise ValueError(f"{self.path}: schema_version {v}, this reader needs {SCHEMA_VERSION}")
            if split is None:
                self.indices = np.arange(int(f.attrs["n_samples"]), dtype=np.int64)
            elif split in ("train", "val", "test"):
                self.indices = f[f"splits/{split}"][()].astype(np.int64)
            else:
                raise ValueError(f"split must be 'train', 'val', 'test' or None, got {split!r}")
            self.state_range = tuple(map(float, f.attrs["state_range_mm"]))
            self.delta_range = tuple(map(float, f.attrs["delta_range_mm"]))
            self.mm_per_px = float(f.attrs["mm_per_px"])
        reader = SampleReader(self.path)
        try:
            self.action_id = reader.src["samples/action_id"][()]
            if reader.source_sample is not None:
                self.action_id = self.action_id[reader.source_sample]
        finally:
            reader.close()
        self._f: SampleReader | None = None

    def normalizer_params(self) -> dict[str, tuple[float, float]]:
        return {"state_range_mm": self.state_range, "delta_range_mm": self.delta_range}

    def _file(self) -> SampleReader:
        if self._f is None:
            self._f = SampleReader(self.path)
        return self._f

    def __getstate__(self):
        d = dict(self.__dict__)
        d["_f"] = None  # never pickle an open handle (spawn workers open their own)
        return d

    def _state_n(self, mm: np.ndarray) -> np.ndarray:
        if self.normalizer is None:
            return _norm(mm, *self.state_range)
        return np.clip(self.normalizer.state_to_norm(mm), -1.0, 1.0).astype(np.float32)

    def _delta_n(self, mm: np.ndarray) -> np.ndarray:
        if self.normalizer is None:
            return _norm(mm, *self.delta_range)
        return np.clip(self.normalizer.delta_to_norm(mm), -1.0, 1.0).astype(np.float32)

    def __len__(self) -> int:
        return len(self.indices)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        n = int(self.indices[i])
        f = self._file()
        s_mm, n_mm = f.heights(n)
        act = f.action(n)
        item = {
            "state": torch.from_numpy(self._state_n(s_mm)[None]),
            "action": torch.from_numpy((act.astype(np.float32) / np.float32(127.5)) - np.float32(1.0)),
            "target": torch.from_numpy(self._delta_n(n_mm - s_mm)[None]),
            "action_id": torch.tensor(int(self.action_id[n]), dtype=torch.int64),
            "index": torch.tensor(n, dtype=torch.int64),
        }
        if self.with_mm:
            item["state_mm"] = torch.from_numpy(np.ascontiguousarray(s_mm)[None])
            item["next_state_mm"] = torch.from_numpy(np.ascontiguousarray(n_mm)[None])
            item["robot_mask"] = torch.from_numpy(f.robot_mask(n)[None].astype(bool))
        return item

    def close(self) -> None:
        if self._f is not None:
            self._f.close()
            self._f = None

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
