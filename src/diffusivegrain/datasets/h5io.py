"""HDF5 writing shared by convert and augment: frame-wise chunks, no timestamps, atomic rename.

Layout (schema version ``SCHEMA_VERSION``; documented in docs/hdf5_layout.md)::

    /frames/height         (F, H, W) int16    rectified tank height I in steps of HEIGHT_STEP_MM (0.1 mm;
                                              read with ``read_heights``), chunk (1, H, W)
    /frames/robot_mask     (F, H, W) uint8    robot pixel set p (1 = robot), chunk (1, H, W)
    /frames/robot          (F, 3)    float32  image-derived robot (x mm, y mm, phi rad); NaN if none
    /frames/robot_flag     (F,)      int8     heading: 0 ok, 1 tracked (image ambiguous, heading from the
                                              trial's track), 2 unresolved (phi NaN), 3 no robot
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

import hashlib
import json
import os
import sys
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ..utils.atomic import fsync_dir
from ..utils.process import register_temp, unregister_temp
from ..utils.errors import ProjectError

SCHEMA_VERSION = 2
MAX_OBSTACLES = 5
HEIGHT_STEP_MM = 0.1  # the camera resolves 1 mm; int16 covers -3276.8 .. 3276.7 mm
HEIGHT_LIMITS_MM = (-3276.8, 3276.7)


def encode_heights(mm: np.ndarray) -> np.ndarray:
    """Heights (mm) -> int16 steps of HEIGHT_STEP_MM (rounded: error <= 0.05 mm)."""
    mm = np.asarray(mm, np.float32)
    if not np.isfinite(mm).all() or mm.min(initial=0) < HEIGHT_LIMITS_MM[0] or mm.max(initial=0) > HEIGHT_LIMITS_MM[1]:
        raise ValueError(f"heights must be finite and within {HEIGHT_LIMITS_MM} mm")
    return np.rint(mm / np.float32(HEIGHT_STEP_MM)).astype(np.int16)


def read_heights(f: h5py.File, rows) -> np.ndarray:
    """Heights (mm, float32) of frame row(s) ``rows`` (an int, a slice or sorted indices)."""
    return f["frames/height"][rows].astype(np.float32) * np.float32(HEIGHT_STEP_MM)


def temp_path(target: Path) -> Path:
    """Where a writer builds ``target`` before renaming it into place."""
    return target.with_name(f".{target.name}.tmp")


def clean_stale_temp(target: Path) -> None:
    """Remove the temp file an interrupted run left beside ``target``, saying so."""
    tmp = temp_path(target)
    if tmp.exists():
        size = tmp.stat().st_size
        tmp.unlink()
        print(f"removed stale temp file {tmp} ({size / 1e6:.1f} MB) left by an interrupted run", file=sys.stderr)


def converted_layout(h: int, w: int) -> dict[str, tuple[tuple, Any]]:
    """Datasets of a converted file: name -> (per-row shape, dtype)."""
    out: dict[str, tuple[tuple, Any]] = {
        "frames/height": ((h, w), np.int16), "frames/robot_mask": ((h, w), np.uint8),
        "frames/robot": ((3,), np.float32), "frames/robot_flag": ((), np.int8),
        "frames/obstacles": ((MAX_OBSTACLES, 2), np.float32), "frames/n_obstacles": ((), np.int8),
        "frames/trial": ((), np.int32), "frames/raw_index": ((), np.int32), "frames/sha256": ((), "S64"),
        "samples/state_frame": ((), np.int64), "samples/next_frame": ((), np.int64),
        "samples/action": ((3, h, w), np.uint8), "samples/action_id": ((), np.int64),
        "samples/action_pose": ((3,), np.float32),
    }
    out.update({f"samples/{k}": ((), np.int32) for k in ("trial", "step", "sub")})
    out.update({f"samples/{k}": ((), np.float32) for k in ("slope_deg", "orientation_deg")})
    return out


def augmented_layout(h: int, w: int) -> dict[str, tuple[tuple, Any]]:
    """Datasets of an augmented file: references to the source's samples plus the stamps."""
    return {"samples/source_sample": ((), np.int64), "samples/stamp": ((h, w), np.int16),
            "samples/obstacles": ((MAX_OBSTACLES, 2), np.float32), "samples/n_obstacles": ((), np.int8)}


_HEIGHT_COLUMNS = {"height_mm": "height", "stamp_mm": "stamp"}  # given in mm, stored as int16 steps


def compression_filter(compression: str | None) -> dict[str, Any]:
    """h5py create_dataset keywords of a compression name (None | none | gzipN). Deflate gives the
    same bytes for the same data; LZF does not (its hash table starts uninitialised), so it is not
    offered."""
    if compression in (None, "none"):
        return {}
    if compression.startswith("gzip") and compression[4:].isdigit():
        return {"compression": "gzip", "compression_opts": int(compression[4:])}
    raise ValueError(f"compression {compression!r}: expected none or gzip0-gzip9")


class H5Writer:
    """Appends rows to the datasets of ``layout``; ``close(commit=True)`` renames the temp file onto
    the target. Image datasets are chunked per row, compressed as configured and checksummed;
    heights are int16 steps."""

    def __init__(self, target: str | os.PathLike, res: tuple[int, int], compression: str | None, layout=converted_layout,
                 compression_of: dict[str, str | None] | None = None):
        """``compression`` (None | none | gzipN) for every image dataset, or per dataset name in
        ``compression_of``."""
        self.target = Path(target)
        self.target.parent.mkdir(parents=True, exist_ok=True)
        clean_stale_temp(self.target)
        self.tmp = temp_path(self.target)
        comp_of = compression_of or {}
        self.ds: dict[str, h5py.Dataset] = {}
        self.f = None
        register_temp(self.tmp)
        try:
            # libver 'earliest' + no times: the same input gives the same bytes
            self.f = h5py.File(self.tmp, "w", libver="earliest", track_order=False)
            for name, (shape, dtype) in layout(*res).items():
                self._mk(name, shape, dtype, compression_filter(comp_of.get(name, compression)))
        except BaseException:  # an interrupt while the file is being set up
            self.close(commit=False)
            raise
        self.n_frames = 0
        self.n_samples = 0

    def _mk(self, name: str, shape: tuple, dtype, comp: dict) -> None:
        image = len(shape) >= 2 and shape[-1] > 8
        chunks = (1, *shape) if image else (4096, *shape)
        self.ds[name] = self.f.create_dataset(
            name, shape=(0, *shape), maxshape=(None, *shape), dtype=dtype, chunks=chunks, track_times=False,
            # fletcher32 on every dataset: a damaged chunk fails to read, compressed or not
            fletcher32=True, **({**comp, "shuffle": bool(comp) and np.dtype(dtype).itemsize > 1} if image else {}))

    def _append(self, group: str, cols: dict[str, np.ndarray]) -> None:
        for k, v in cols.items():
            if k in _HEIGHT_COLUMNS:
                k, v = _HEIGHT_COLUMNS[k], encode_heights(v)
            d = self.ds[f"{group}/{k}"]
            arr = np.asarray(v, dtype=d.dtype)
            n = d.shape[0]
            d.resize(n + arr.shape[0], axis=0)
            d[n:] = arr

    def add_frames(self, cols: dict[str, np.ndarray]) -> int:
        """Append a block of frames (heights as ``height_mm``, in mm); returns the first new frame row."""
        first = self.n_frames
        self._append("frames", cols)
        self.n_frames += len(cols["trial"])
        return first

    def add_samples(self, cols: dict[str, np.ndarray]) -> int:
        first = self.n_samples
        self._append("samples", cols)
        self.n_samples += len(next(iter(cols.values())))
        return first

    def finish(self, trials: list[dict], splits: dict[str, np.ndarray], attrs: dict[str, Any]) -> None:
        for key in ("trial_id", "protocol", "split", "sha256"):
            vals = [str(t[key]).encode() for t in trials]
            width = max([len(v) for v in vals] + [1])
            write_checked(self.f, f"trials/{key}", np.array(vals, dtype=f"S{width}"))
        for name in ("train", "val", "test"):
            write_checked(self.f, f"splits/{name}", np.asarray(splits.get(name, []), np.int64))
        for k, v in attrs.items():
            self.f.attrs[k] = json.dumps(v, sort_keys=True) if isinstance(v, (dict, list)) and not _numeric(v) else v

    def close(self, commit: bool) -> None:
        if self.f is not None:
            self.f.close()
        if commit:
            with open(self.tmp, "rb+") as fh:
                os.fsync(fh.fileno())
            os.replace(self.tmp, self.target)
            fsync_dir(self.target.parent)
        else:
            self.tmp.unlink(missing_ok=True)
        unregister_temp(self.tmp)


def write_checked(f: h5py.File, name: str, data: np.ndarray) -> h5py.Dataset:
    """A whole 1-D dataset, chunked and fletcher32-checksummed (an empty one too)."""
    rest = data.shape[1:]
    return f.create_dataset(name, data=data, maxshape=(None, *rest), chunks=(max(len(data), 1), *rest),
                            fletcher32=True, track_times=False)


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


INPUT_SPEC_ATTRS = ("resolution", "mm_per_px", "tank_mm", "action_image", "action_ids")


def input_spec_attrs(f: h5py.File) -> dict[str, Any] | None:
    """The input-spec attributes of a converted or augmented file as plain Python values (what a
    model file saves; ``worldmodels.InputSpec.from_dict`` reads them), or None if it has none."""
    if not all(k in f.attrs for k in INPUT_SPEC_ATTRS):
        return None
    d = {k: read_attr(f, k) for k in INPUT_SPEC_ATTRS}
    return {"resolution": [int(v) for v in d["resolution"]], "mm_per_px": float(d["mm_per_px"]),
            "tank_mm": [float(v) for v in d["tank_mm"]], "action_image": dict(d["action_image"]),
            "action_ids": {str(k): int(v) for k, v in dict(d["action_ids"]).items()}}


class H5ReadError(ProjectError, OSError):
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
def source_fingerprint(f: h5py.File) -> str:
    """What an augmented file checks its source against: the trials' checksums and the frame count."""
    h = hashlib.sha256(str(int(f.attrs["n_frames"])).encode())
    for s in f["trials/sha256"][()]:
        h.update(bytes(s))
    return h.hexdigest()


class SampleReader:
    """Samples of a converted file, or of an augmented one (``/samples/source_sample`` rows of the
    source file named by the ``augmented_from`` attribute, plus ``/samples/stamp``: the obstacles'
    height added to both frames, in HEIGHT_STEP_MM). Open one per process."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.f = open_h5(self.path)
        self.src = self.f
        if "augmented_from" in self.f.attrs:
            src_path = self.path.parent / str(read_attr(self.f, "augmented_from"))
            try:
                self.src = open_h5(src_path)
            except H5ReadError as e:
                raise H5ReadError(f"{self.path}: its source cannot be opened: {e}") from None
            if source_fingerprint(self.src) != read_attr(self.f, "source_fingerprint"):
                raise ValueError(f"{self.path}: its source {src_path} has changed since augmentation; rerun augment")
            self.source_sample = self.f["samples/source_sample"][()]
        else:
            self.source_sample = None

    def _row(self, n: int) -> int:
        return int(self.source_sample[n]) if self.source_sample is not None else n

    def frames(self, n: int) -> tuple[int, int]:
        """Rows of I_t and I_{t+1} in the source's /frames."""
        m = self._row(n)
        return int(self.src["samples/state_frame"][m]), int(self.src["samples/next_frame"][m])

    def heights(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """(I_t, I_{t+1}) in mm."""
        a, b = self.frames(n)
        s, t = read_heights(self.src, a), read_heights(self.src, b)
        if self.source_sample is not None:
            stamp = self.f["samples/stamp"][n].astype(np.float32) * np.float32(HEIGHT_STEP_MM)
            s, t = s + stamp, t + stamp
        return s, t

    def action(self, n: int) -> np.ndarray:
        return self.src["samples/action"][self._row(n)]

    def robot_mask(self, n: int) -> np.ndarray:
        return self.src["frames/robot_mask"][self.frames(n)[0]]

    def obstacles(self, n: int) -> np.ndarray:
        """Obstacle centres in I_t (mm; NaN padded): the inserted ones for an augmented file."""
        if self.source_sample is not None:
            return self.f["samples/obstacles"][n]
        return self.src["frames/obstacles"][self.frames(n)[0]]

    def close(self) -> None:
        if self.src is not self.f:
            self.src.close()
        self.f.close()
