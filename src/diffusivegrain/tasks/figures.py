"""Filmstrips of rollouts, like the paper's Figs. 5 and 12-13: the tank seen from above at a few
steps, the task's targets drawn, the robot pose read from the image (solid) and the planner's
predicted pose for the next step (dashed)."""
from __future__ import annotations

import io
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..raw import RawTrial  # noqa: E402
from ..rig.base import DepthFrame  # noqa: E402
from ..utils.atomic import write_bytes_atomic  # noqa: E402
from .closed_loop import Observer  # noqa: E402


def _arrow(ax, pose, style: str, color: str) -> None:
    if pose is None:
        return
    x, y, phi = pose
    ax.plot([x], [y], "o", color=color, ms=3)
    ax.plot([x, x + 35 * math.cos(phi)], [y, y + 35 * math.sin(phi)], style, color=color, lw=1.5)


def filmstrip(trial_paths: list[str | Path], out: str | Path, panels: int = 5, title: str = "") -> Path:
    """One row per trial, ``panels`` frames from the initial to the final one."""
    rows = [RawTrial(p) for p in trial_paths]
    fig, axes = plt.subplots(len(rows), panels, figsize=(2.3 * panels, 2.5 * len(rows)), squeeze=False)
    for r, trial in enumerate(rows):
        lab = trial.meta["labels"]
        frames = [trial.steps[0]["frame_before"] if trial.steps else 0] + [s["frame_after"] for s in trial.steps]
        picks = sorted(set(np.linspace(0, len(frames) - 1, panels).round().astype(int).tolist()))
        tank = trial.calibration.tank_size_mm
        for c in range(panels):
            ax = axes[r, c]
            ax.set_xticks([]), ax.set_yticks([])
            if c >= len(picks):
                ax.axis("off")
                continue
            k = picks[c]
            st = Observer()(DepthFrame(trial.frame(frames[k]), 0.0, frames[k]), trial.calibration)
            ax.imshow(st.height_mm, cmap="viridis", vmin=-20, vmax=60, extent=(0, tank[0], 0, tank[1]))
            if lab.get("line_y_mm") is not None:
                ax.axhline(lab["line_y_mm"], color="w", ls="--", lw=1)
            if lab.get("target_xy_mm"):
                (tx, ty), h = lab["target_xy_mm"], lab["target_half_mm"]
                ax.add_patch(plt.Rectangle((tx - h, ty - h), 2 * h, 2 * h, fill=False, ec="r", lw=1.2))
            _arrow(ax, st.robot, "-", "w")
            for o in st.obstacles:
                ax.plot([o[0]], [o[1]], "x", color="orange", ms=4)
            if k < len(trial.steps) and "plan" in trial.steps[k]:
                pl = trial.steps[k]["plan"]
                _arrow(ax, pl["predicted"][0]["robot"] if pl["predicted"] else None, "--", "m")
                ax.set_title(f"step {k}: {pl['action']}", fontsize=7)
            else:
                ax.set_title(f"step {k} (final)" if k == len(frames) - 1 else f"step {k}", fontsize=7)
            if c == 0:
                ax.set_ylabel(f"{lab['task']}\n{lab['method']} #{trial.meta['index']}", fontsize=7)
    fig.suptitle(title or "Rollouts on SIMULATED data (white: robot read from the image; magenta: predicted; "
                 "red: target square; dashed: target line)", fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    write_bytes_atomic(out, buf.getvalue())
    return Path(out)
