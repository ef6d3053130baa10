"""Score world models on held-out samples: obstacle and robot position errors in cm.

Every method sees the same samples (I_t, its poses, a robot action) and answers with a
``SystemState``. Labels are the poses the vision module read from I_{t+1} (stored by the
converter): obstacles of I_t are tracked into the label by the gated Hungarian matcher
(``geometry.match`` via ``predictors.poses.track_obstacles``, gate ``GATE_MM``), so one obstacle is
one observation, scored where the method put that obstacle (methods keep obstacle order). An
obstacle "moved" if its label is more than ``MOVED_MM`` from its I_t position.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from ..datasets.h5io import open_h5, read_heights
from ..geometry import ACTION_NAMES, ROBOT_ACTIONS
from ..predictors.poses import GATE_MM, MOVED_MM, track_obstacles
from ..worldmodels.base import SystemState, WorldModel
from ..stats import bootstrap_ci


@dataclass
class EvalSample:
    state: SystemState
    action: str
    label_robot: np.ndarray | None  # (3,) or None
    label_obstacles: list[np.ndarray | None]  # per obstacle of ``state``: its label position, or None (lost)
    trial: int


def _pose(v: np.ndarray) -> np.ndarray | None:
    return None if np.isnan(v).any() else np.asarray(v, float)


def load_samples(h5_path: str | Path, split: str | None, limit: int | None = None) -> list[EvalSample]:
    """Samples of ``split`` ("val" / "test" / None = all) of a converted robot HDF5 file."""
    out: list[EvalSample] = []
    with open_h5(h5_path) as f:
        idx = np.arange(f["samples/action_id"].shape[0]) if split is None else f[f"splits/{split}"][()]
        if limit is not None:
            idx = idx[:limit]
        mmpx = float(f.attrs["mm_per_px"])
        fr = f["frames"]
        for i in idx:
            a = ACTION_NAMES[int(f["samples/action_id"][i])]
            if a not in ROBOT_ACTIONS:
                raise ValueError(f"{h5_path}: sample {i} has action {a!r}; the evaluation scores robot actions")
            s, n = int(f["samples/state_frame"][i]), int(f["samples/next_frame"][i])
            k0, k1 = int(fr["n_obstacles"][s]), int(fr["n_obstacles"][n])
            ref = fr["obstacles"][s][:k0].astype(float)
            lab, _ = track_obstacles(list(map(tuple, ref)), list(map(tuple, fr["obstacles"][n][:k1].astype(float))), GATE_MM)
            state = SystemState(robot=_pose(fr["robot"][s]), obstacles=ref, height_mm=read_heights(f, s),
                                mm_per_px=mmpx, extras={"robot_mask": fr["robot_mask"][s].astype(bool)})
            out.append(EvalSample(state, a, _pose(fr["robot"][n]), lab, int(f["samples/trial"][i])))
    return out


@dataclass
class MethodScores:
    """Per-observation errors (mm) of one method; ``*_trial`` give the bootstrap groups."""

    obstacle_err: np.ndarray = field(default_factory=lambda: np.zeros(0))
    obstacle_moved: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    obstacle_trial: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    robot_err: np.ndarray = field(default_factory=lambda: np.zeros(0))
    robot_trial: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    robot_key: np.ndarray = field(default_factory=lambda: np.zeros(0, int))  # sample index (pairing)
    robot_missed: int = 0
    seconds: float = 0.0

    def summary(self, n_boot: int = 2000, seed: int = 0) -> dict[str, float]:
        out: dict[str, float] = {}
        sets = {"obstacle": (self.obstacle_err, self.obstacle_trial),
                "obstacle_moved": (self.obstacle_err[self.obstacle_moved], self.obstacle_trial[self.obstacle_moved]),
                "robot": (self.robot_err, self.robot_trial)}
        for k, (v, t) in sets.items():
            lo, hi = bootstrap_ci(v, t, n_boot, seed)
            out.update({f"{k}_cm": float(np.mean(v)) / 10 if len(v) else float("nan"),
                        f"{k}_std_cm": float(np.std(v)) / 10 if len(v) else float("nan"),
                        f"{k}_ci_lo_cm": lo / 10, f"{k}_ci_hi_cm": hi / 10, f"{k}_n": float(len(v))})
        out["robot_missed"] = float(self.robot_missed)
        out["seconds"] = self.seconds
        return out


def score_predictions(samples: Sequence[EvalSample], preds: Sequence[SystemState], moved_mm: float = MOVED_MM) -> MethodScores:
    oe, om, ot, re, rt, rk, missed = [], [], [], [], [], [], 0
    for j, (s, p) in enumerate(zip(samples, preds)):
        if len(p.obstacles) != len(s.state.obstacles):
            raise ValueError(f"prediction {j}: {len(p.obstacles)} obstacles for {len(s.state.obstacles)} in the state")
        for ref, lab, pr in zip(s.state.obstacles, s.label_obstacles, p.obstacles):
            if lab is None:
                continue
            oe.append(float(np.hypot(*(pr - lab))))
            om.append(bool(np.hypot(*(ref - lab)) > moved_mm))
            ot.append(s.trial)
        if s.label_robot is not None and s.state.robot is not None:
            if p.robot is None:
                missed += 1
                continue
            re.append(float(np.hypot(*(p.robot[:2] - s.label_robot[:2]))))
            rt.append(s.trial)
            rk.append(j)
    return MethodScores(np.array(oe, float), np.array(om, bool), np.array(ot, int), np.array(re, float),
                        np.array(rt, int), np.array(rk, int), missed)


def evaluate_method(model: WorldModel, samples: Sequence[EvalSample], batch_size: int = 64) -> tuple[MethodScores, list[SystemState]]:
    """Run ``model.step`` over the samples in batches and score it."""
    import time

    t0 = time.perf_counter()
    preds: list[SystemState] = []
    for i in range(0, len(samples), batch_size):
        chunk = samples[i:i + batch_size]
        preds += model.step([s.state for s in chunk], [s.action for s in chunk])
    scores = score_predictions(samples, preds)
    scores.seconds = time.perf_counter() - t0
    return scores, preds
