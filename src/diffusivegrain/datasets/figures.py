"""Figures of converted and augmented samples (state, action image, target)."""
from __future__ import annotations

from pathlib import Path

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..utils.atomic import atomic_path  # noqa: E402


def _save(fig, path: Path) -> Path:
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=90, metadata={"Software": None})
    plt.close(fig)
    return path


def samples_figure(h5_path: str | Path, out: str | Path, n: int = 4) -> Path:
    """Rows: samples; columns: I_t (mm), A_t, I_{t+1} - I_t (mm), robot pixel set p_t."""
    with h5py.File(h5_path, "r") as f:
        N = f["samples/action_id"].shape[0]
        idx = np.unique(np.linspace(0, N - 1, min(n, N)).astype(int))
        lo, hi = f.attrs["state_range_mm"]
        d = float(f.attrs["delta_range_mm"][1])
        fig, ax = plt.subplots(len(idx), 4, figsize=(10, 2.6 * len(idx)), squeeze=False)
        for r, i in enumerate(idx):
            a, b = f["samples/state_frame"][i], f["samples/next_frame"][i]
            s, nx = f["frames/height_mm"][a], f["frames/height_mm"][b]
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
    with h5py.File(source, "r") as fs, h5py.File(augmented, "r") as fa:
        N = fs["samples/action_id"].shape[0]
        idx = np.unique(np.linspace(0, N - 1, min(n, N)).astype(int))
        lo, hi = fs.attrs["state_range_mm"]
        d = float(fs.attrs["delta_range_mm"][1]) / 4
        fig, ax = plt.subplots(len(idx), 5, figsize=(12.5, 2.6 * len(idx)), squeeze=False)
        for r, i in enumerate(idx):
            a, b = fs["samples/state_frame"][i], fs["samples/next_frame"][i]
            s0, n0 = fs["frames/height_mm"][a], fs["frames/height_mm"][b]
            a2, b2 = fa["samples/state_frame"][i], fa["samples/next_frame"][i]
            s1, n1 = fa["frames/height_mm"][a2], fa["frames/height_mm"][b2]
            ax[r, 0].imshow(s0, cmap="viridis", vmin=lo, vmax=hi)
            ax[r, 1].imshow(s1, cmap="viridis", vmin=lo, vmax=hi)
            ax[r, 2].imshow(fa["samples/action"][i].transpose(1, 2, 0))
            ax[r, 3].imshow(n0 - s0, cmap="coolwarm", vmin=-d, vmax=d)
            ax[r, 4].imshow(n1 - s1, cmap="coolwarm", vmin=-d, vmax=d)
            ax[r, 0].set_ylabel(f"#{i}: +{int(fa['frames/n_obstacles'][a2])} obstacles")
        for c, t in enumerate(["I_t before", "I_t augmented", "A_t", "target before", "target augmented"]):
            ax[0, c].set_title(t)
        for a_ in ax.ravel():
            a_.set_xticks([]), a_.set_yticks([])
        fig.tight_layout()
    return _save(fig, Path(out))
