"""What the RealSense post-processing filters do to the heights the pipeline measures.

    python -m diffusivegrain.rig.filter_study          # table of every filter setting below

A synthetic recording (848x480 z16, 1 mm units, the D435 at 600 mm: 1 px = 1.4 mm) holds a
plane tilted along x (550..650 mm), a 30 mm hemisphere (an obstacle), a 15 mm bump that stands
still for 10 frames and then moves 1 px per frame along x (sand flowing during an action), and
1 mm Gaussian noise. Each frame is played back through :class:`RealSenseCamera` with one filter
setting and compared with the noise-free truth:

- ``plane_bias_mm``: median filtered - true depth on the plane, away from the objects;
- ``plane_noise_mm``: standard deviation of that difference (what the filters are for);
- ``hemisphere_top_mm``: true minus filtered height of the hemisphere's top (flattening);
- ``bump_lag_px``: how far the moving bump's centroid trails the true one (temporal lag).
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from .errors import CameraTimeoutError
from .realsense import HoleFillingConfig, RealSenseCamera, RealSenseConfig, SpatialFilterConfig, TemporalFilterConfig

W, H = 848, 480
PX_MM = 600.0 / 427.0  # pixel footprint at 600 mm (fx = 427)
HEMI = (250, 240, 30.0)  # centre u, v (px), radius (mm)
BUMP = (560, 240, 15.0)
STILL_FRAMES = 10
N_FRAMES = 40

_U = np.arange(W)[None, :] + np.zeros((H, 1))
_V = np.arange(H)[:, None] + np.zeros((1, W))
PLANE = 550.0 + 100.0 * _U / (W - 1)


def _cap(u0: float, v0: float, r_mm: float) -> np.ndarray:
    return np.sqrt(np.clip(r_mm ** 2 - ((_U - u0) ** 2 + (_V - v0) ** 2) * PX_MM ** 2, 0.0, None))


def bump_u(k: int) -> float:
    return BUMP[0] + max(0, k - STILL_FRAMES)


def truth(k: int) -> np.ndarray:
    """Noise-free depth (mm) of frame ``k``."""
    return PLANE - _cap(*HEMI) - _cap(bump_u(k), BUMP[1], BUMP[2])


def recorded(k: int) -> np.ndarray:
    noise = np.random.default_rng(k).normal(0.0, 1.0, (H, W))
    return np.round(truth(k) + noise).astype(np.uint16)


def write_recording(path: Path, n_frames: int = N_FRAMES) -> Path:
    from .emulators.realsense_synth import write_synthetic_db3

    return write_synthetic_db3(path, W, H, n_frames=n_frames, depth_fn=recorded)


def _off(cls):
    return cls(enabled=False)


SETTINGS = {
    "raw (no filters)": dict(spatial=_off(SpatialFilterConfig), temporal=_off(TemporalFilterConfig)),
    "authors: spatial 2 passes a0.5 d20 + temporal a0.4 d20": dict(
        spatial=SpatialFilterConfig(True, 2, 0.5, 20.0), temporal=TemporalFilterConfig(True, 0.4, 20.0)),
    "spatial 2 passes a0.5 d20 (librealsense default)": dict(
        spatial=SpatialFilterConfig(True, 2, 0.5, 20.0), temporal=_off(TemporalFilterConfig)),
    "spatial 1 pass a0.5 d20": dict(spatial=SpatialFilterConfig(True, 1, 0.5, 20.0), temporal=_off(TemporalFilterConfig)),
    "spatial 1 pass a0.8 d20": dict(spatial=SpatialFilterConfig(True, 1, 0.8, 20.0), temporal=_off(TemporalFilterConfig)),
    "temporal a0.4 d20": dict(spatial=_off(SpatialFilterConfig), temporal=TemporalFilterConfig(True, 0.4, 20.0)),
    "temporal a0.4 d20, frames read during_action": dict(
        spatial=_off(SpatialFilterConfig), temporal=TemporalFilterConfig(True, 0.4, 20.0), during_action=True),
    "default (RealSenseConfig())": {},
}


def measure(recording: Path, settings: dict) -> dict[str, float]:
    """Play ``recording`` through the camera with ``settings`` (RealSenseConfig fields, plus
    ``during_action``: read every frame as during an action); the four figures (medians over frames)."""
    settings = dict(settings)
    during_action = settings.pop("during_action", False)
    cfg = RealSenseConfig(source="file", file=str(recording), warmup_frames=0, frames_per_observation=1,
                          frame_timeout_ms=500, hole_filling=HoleFillingConfig(enabled=False), **settings)
    away = (np.hypot(_U - HEMI[0], _V - HEMI[1]) > 40) & (np.abs(_V - BUMP[1]) > 30) & \
        (_U > 20) & (_U < W - 20) & (_V > 20) & (_V < H - 20)
    hu, hv, _ = HEMI
    bias, noise, top, lag = [], [], [], []
    with RealSenseCamera(cfg) as cam:
        while True:
            try:
                f = cam.read(during_action=during_action)
            except CameraTimeoutError:  # end of the recording
                break
            k = f.frame_number
            d = f.depth.astype(float)
            diff = (d - truth(k))[away]
            bias.append(np.median(diff))
            noise.append(np.std(diff))
            top.append((PLANE - truth(k))[hv, hu] - np.median((PLANE - d)[hv - 1:hv + 2, hu - 1:hu + 2]))
            if k >= STILL_FRAMES + 10:  # moving for 10 frames: steady state
                h = np.clip(PLANE - d, 0, None) * ((np.abs(_V - BUMP[1]) < 14) & (np.abs(_U - bump_u(k)) < 30))
                h = np.where(h > 3.0, h, 0.0)
                if h.sum() > 0:
                    lag.append(bump_u(k) - (h * _U).sum() / h.sum())
    return {"plane_bias_mm": float(np.median(bias)), "plane_noise_mm": float(np.median(noise)),
            "hemisphere_top_mm": float(np.median(top)), "bump_lag_px": float(np.median(lag)) if lag else float("nan")}


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="dg-filters-") as tmp:
        rec = write_recording(Path(tmp) / "filters.db3")
        print("SYNTHETIC recording (no camera): 1 mm noise, tilted plane, 30 mm hemisphere, bump moving 1 px/frame")
        print(f"{'setting':56s} {'plane bias':>10s} {'plane noise':>11s} {'hemisphere top':>14s} {'bump lag':>8s}")
        print(f"{'':56s} {'mm':>10s} {'mm':>11s} {'lost mm':>14s} {'px':>8s}")
        for name, s in SETTINGS.items():
            m = measure(rec, s)
            print(f"{name:56s} {m['plane_bias_mm']:10.2f} {m['plane_noise_mm']:11.2f} "
                  f"{m['hemisphere_top_mm']:14.2f} {m['bump_lag_px']:8.2f}")


if __name__ == "__main__":
    main()
