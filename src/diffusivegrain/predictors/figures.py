"""Sample figures in the style of the paper's Figs. 13 (f_e) and 14 (f_r). Matplotlib, Agg.

Rows are dicts of numpy arrays: ``action`` (3,H,W) in [-1,1]; ``input`` (H,W) height in mm;
change images (``noise``, ``intermediate``, ``output``, ``label``) (H,W) normalised in [-1,1].
"""
from __future__ import annotations

from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

ENV_COLUMNS = ("action", "input", "noise", "intermediate", "output", "label")
ROBOT_COLUMNS = ("action", "input", "output", "label")


def sample_figure(rows: Sequence[dict[str, np.ndarray]], columns: Sequence[str] = ENV_COLUMNS,
                  titles: dict[str, str] | None = None, size: float = 1.8):
    titles = titles or {}
    fig, axes = plt.subplots(len(rows), len(columns), figsize=(size * len(columns), size * len(rows)), squeeze=False)
    for r, row in enumerate(rows):
        for c, col in enumerate(columns):
            ax = axes[r][c]
            ax.set_xticks([]), ax.set_yticks([])
            if r == 0:
                ax.set_title(titles.get(col, col), fontsize=8)
            img = row.get(col)
            if img is None:
                ax.set_facecolor("0.9")
                continue
            img = np.asarray(img, dtype=np.float32)
            if col == "action":
                ax.imshow(np.clip((np.moveaxis(img, 0, -1) + 1) / 2, 0, 1))
            elif col == "input":
                ax.imshow(img, cmap="gray")
            else:
                ax.imshow(img, cmap="coolwarm", vmin=-1, vmax=1)
    fig.tight_layout()
    return fig
