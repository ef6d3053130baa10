"""Stage convert: raw trials -> one HDF5 file per dataset (manipulator, robot, experiment).

Per frame: decode and verify the PNG, rectify the tank ROI to a top-down height map (mm), read
poses with :mod:`diffusivegrain.vision` on a fixed vision grid (``vision_px``, independent of the
output resolution), and resample to the output resolution. Per sample (an action, or each
consecutive frame pair of an action): the RGB action image and metadata. Splits are by trial.
Simulator ground truth is only compared against, never stored as a label.
"""
from __future__ import annotations

import hashlib
import json
import math
import multiprocessing as mp
import time
import zlib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Iterable

import cv2
import numpy as np

from ..config import validate_section
from ..raw import RawFormatError, RawTrial, load_manifest
from ..raw.format import CALIBRATION_FILE, FRAMES_FILE, STEPS_FILE, TRIAL_FILE
from ..vision import TankGrid, VisionConfig, detect, height_map
from ..vision.evaluate import PoseErrors
from ..vision.track import FLAG_NAMES, UNRESOLVED, TrackConfig, track_headings
from ..geometry import ACTION_IDS
from ..utils.process import pool_worker_start
from .action_image import ActionImageSpec, action_image
from .h5io import HEIGHT_STEP_MM, MAX_OBSTACLES, SCHEMA_VERSION, H5Writer, encode_heights, temp_path
from ..utils.errors import ProjectError

@dataclass(frozen=True)
class DatasetSpec:
    kind: str  # the trials' kind: manipulator | robot
    has_obstacles: bool  # its trials place obstacles (pose goals on misses / false detections per true one)
    protocol: str | None = None  # the capture protocol it is converted from (default: its own name)


# one line per dataset (the pre-experiment spacing trials: Fig. 10, held out from training)
DATASETS = {"manipulator": DatasetSpec("manipulator", True), "robot": DatasetSpec("robot", False),
            "experiment": DatasetSpec("robot", True), "spacing": DatasetSpec("manipulator", True, "pre_spacing")}


class ConvertError(ProjectError, RuntimeError):
    """A trial cannot be converted; the message names the trial and the file."""

    hint = "fix or recapture the trial, or rerun convert with --skip-bad to leave it out"


@dataclass(frozen=True)
class ConvertConfig:
    resolution: int = 96
    vision_px: int = 200  # (vision.VISION_PX) grid the poses are read on (3 mm/px), whatever the output resolution
    pairs: str = "action"  # action: (before, after) per step | consecutive: every frame pair within an action
    state_range_mm: tuple[float, float] = (-40.0, 120.0)  # pits ~ -30, groomed 0, robot top ~110
    delta_range_mm: tuple[float, float] = (-120.0, 120.0)  # a body leaving / arriving at a pixel
    splits: dict = field(default_factory=lambda: {"manipulator": [0.8, 0.1, 0.1], "robot": [0.8, 0.1, 0.1],
                                                  "experiment": [0.0, 0.0, 1.0]})
    split_seed: int = 0
    compression: str | None = "gzip1"  # masks and action images: none | gzipN (benchmarks/bench_convert.py)
    height_compression: str | None = None  # heights: noisy int16, compression costs more than it saves
    workers: int = 2
    skip_bad: bool = False
    track: TrackConfig = TrackConfig()

    @classmethod
    def from_params(cls, p: dict) -> "ConvertConfig":
        validate_section("convert", p)
        kw = {k: v for k, v in p.items() if k in cls.__dataclass_fields__}
        if "track" in kw:
            kw["track"] = TrackConfig(**kw["track"])
        for k in ("state_range_mm", "delta_range_mm"):
            if k in kw:
                kw[k] = tuple(float(x) for x in kw[k])
        for k in ("compression", "height_compression"):
            if kw.get(k) in ("none", "None"):
                kw[k] = None
        return cls(**kw)


# --- one trial (runs in a worker) ------------------------------------------------------------

WALL_CLOCK_KEYS = ("created_utc", "completed_utc")  # trial.json keys that differ between identical captures


def _trial_checksum(path: Path) -> str:
    """Checksum of a trial's records, without the wall-clock times: identical data, identical files."""
    h = hashlib.sha256()
    meta = json.loads((path / TRIAL_FILE).read_bytes())
    h.update(json.dumps({k: v for k, v in meta.items() if k not in WALL_CLOCK_KEYS}, sort_keys=True).encode())
    for name in (CALIBRATION_FILE, FRAMES_FILE, STEPS_FILE):
        h.update((path / name).read_bytes())
    return h.hexdigest()


def _frame_pairs(trial: RawTrial, pairs: str) -> list[tuple[int, int, int, int]]:
    """(step index in steps.jsonl, sub-pair, frame t, frame t+1)."""
    out = []
    for k, s in enumerate(trial.steps):
        chain = [s["frame_before"], *(s.get("frames_during") or []), s["frame_after"]] if pairs == "consecutive" \
            else [s["frame_before"], s["frame_after"]]
        for j, (a, b) in enumerate(zip(chain[:-1], chain[1:])):
            out.append((k, j, int(a), int(b)))
    return out


def _resample(img: np.ndarray, shape: tuple[int, int], nearest: bool = False) -> np.ndarray:
    if img.shape == shape:
        return img
    interp = cv2.INTER_NEAREST if nearest else cv2.INTER_AREA if shape[0] < img.shape[0] else cv2.INTER_LINEAR
    return cv2.resize(img, (shape[1], shape[0]), interpolation=interp)


def process_trial(path: Path, dataset: str, cfg: ConvertConfig, with_gt: bool = True) -> dict[str, Any]:
    """Everything one trial contributes. Raises ConvertError naming the trial and file."""
    tid = path.name
    try:
        trial = RawTrial(path)
        kind = DATASETS[dataset].kind
        if trial.meta.get("kind") != kind:
            raise RawFormatError(f"{path / TRIAL_FILE}: kind {trial.meta.get('kind')!r}, dataset {dataset} "
                                 f"needs {kind!r}")
        pairs = _frame_pairs(trial, cfg.pairs)
        if not pairs:
            raise RawFormatError(f"{path / STEPS_FILE}: no steps, the trial is incomplete")
        used = sorted({f for _, _, a, b in pairs for f in (a, b)})
        out_grid, vis_grid = TankGrid(cfg.resolution, trial.calibration.tank_size_mm), \
            TankGrid(cfg.vision_px, trial.calibration.tank_size_mm)
        big = out_grid if cfg.resolution >= cfg.vision_px else vis_grid
        gt = {r["frame"]: r for r in trial.ground_truth} if with_gt else {}
        errors = PoseErrors()
        n = len(used)
        H, W = out_grid.shape
        # heights as stored (int16 steps) and the mask bit-packed: a trial crosses the process pipe at
        # a third of its float32 size
        fr = {"height": np.empty((n, H, W), np.int16), "robot_mask_bits": np.empty((n, H, (W + 7) // 8), np.uint8),
              "robot": np.full((n, 3), np.nan, np.float32),
              "obstacles": np.full((n, MAX_OBSTACLES, 2), np.nan, np.float32),
              "n_obstacles": np.zeros(n, np.int8), "raw_index": np.asarray(used, np.int32),
              "sha256": np.array([trial.frames[i]["sha256"].encode() for i in used], "S64")}
        row = {}
        timing = {"decode": 0.0, "rectify": 0.0, "detect": 0.0}
        for r, i in enumerate(used):
            p = trial.frame_path(i)
            t0 = time.perf_counter()
            depth = trial.decode_frame(trial.read_frame_bytes(i), i)
            t1 = time.perf_counter()
            if not depth.any():
                raise RawFormatError(f"{p}: depth is all zero (no valid pixel)")
            hb = height_map(depth, trial.calibration, big)
            if not np.isfinite(hb).all():
                raise RawFormatError(f"{p}: depth gives NaN/inf heights")
            if np.count_nonzero(depth) < 0.05 * depth.size:
                raise RawFormatError(f"{p}: depth is almost all invalid ({np.count_nonzero(depth)} valid pixels)")
            hv = _resample(hb, vis_grid.shape)
            t2 = time.perf_counter()
            st = detect(hv, vis_grid)
            t3 = time.perf_counter()
            timing["decode"] += t1 - t0
            timing["rectify"] += t2 - t1
            timing["detect"] += t3 - t2
            try:
                fr["height"][r] = encode_heights(_resample(hb, (H, W)))
            except ValueError as e:
                raise RawFormatError(f"{p}: {e}") from None
            fr["robot_mask_bits"][r] = np.packbits(_resample(st.robot_mask.astype(np.uint8), (H, W), nearest=True), axis=-1)
            k = min(len(st.obstacles), MAX_OBSTACLES)
            fr["n_obstacles"][r] = k
            if k:
                fr["obstacles"][r, :k] = st.obstacles[:k]
            row[i] = (r, st)
        # frames are a sequence: the heading is tracked through the trial
        phis, flags = track_headings([row[i][1].robot_headings or None for i in used], cfg.track)
        fr["robot_flag"] = np.asarray(flags, np.int8)
        for r, i in enumerate(used):
            st = row[i][1]
            if st.robot is not None:
                fr["robot"][r] = (st.robot[0], st.robot[1], phis[r])
                st.robot = (st.robot[0], st.robot[1], phis[r]) if flags[r] != UNRESOLVED else None
            if i in gt:
                errors.add(st, gt[i], f"{tid}:{i}", trial.calibration.tank_size_mm, flag=flags[r])
        slope = float(trial.meta.get("slope_deg", trial.calibration.slope_deg))
        setup_orient = float((trial.meta.get("labels") or {}).get("orientation_deg",
                                                                  (trial.meta.get("setup") or {}).get("orientation_deg", 0.0)))
        m = len(pairs)
        sm = {"state_frame": np.empty(m, np.int64), "next_frame": np.empty(m, np.int64),
              "action": np.empty((m, 3, H, W), np.uint8), "action_id": np.empty(m, np.int64),
              "action_pose": np.full((m, 3), np.nan, np.float32), "step": np.empty(m, np.int32),
              "sub": np.empty(m, np.int32), "slope_deg": np.full(m, slope, np.float32),
              "orientation_deg": np.empty(m, np.float32)}
        for q, (k, j, a, b) in enumerate(pairs):
            s = trial.steps[k]
            name = s["action"]
            if name not in ACTION_IDS:
                raise RawFormatError(f"{path / STEPS_FILE}: step {s['step']} action {name!r} unknown")
            if kind == "manipulator":
                if s.get("gantry_xy_mm") is None:
                    raise RawFormatError(f"{path / STEPS_FILE}: step {s['step']} has no gantry_xy_mm")
                orient = float(s.get("orientation_deg") if s.get("orientation_deg") is not None else setup_orient)
                pose = (float(s["gantry_xy_mm"][0]), float(s["gantry_xy_mm"][1]), math.pi / 2 + math.radians(orient))
            else:
                orient = setup_orient
                pose = row[a][1].robot  # image-derived robot pose at I_t
            sm["state_frame"][q], sm["next_frame"][q] = row[a][0], row[b][0]
            sm["action"][q] = action_image(out_grid, kind, pose, name)
            sm["action_id"][q] = ACTION_IDS[name]
            if pose is not None:
                sm["action_pose"][q] = pose
            sm["step"][q], sm["sub"][q], sm["orientation_deg"][q] = int(s["step"]), j, orient
        return {"trial_id": trial.trial_id, "protocol": trial.protocol, "sha256": _trial_checksum(path),
                "frames": fr, "samples": sm, "errors": errors, "timing": timing}
    except RawFormatError as e:
        raise ConvertError(f"trial {tid}: {e}") from None
    except (OSError, ValueError, KeyError, cv2.error) as e:
        raise ConvertError(f"trial {tid} ({path}): {type(e).__name__}: {e}") from None


def _worker(job):
    path, dataset, cfg = job
    try:
        return process_trial(path, dataset, cfg)
    except ConvertError as e:
        return e


# --- splits ----------------------------------------------------------------------------------

def split_trials(trial_ids: list[str], fractions: Iterable[float], seed: int, salt: str) -> dict[str, str]:
    """Trial id -> train | val | test. Deterministic, depends only on the sorted id list."""
    f = np.asarray(list(fractions), float)
    f = f / f.sum()
    ids = sorted(trial_ids)
    n = len(ids)
    rng = np.random.default_rng([seed, zlib.crc32(salt.encode())])
    perm = rng.permutation(n)
    n_val, n_test = int(round(f[1] * n)), int(round(f[2] * n))
    if n >= 3:  # every requested split gets at least one trial, train keeps one
        n_val = max(n_val, int(f[1] > 0))
        n_test = max(n_test, int(f[2] > 0))
        if f[0] > 0:
            while n_val + n_test > n - 1:
                if n_val >= n_test and n_val > 0:
                    n_val -= 1
                else:
                    n_test -= 1
    out = {}
    for r, p in enumerate(perm):
        out[ids[p]] = "test" if r < n_test else "val" if r < n_test + n_val else "train"
    return out


# --- a whole dataset -------------------------------------------------------------------------

@dataclass
class ConvertResult:
    dataset: str
    path: Path
    n_trials: int = 0
    n_frames: int = 0
    n_samples: int = 0
    split_samples: dict = field(default_factory=dict)
    split_trials: dict = field(default_factory=dict)
    skipped: list = field(default_factory=list)
    errors: PoseErrors = field(default_factory=PoseErrors)
    seconds: float = 0.0
    timing: dict = field(default_factory=dict)
    write_seconds: float = 0.0  # the parent's HDF5 appends and close (benchmarks; not in the report)
    heading_flags: dict = field(default_factory=lambda: {k: 0 for k in FLAG_NAMES.values()})  # every frame

    def summary(self) -> dict:
        return {"dataset": self.dataset, "path": str(self.path), "n_trials": self.n_trials,
                "heading_flags_all_frames": dict(self.heading_flags),
                "n_frames": self.n_frames, "n_samples": self.n_samples, "split_samples": self.split_samples,
                "split_trials": self.split_trials, "skipped": self.skipped, "pose_errors": self.errors.summary()}

    def run_figures(self) -> dict[str, float]:
        """This run's times and rate (for MLflow; never in the committed report, which a re-run must
        not change)."""
        return {"seconds": round(self.seconds, 3), "frames_per_s": round(self.n_frames / self.seconds, 2)
                if self.seconds else 0.0, **{f"timing_s.{k}": round(v, 3) for k, v in self.timing.items()}}


def trial_paths(raw_roots: str | Path | list, dataset: str) -> list[tuple[str, Path]]:
    """The manifests' trials of one dataset's protocol (raw/ may hold trials of other sizes), from one
    raw folder or several side by side (the simulated capture and real-rig sessions)."""
    roots = [Path(r) for r in raw_roots] if isinstance(raw_roots, (list, tuple)) else [Path(raw_roots)]
    protocol = DATASETS[dataset].protocol or dataset
    out = []
    for raw_root in roots:
        try:
            manifest = load_manifest(raw_root)
        except RawFormatError as e:
            raise ConvertError(f"{e} (run the capture stage first)") from None
        ids = (manifest.get("protocols") or {}).get(protocol)
        if ids is None and len(roots) == 1:
            raise ConvertError(f"{raw_root / 'manifest.json'}: no protocol {protocol!r} in the capture plan")
        out += [(tid, raw_root / protocol / tid) for tid in sorted(ids or ())]
    if not out:
        raise ConvertError(f"no protocol {protocol!r} in the capture plan of {', '.join(map(str, roots))}")
    seen: dict[str, Path] = {}
    for tid, p in out:
        if tid in seen:
            raise ConvertError(f"trial {tid}: in both {seen[tid]} and {p}; capture the later session with "
                               "another capture.seed")
        seen[tid] = p
    return out


def convert_dataset(raw_root: str | Path | list, out_path: str | Path, dataset: str, cfg: ConvertConfig,
                    size: str = "", pool=None, progress: bool = False) -> ConvertResult:
    """Convert one dataset from one raw folder or several. Any bad trial raises ConvertError
    (nothing is written) unless ``cfg.skip_bad``, which records it in ``result.skipped`` and goes on.
    ``progress`` shows a bar over trials with the frames converted."""
    from tqdm import tqdm

    if dataset not in DATASETS:
        raise ValueError(f"dataset must be one of {tuple(DATASETS)}, got {dataset!r}")
    out_path = Path(out_path)
    t0 = time.perf_counter()
    entries = trial_paths(raw_root, dataset)
    split_of = split_trials([t for t, _ in entries], cfg.splits.get(dataset, [0.8, 0.1, 0.1]), cfg.split_seed, dataset)
    res = ConvertResult(dataset, out_path)
    jobs, pre_bad = [], []
    for tid, p in entries:
        if not p.is_dir():
            pre_bad.append(ConvertError(f"trial {tid}: {p}: listed in {p.parents[1] / 'manifest.json'} but missing "
                                        f"(incomplete trial, see {p.parents[1] / '.incomplete'})"))
        jobs.append((p, dataset, cfg))
    if pre_bad and not cfg.skip_bad:
        raise pre_bad[0]
    grid = TankGrid(cfg.resolution)
    writer = None
    ok = False
    own_pool = None
    try:
        writer = H5Writer(out_path, grid.shape, cfg.compression,
                          compression_of={"frames/height": cfg.height_compression})
        if pool is None and cfg.workers > 1 and len(jobs) > 1:
            own_pool = pool = mp.get_context("fork").Pool(cfg.workers, initializer=pool_worker_start)
        results = pool.imap(_worker, [j for j in jobs if j[0].is_dir()]) if pool is not None \
            else (_worker(j) for j in jobs if j[0].is_dir())
        trials: list[dict] = []
        sample_split: list[str] = []
        for e in pre_bad:
            res.skipped.append({"trial_id": str(e).split(":")[0].removeprefix("trial "), "reason": str(e)})
        timing = {"decode": 0.0, "rectify": 0.0, "detect": 0.0}
        bar = tqdm(results, total=len(jobs) - len(pre_bad), desc=f"convert {dataset}", unit="trial",
                   disable=not progress)
        for r in bar:
            if isinstance(r, ConvertError):
                if not cfg.skip_bad:
                    raise r
                res.skipped.append({"trial_id": str(r).split(":")[0].removeprefix("trial "), "reason": str(r)})
                continue
            t_index = len(trials)
            split = split_of[r["trial_id"]]
            trials.append({"trial_id": r["trial_id"], "protocol": r["protocol"], "split": split, "sha256": r["sha256"]})
            fr, sm = r["frames"], r["samples"]
            nf = len(fr["raw_index"])
            tw = time.perf_counter()
            fr = dict(fr)
            fr["robot_mask"] = np.unpackbits(fr.pop("robot_mask_bits"), axis=-1, count=grid.shape[1])
            first = writer.add_frames({**fr, "trial": np.full(nf, t_index, np.int32)})
            sm = dict(sm)
            sm["state_frame"] = sm["state_frame"] + first
            sm["next_frame"] = sm["next_frame"] + first
            writer.add_samples({**sm, "trial": np.full(len(sm["step"]), t_index, np.int32)})
            res.write_seconds += time.perf_counter() - tw
            bar.set_postfix(frames=writer.n_frames, refresh=False)
            sample_split += [split] * len(sm["step"])
            res.errors.merge(r["errors"])
            for flag, count in zip(*np.unique(fr["robot_flag"], return_counts=True)):
                res.heading_flags[FLAG_NAMES[int(flag)]] += int(count)
            for k in timing:
                timing[k] += r["timing"][k]
        if not trials:
            raise ConvertError(f"{dataset}: no trial could be converted ({len(res.skipped)} skipped)")
        ss = np.asarray(sample_split)
        splits = {k: np.flatnonzero(ss == k) for k in ("train", "val", "test")}
        attrs = {
            "schema_version": SCHEMA_VERSION, "dataset": dataset, "kind": DATASETS[dataset].kind, "size": size,
            "resolution": np.array(grid.shape, np.int64), "mm_per_px": float(grid.mm_per_px),
            "tank_mm": np.array(grid.tank_mm, np.float64), "vision_px": int(cfg.vision_px),
            "state_range_mm": np.array(cfg.state_range_mm, np.float64),
            "delta_range_mm": np.array(cfg.delta_range_mm, np.float64),
            "pairs": cfg.pairs, "n_frames": writer.n_frames, "n_samples": writer.n_samples, "n_trials": len(trials),
            "split_seed": int(cfg.split_seed), "split_fractions": list(map(float, cfg.splits.get(dataset, []))),
            "units": {"height": f"int16 steps of {HEIGHT_STEP_MM} mm along the tank normal, groomed sand = 0", "robot": "x mm, y mm, phi rad from +x",
                      "obstacles": "mm (tank frame: x lateral, y up-slope)", "action": "uint8 RGB, /127.5 - 1 -> [-1, 1]",
                      "grid": "row 0 = up-slope end, column 0 = tank x = 0"},
            "normalisation": "x_norm = 2 (x_mm - lo) / (hi - lo) - 1, clipped to [-1, 1]; state uses state_range_mm, "
                             "target (next - state) uses delta_range_mm",
            "action_image": ActionImageSpec().to_dict(), "vision": asdict(VisionConfig()), "track": asdict(cfg.track),
            "action_ids": ACTION_IDS, "compression": cfg.compression or "none",
            "height_compression": cfg.height_compression or "none",
            "pose_source": "diffusivegrain.vision on the vision_px grid, robot heading tracked through each trial "
                           "(frames/robot_flag); robot actions placed at the image-derived robot pose of I_t, "
                           "manipulator actions at gantry_xy_mm + orientation_deg",
        }
        writer.finish(trials, splits, attrs)
        res.n_trials, res.n_frames, res.n_samples = len(trials), writer.n_frames, writer.n_samples
        res.split_samples = {k: int(len(v)) for k, v in splits.items()}
        res.split_trials = {k: sum(t["split"] == k for t in trials) for k in ("train", "val", "test")}
        res.timing = timing
        ok = True
    finally:
        if writer is not None:
            tw = time.perf_counter()
            writer.close(commit=ok)
            res.write_seconds += time.perf_counter() - tw
        else:  # interrupted before the writer was bound
            temp_path(out_path).unlink(missing_ok=True)
        if own_pool is not None:
            own_pool.terminate()
            own_pool.join()
    res.seconds = time.perf_counter() - t0
    return res
