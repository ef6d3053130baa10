"""Figures of converted and augmented samples (state, action image, target)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..utils.atomic import atomic_path  # noqa: E402
from .h5io import SampleReader, open_h5, read_heights  # noqa: E402


def _save(fig, path: Path) -> Path:
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=90, metadata={"Software": None})
    plt.close(fig)
    return path


def samples_figure(h5_path: str | Path, out: str | Path, n: int = 4) -> Path:
    """Rows: samples; columns: I_t (mm), A_t, I_{t+1} - I_t (mm), robot pixel set p_t."""
    with open_h5(h5_path) as f:
        N = f["samples/action_id"].shape[0]
        idx = np.unique(np.linspace(0, N - 1, min(n, N)).astype(int))
        lo, hi = f.attrs["state_range_mm"]
        d = float(f.attrs["delta_range_mm"][1])
        fig, ax = plt.subplots(len(idx), 4, figsize=(10, 2.6 * len(idx)), squeeze=False)
        for r, i in enumerate(idx):
            a, b = f["samples/state_frame"][i], f["samples/next_frame"][i]
            s, nx = read_heights(f, a), read_heights(f, b)
            ax[r, 0].imshow(s, cmap="viridis", vmin=lo, vmax=hi)
            ax[r, 1].imshow(f["samples/action"][i].transpose(1, 2, 0))
            ax[r, 2].imshow(nx - s, cmap="coolwarm", vmin=-d / 4, vmax=d / 4)
            ax[r, 3].imshow(f["frames/robot_mask"][a], cmap="gray")
            ob = f["frames/obstacles"][a]
            k = int(f["frames/n_obstacles"][a])
            mmpx = float(f.attrs["mm_per_px"])
            if k:
                ty = float(f.attrs["tank_mm"][1])
                ax[r, 0].plot(ob[:k, 0] / mmpx - 0.5, (ty - ob[:k, 1]) / mmpx - 0.5, "r+", ms=8)
            ax[r, 0].set_ylabel(f"#{i} action {int(f['samples/action_id'][i])}")
        for c, t in enumerate(["I_t (mm)", "A_t", "I_t+1 - I_t (mm)", "p_t"]):
            ax[0, c].set_title(t)
        for a_ in ax.ravel():
            a_.set_xticks([]), a_.set_yticks([])
        fig.tight_layout()
    return _save(fig, Path(out))


def augmentation_figure(source: str | Path, augmented: str | Path, out: str | Path, n: int = 4) -> Path:
    """Rows: samples; columns: I_t before, I_t after augmentation, target before, target after."""
    src, aug = SampleReader(source), SampleReader(augmented)
    try:
        lo, hi = src.f.attrs["state_range_mm"]
        d = float(src.f.attrs["delta_range_mm"][1]) / 4
        N = int(aug.f.attrs["n_samples"])
        idx = np.unique(np.linspace(0, N - 1, min(n, N)).astype(int))
        fig, ax = plt.subplots(len(idx), 5, figsize=(12.5, 2.6 * len(idx)), squeeze=False)
        for r, i in enumerate(idx):
            s0, n0 = src.heights(int(aug.source_sample[i]))
            s1, n1 = aug.heights(i)
            ax[r, 0].imshow(s0, cmap="viridis", vmin=lo, vmax=hi)
            ax[r, 1].imshow(s1, cmap="viridis", vmin=lo, vmax=hi)
            ax[r, 2].imshow(aug.action(i).transpose(1, 2, 0))
            ax[r, 3].imshow(n0 - s0, cmap="coolwarm", vmin=-d, vmax=d)
            ax[r, 4].imshow(n1 - s1, cmap="coolwarm", vmin=-d, vmax=d)
            ax[r, 0].set_ylabel(f"#{i}: +{int(aug.f['samples/n_obstacles'][i])} obstacles")
        for c, t in enumerate(["I_t before", "I_t augmented", "A_t", "target before", "target augmented"]):
            ax[0, c].set_title(t)
        for a_ in ax.ravel():
            a_.set_xticks([]), a_.set_yticks([])
        fig.tight_layout()
    finally:
        src.close()
        aug.close()
    return _save(fig, Path(out))
