"""Conversion speed (frames/s) side by side with plain PNG decoding of the same frames.

    .venv/bin/python benchmarks/bench_convert.py --raw raw --res 400 [--workers 2] [--quick]

Decode alone = read + cv2.imdecode of every frame the conversion reads, in the same number of
processes. Also measures the compression options on the converted frames (size, write, read).
"""
from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import tempfile
import time
from pathlib import Path

import cv2
import h5py
import numpy as np

from diffusivegrain.datasets import ConvertConfig, convert_dataset
from diffusivegrain.datasets.convert import _frame_pairs, trial_paths
from diffusivegrain.raw import RawTrial


def _decode_trial(path: Path) -> int:
    t = RawTrial(path)
    used = sorted({f for _, _, a, b in _frame_pairs(t, "action") for f in (a, b)})
    for i in used:
        cv2.imdecode(np.frombuffer(t.frame_path(i).read_bytes(), np.uint8), cv2.IMREAD_UNCHANGED)
    return len(used)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--raw", default="raw")
    ap.add_argument("--dataset", default="robot")
    ap.add_argument("--res", type=int, default=400)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="first 6 trials only")
    a = ap.parse_args()
    paths = [p for _, p in trial_paths(Path(a.raw), a.dataset)]
    if a.quick:
        paths = paths[:6]
    with mp.get_context("fork").Pool(a.workers) as pool:
        pool.map(abs, range(a.workers))  # warm
        t0 = time.perf_counter()
        n = sum(pool.map(_decode_trial, paths, chunksize=1))
        t_dec = time.perf_counter() - t0
    print(f"PNG decode alone: {n} frames in {t_dec:.2f} s = {n / t_dec:.1f} frames/s ({a.workers} processes)")
    with tempfile.TemporaryDirectory() as d:
        raw = Path(d) / "raw"
        raw.mkdir()
        (raw / a.dataset).mkdir()
        for p in paths:
            os.symlink(p.resolve(), raw / a.dataset / p.name)
        import json
        (raw / "manifest.json").write_text(json.dumps({"protocols": {a.dataset: [p.name for p in paths]}}))
        rows = {}
        for comp in ("lzf", None, "gzip1"):
            cfg = ConvertConfig(resolution=a.res, workers=a.workers, compression=comp)
            out = Path(d) / f"{comp}.h5"
            r = convert_dataset(raw, out, a.dataset, cfg)
            with h5py.File(out) as f:
                h = f["frames/height_mm"]
                t0 = time.perf_counter()
                for i in range(h.shape[0]):
                    h[i]
                t_read = (time.perf_counter() - t0) / h.shape[0]
            rows[comp or "none"] = (r.n_frames / r.seconds, out.stat().st_size / 1e6, t_read * 1e3, r.timing)
            print(f"convert ({comp or 'none'}): {r.n_frames} frames in {r.seconds:.2f} s = {r.n_frames / r.seconds:.1f} "
                  f"frames/s = {t_dec / r.seconds:.2f}x decode speed; file {out.stat().st_size / 1e6:.1f} MB, "
                  f"frame read {t_read * 1e3:.2f} ms; per-frame (one process) "
                  + ", ".join(f"{k} {1e3 * v / r.n_frames:.1f} ms" for k, v in r.timing.items()))
    print(f"ratio convert/decode time (lzf): {n / t_dec / rows['lzf'][0]:.2f}x  (goal <= 2x); "
          f"frames/s {rows['lzf'][0]:.1f} (goal >= 200 at 400x400)")


if __name__ == "__main__":
    main()
