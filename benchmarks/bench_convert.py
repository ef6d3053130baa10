"""Conversion speed side by side with plain PNG decoding of the same frames, and the HDF5 storage.

    .venv/bin/python benchmarks/bench_convert.py --raw raw --res 400 --pairs consecutive [--workers 2] [--trials 6] [--repeats 3]

Decode alone = read + cv2.imdecode of every frame the conversion reads, in the same number of
processes. The frames are read once first (page cache warm), then decode and conversion are timed
alternately ``--repeats`` times; the figures are medians, the ratio the median of the per-repeat ratios. Storage: the converted file (int16 heights at
0.1 mm) beside the same heights written as float32, both with the heights' compression, with the
time to load one frame's heights from each.
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import resource
import tempfile
import time
from pathlib import Path

import cv2
import h5py
import numpy as np

from diffusivegrain.datasets import ConvertConfig, convert_dataset
from diffusivegrain.datasets.convert import _frame_pairs, trial_paths
from diffusivegrain.datasets.h5io import compression_filter, read_heights
from diffusivegrain.raw import RawTrial


def _decode_trial(job: tuple[Path, str]) -> int:
    path, pairs = job
    t = RawTrial(path)
    used = sorted({f for _, _, a, b in _frame_pairs(t, pairs) for f in (a, b)})
    for i in used:
        cv2.imdecode(np.frombuffer(t.frame_path(i).read_bytes(), np.uint8), cv2.IMREAD_UNCHANGED)
    return len(used)


def _cpu_s() -> float:
    """CPU seconds of this process and its reaped children (the conversion's pool workers)."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _load_ms(path: Path, dataset: str, reader) -> float:
    with h5py.File(path, "r") as f:
        n = f[dataset].shape[0]
        t0 = time.perf_counter()
        for i in range(n):
            reader(f, i)
        return 1e3 * (time.perf_counter() - t0) / n


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--raw", default="raw/paper", help="captured raw trials (a size's capture folder)")
    ap.add_argument("--dataset", default="robot")
    ap.add_argument("--res", type=int, default=400)
    ap.add_argument("--pairs", default="consecutive", choices=("action", "consecutive"))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--compression", default="gzip1", help="masks and action images: none | gzipN")
    ap.add_argument("--height-compression", default="none", help="heights: none | gzipN")
    ap.add_argument("--trials", type=int, default=6, help="first N trials of the dataset (0: all)")
    ap.add_argument("--repeats", type=int, default=3, help="decode / convert timings, alternated; medians reported")
    a = ap.parse_args()
    cv2.setNumThreads(1)
    paths = [p for _, p in trial_paths(Path(a.raw), a.dataset)]
    if a.trials:
        paths = paths[:a.trials]
    comp = None if a.compression == "none" else a.compression
    hcomp = None if a.height_compression == "none" else a.height_compression
    with tempfile.TemporaryDirectory() as d:
        raw = Path(d) / "raw"
        (raw / a.dataset).mkdir(parents=True)
        for p in paths:
            os.symlink(p.resolve(), raw / a.dataset / p.name)
        (raw / "manifest.json").write_text(json.dumps({"protocols": {a.dataset: [p.name for p in paths]}}))
        for p in paths:  # page cache warm for both timings
            for f in p.rglob("*"):
                if f.is_file():
                    f.read_bytes()
        cfg = ConvertConfig(resolution=a.res, workers=a.workers, compression=comp, height_compression=hcomp,
                            pairs=a.pairs)
        out = Path(d) / "converted.h5"
        t_decs, t_convs, cpu_convs = [], [], []
        for _ in range(a.repeats):
            with mp.get_context("fork").Pool(a.workers) as pool:
                pool.map(abs, range(a.workers))  # workers started
                t0 = time.perf_counter()
                n = sum(pool.map(_decode_trial, [(p, a.pairs) for p in paths], chunksize=1))
                t_decs.append(time.perf_counter() - t0)
            out.unlink(missing_ok=True)
            c0 = _cpu_s()
            r = convert_dataset(raw, out, a.dataset, cfg)
            t_convs.append(r.seconds)
            cpu_convs.append(_cpu_s() - c0)
        t_dec, t_conv = float(np.median(t_decs)), float(np.median(t_convs))
        ratio = float(np.median(np.asarray(t_convs) / np.asarray(t_decs)))
        # the same heights as float32, for the storage comparison
        f32 = Path(d) / "float32.h5"
        with h5py.File(out, "r") as f, h5py.File(f32, "w") as g:
            h = f["frames/height"]
            kw = compression_filter(hcomp)
            kw.update(shuffle=bool(kw))
            ds = g.create_dataset("height_mm", shape=h.shape, dtype=np.float32, chunks=(1, *h.shape[1:]), **kw)
            for i in range(h.shape[0]):
                ds[i] = read_heights(f, i)
        ms_i16 = _load_ms(out, "frames/height", read_heights)
        ms_f32 = _load_ms(f32, "height_mm", lambda f, i: f["height_mm"][i])
        size_i16 = out.stat().st_size
        with h5py.File(out, "r") as f:
            heights_i16 = f["frames/height"].id.get_storage_size()
        size_f32 = f32.stat().st_size
    fps = r.n_frames / t_conv
    print(f"{a.dataset}, {len(paths)} trials, {a.res} px, pairs {a.pairs}, {a.workers} processes, "
          f"compression {a.compression}, heights {a.height_compression}, median of {a.repeats}")
    print(f"PNG decode alone: {n} frames in {t_dec:.2f} s = {n / t_dec:.1f} frames/s")
    print(f"convert:          {r.n_frames} frames in {t_conv:.2f} s = {fps:.1f} frames/s; "
          f"convert/decode time {ratio:.2f}x (goal <= 2x; per repeat "
          + ", ".join(f"{c / d:.2f}" for c, d in zip(t_convs, t_decs)) + ")")
    print("  per frame, summed over processes: " + ", ".join(f"{k} {1e3 * v / r.n_frames:.1f} ms" for k, v in r.timing.items())
          + f"; HDF5 writes in the parent {1e3 * r.write_seconds / r.n_frames:.1f} ms")
    cpu = float(np.median(cpu_convs))
    print(f"  CPU {cpu:.2f} s in all (parent + workers) = {1e3 * cpu / r.n_frames:.1f} ms/frame; "
          f"busy {cpu / (t_conv * a.workers):.0%} of {a.workers} processes' wall time")
    print(f"storage: file {size_i16 / 1e6:.1f} MB = {size_i16 / r.n_frames / 1e3:.1f} kB/frame "
          f"(heights int16 {heights_i16 / 1e6:.1f} MB vs float32 {size_f32 / 1e6:.1f} MB, {size_f32 / max(heights_i16, 1):.2f}x); "
          f"load one frame's heights: int16 {ms_i16:.2f} ms, float32 {ms_f32:.2f} ms")


if __name__ == "__main__":
    main()
