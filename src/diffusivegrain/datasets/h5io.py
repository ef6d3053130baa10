"""HDF5 writing shared by convert and augment: frame-wise chunks, no timestamps, atomic rename.

Layout (schema version ``SCHEMA_VERSION``; documented in docs/hdf5_layout.md)::

    /frames/height_mm      (F, H, W) float32  rectified tank height I (mm), chunk (1, H, W)
    /frames/robot_mask     (F, H, W) uint8    robot pixel set p (1 = robot), chunk (1, H, W)
    /frames/robot          (F, 3)    float32  image-derived robot (x mm, y mm, phi rad); NaN if none
    /frames/obstacles      (F, 5, 2) float32  image-derived obstacle centres of mass (mm); NaN padded
    /frames/n_obstacles    (F,)      int8
    /frames/trial          (F,)      int32    row in /trials
    /frames/raw_index      (F,)      int32    frame index in the raw trial
    /frames/sha256         (F,)      S64      checksum of the source PNG
    /samples/state_frame   (N,)      int64    row in /frames of I_t
    /samples/next_frame    (N,)      int64    row in /frames of I_{t+1}
    /samples/action        (N, 3, H, W) uint8 RGB action image A_t, chunk (1, 3, H, W)
    /samples/action_id     (N,)      int64    0..5 LFE RFE LP RP FP AF, 6..8 both left right
    /samples/action_pose   (N, 3)    float32  pose the action image was placed from
    /samples/trial, step, sub (N,) int32; slope_deg, orientation_deg (N,) float32
    /trials/trial_id, protocol (T,) S; /trials/split (T,) S; /trials/sha256 (T,) S64
    /splits/train|val|test (n,) int64 sample indices
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ..utils.atomic import fsync_dir

SCHEMA_VERSION = 1
MAX_OBSTACLES = 5


class H5Writer:
    """Appends frames and samples; ``close(commit=True)`` renames the temp file onto the target."""

    def __init__(self, target: str | os.PathLike, res: tuple[int, int], compression: str | None):
        self.target = Path(target)
        self.target.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = self.target.with_name(f".{self.target.name}.tmp")
        self.tmp.unlink(missing_ok=True)
        # libver 'earliest' + no times: the same input gives the same bytes
        self.f = h5py.File(self.tmp, "w", libver="earliest", track_order=False)
        h, w = res
        comp: dict[str, Any] = {}
        if compression == "lzf":
            comp = {"compression": "lzf"}
        elif compression and compression.startswith("gzip"):
            comp = {"compression": "gzip", "compression_opts": int(compression[4:] or 4)}
        self.comp = comp
        self.ds: dict[str, h5py.Dataset] = {}
        self._mk("frames/height_mm", (h, w), np.float32, comp, shuffle=bool(comp))
        self._mk("frames/robot_mask", (h, w), np.uint8, comp or {"compression": "lzf"})
        self._mk("frames/robot", (3,), np.float32)
        self._mk("frames/obstacles", (MAX_OBSTACLES, 2), np.float32)
        self._mk("frames/n_obstacles", (), np.int8)
        self._mk("frames/trial", (), np.int32)
        self._mk("frames/raw_index", (), np.int32)
        self._mk("frames/sha256", (), "S64")
        self._mk("samples/state_frame", (), np.int64)
        self._mk("samples/next_frame", (), np.int64)
        self._mk("samples/action", (3, h, w), np.uint8, comp or {"compression": "lzf"})
        self._mk("samples/action_id", (), np.int64)
        self._mk("samples/action_pose", (3,), np.float32)
        for k in ("trial", "step", "sub"):
            self._mk(f"samples/{k}", (), np.int32)
        for k in ("slope_deg", "orientation_deg"):
            self._mk(f"samples/{k}", (), np.float32)
        self.n_frames = 0
        self.n_samples = 0

    def _mk(self, name: str, shape: tuple, dtype, comp: dict | None = None, shuffle: bool = False) -> None:
        image = len(shape) >= 2 and shape[-1] > 8
        chunks = (1, *shape) if image else (4096, *shape)
        self.ds[name] = self.f.create_dataset(
            name, shape=(0, *shape), maxshape=(None, *shape), dtype=dtype, chunks=chunks,
            track_times=False, shuffle=shuffle, **((comp or {}) if image else {}))

    def _append(self, name: str, arr) -> None:
        d = self.ds[name]
        arr = np.asarray(arr, dtype=d.dtype)
        n = d.shape[0]
        d.resize(n + arr.shape[0], axis=0)
        d[n:] = arr

    def add_frames(self, cols: dict[str, np.ndarray]) -> int:
        """Append a block of frames; returns the first new frame row."""
        first = self.n_frames
        for k, v in cols.items():
            self._append(f"frames/{k}", v)
        self.n_frames += len(cols["trial"])
        return first

    def add_samples(self, cols: dict[str, np.ndarray]) -> int:
        first = self.n_samples
        for k, v in cols.items():
            self._append(f"samples/{k}", v)
        self.n_samples += len(cols["trial"])
        return first

    def finish(self, trials: list[dict], splits: dict[str, np.ndarray], attrs: dict[str, Any]) -> None:
        for key in ("trial_id", "protocol", "split", "sha256"):
            vals = [str(t[key]).encode() for t in trials]
            width = max([len(v) for v in vals] + [1])
            self.f.create_dataset(f"trials/{key}", data=np.array(vals, dtype=f"S{width}"), track_times=False)
        for name in ("train", "val", "test"):
            self.f.create_dataset(f"splits/{name}", data=np.asarray(splits.get(name, []), np.int64), track_times=False)
        for k, v in attrs.items():
            self.f.attrs[k] = json.dumps(v, sort_keys=True) if isinstance(v, (dict, list)) and not _numeric(v) else v

    def close(self, commit: bool) -> None:
        self.f.close()
        if commit:
            with open(self.tmp, "rb+") as fh:
                os.fsync(fh.fileno())
            os.replace(self.tmp, self.target)
            fsync_dir(self.target.parent)
        else:
            self.tmp.unlink(missing_ok=True)


def _numeric(v) -> bool:
    return isinstance(v, (list, tuple)) and all(isinstance(x, (int, float)) for x in v)


def read_attr(f: h5py.File, key: str):
    v = f.attrs[key]
    if isinstance(v, (bytes, str)):
        s = v.decode() if isinstance(v, bytes) else v
        try:
            return json.loads(s)
        except json.JSONDecodeError:
            return s
    return v


class H5ReadError(OSError):
    """A processed HDF5 file cannot be read; the message names the file, the dataset and the fix."""


def _fix(path) -> str:
    return f"the file is truncated or corrupt: restore it (dvc checkout {path}) or rerun convert (dvc repro convert)"


class _Checked:
    """An h5py group or dataset whose read errors name the file and the dataset."""

    def __init__(self, obj, path: str):
        self._obj, self._path = obj, path

    def _fail(self, name: str, e: Exception) -> H5ReadError:
        return H5ReadError(f"{self._path}: dataset '{name}': {e}; {_fix(self._path)}")

    def __getitem__(self, key):
        try:
            v = self._obj[key]
        except (OSError, KeyError, ValueError, RuntimeError) as e:
            name = f"{self._obj.name.rstrip('/')}/{key}" if isinstance(key, str) else self._obj.name
            raise self._fail(name.lstrip("/"), e) from None
        return _Checked(v, self._path) if isinstance(v, (h5py.Group, h5py.Dataset)) else v

    def __iter__(self):
        return iter(self._obj)

    def __len__(self):
        return len(self._obj)

    def __contains__(self, key):
        return key in self._obj

    def __getattr__(self, name):  # attrs, shape, dtype, keys, ...
        return getattr(self._obj, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._obj.close()


def open_h5(path: str | os.PathLike) -> _Checked:
    """Open a processed HDF5 file for reading; an unreadable file or dataset raises
    :class:`H5ReadError` naming the file and the dataset, and saying how to regenerate it."""
    try:
        f = h5py.File(path, "r")
    except FileNotFoundError:
        raise H5ReadError(f"{path}: missing; run convert first (dvc repro convert)") from None
    except OSError as e:
        raise H5ReadError(f"{path}: not a readable HDF5 file ({e}); {_fix(path)}") from None
    return _Checked(f, str(path))
