"""Fig. 10: obstacle prediction error against the gap between two obstacles, GRAIN against f_e.

On the pre-experiment spacing trials (gantry, one leg; converted to their own HDF5 file and never
trained on), so DiffusiveGRAIN is f_e alone. Both obstacles of a pair count; lone-obstacle trials
are left out. Each direction (fore-aft, lateral, ...) is shown alone and all pooled; the authors'
draft values are drawn beside.
"""
from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
import torch

from ..datasets.h5io import open_h5, read_heights
from ..raw import RawTrial
from ..reporting import paper_reference
from ..worldmodels.grain import GRAIN, obstacle_slots
from ..worldmodels.base import SystemState
from ..worldmodels.diffusive_grain import DiffusiveGRAIN
from ..worldmodels.scene import carry_obstacles, observe
from ..predictors.poses import GATE_MM, MOVE_SCALE_MM, track_obstacles


def spacing_samples(h5_path: str | Path, raw_root: str | Path) -> list[dict]:
    """Pair samples: image, action image, obstacles of I_t, their tracked labels, gap and direction."""
    out = []
    with open_h5(h5_path) as f:
        tids = [t.decode() for t in f["trials/trial_id"][()]]
        protos = [p.decode() for p in f["trials/protocol"][()]]
        labels = {i: RawTrial(Path(raw_root) / protos[i] / t).meta.get("labels", {}) for i, t in enumerate(tids)}
        fr = f["frames"]
        for i in range(f["samples/action_id"].shape[0]):
            lab = labels[int(f["samples/trial"][i])]
            if lab.get("direction") in (None, "lone"):
                continue
            s, n = int(f["samples/state_frame"][i]), int(f["samples/next_frame"][i])
            ref = fr["obstacles"][s][:int(fr["n_obstacles"][s])].astype(float)
            nxt, _ = track_obstacles(list(map(tuple, ref)), list(map(tuple, fr["obstacles"][n][:int(fr["n_obstacles"][n])])), GATE_MM)
            out.append({"height": read_heights(f, s), "action": f["samples/action"][i],
                        "obstacles": ref, "label": nxt, "gap_cm": float(lab["gap_cm"]), "direction": lab["direction"],
                        "mm_per_px": float(f.attrs["mm_per_px"])})
    return out


@torch.no_grad()
def predict_fe(model: DiffusiveGRAIN, samples: list[dict]) -> list[np.ndarray]:
    env = model.env
    I = torch.from_numpy(np.stack([s["height"] for s in samples]))[:, None]
    A = torch.from_numpy(np.stack([s["action"] for s in samples]).astype(np.float32) / 127.5 - 1.0)
    img = env.predict(I, A, **model._env_kw(len(samples)))[:, 0].numpy()
    return [carry_obstacles(s["obstacles"], observe(im, s["mm_per_px"]).obstacles) for s, im in zip(samples, img)]


@torch.no_grad()
def predict_grain(model: GRAIN, samples: list[dict]) -> list[np.ndarray]:
    head = model.obstacle_model
    I = head.normalizer.state_to_norm(torch.from_numpy(np.stack([s["height"] for s in samples]))[:, None]).clamp(-1, 1)
    A = torch.from_numpy(np.stack([s["action"] for s in samples]).astype(np.float32) / 127.5 - 1.0)
    states = [SystemState(robot=None, obstacles=s["obstacles"]) for s in samples]
    ob, present = obstacle_slots(states)
    disp = (head.head_forward(I, A, ob, present) * MOVE_SCALE_MM).numpy()
    return [s["obstacles"] + disp[i, :len(s["obstacles"])] for i, s in enumerate(samples)]


def errors_by_gap(samples: list[dict], preds: list[np.ndarray]) -> dict[str, dict[float, float]]:
    """Mean error (cm) per direction and pooled ("all"), keyed by gap (cm)."""
    acc: dict[str, dict[float, list[float]]] = defaultdict(lambda: defaultdict(list))
    for s, p in zip(samples, preds):
        for q, l in zip(p, s["label"]):
            if l is None:
                continue
            e = float(np.hypot(*(q - l))) / 10
            acc[s["direction"]][s["gap_cm"]].append(e)
            acc["all"][s["gap_cm"]].append(e)
    return {d: {g: float(np.mean(v)) for g, v in sorted(by.items())} for d, by in acc.items()}


def fig10_figure(results: dict[str, dict[str, dict[float, float]]], path: str | Path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ref = paper_reference()["fig10"]
    fig, ax = plt.subplots(figsize=(6, 4))
    colours = {"GRAIN": "tab:orange", "DiffusiveGRAIN": "tab:blue"}
    for method, by_dir in results.items():
        for d, by_gap in by_dir.items():
            g = sorted(by_gap)
            style = {"all": {"ls": "-", "marker": "o"}, "fore_aft": {"ls": ":"},
                     "lateral": {"ls": "-."}}.get(d, {"ls": (0, (1, 4))})  # e.g. fore_aft_up: dotted
            ax.plot(g, [by_gap[x] for x in g], **style, color=colours[method],
                    lw=2 if d == "all" else 1, label=f"{method} (ours, SIMULATED, {'pooled' if d == 'all' else d})")
        ax.plot(ref["gaps_cm"], ref[method], "--s", color=colours[method], alpha=0.5, label=f"{method} (authors' draft)")
    ax.set_xlabel("gap between the two obstacles (cm)")
    ax.set_ylabel("obstacle prediction error (cm)")
    ax.set_title("Fig. 10: error against obstacle spacing (ours SIMULATED)")
    ax.legend(fontsize=6)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
