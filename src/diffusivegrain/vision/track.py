"""The robot's heading through a trial: per-frame candidates joined by physically possible turns.

Each frame offers the chassis' four axis directions with their electronics-block scores
(``SceneState.robot_headings``). The track is the sequence with the highest total score whose
heading changes by at most ``max_turn_deg`` between consecutive frames (a robot action turns the
body by a few degrees; a 90 or 180 degree flip between two frames is impossible). A frame whose
own evidence is decisive (``decisive_mm``) but disagrees with the track, or a pair of frames that
no possible turn joins, is flagged unresolved and gets no heading rather than a guess.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry import wrap_angle

OK, TRACKED, UNRESOLVED, NO_ROBOT = 0, 1, 2, 3
FLAG_NAMES = {OK: "ok", TRACKED: "tracked", UNRESOLVED: "unresolved", NO_ROBOT: "no_robot"}


@dataclass(frozen=True)
class TrackConfig:
    max_turn_deg: float = 30.0  # between consecutive frames (measured: <= 2.5 deg per action)
    decisive_mm: float = 8.0  # block score margin over the runner-up that settles a frame on its own


def track_headings(cands: list[list[tuple[float, float]] | None],
                   cfg: TrackConfig = TrackConfig()) -> tuple[list[float], list[int]]:
    """``cands[t]``: [(phi, score), ...] of frame t (None: no robot). Returns the heading of every
    frame (NaN where unresolved or no robot) and its flag (OK, TRACKED, UNRESOLVED, NO_ROBOT)."""
    n = len(cands)
    phis, flags = [math.nan] * n, [NO_ROBOT] * n
    seen = [t for t in range(n) if cands[t]]
    if not seen:
        return phis, flags
    max_turn = math.radians(cfg.max_turn_deg)
    # Viterbi over the frames that show the robot; an impossible turn costs more than any score
    impossible = 1e6
    score = np.array([s for _, s in cands[seen[0]]], float)
    back: list[np.ndarray] = []
    for prev, t in zip(seen[:-1], seen[1:]):
        a_prev = np.array([p for p, _ in cands[prev]])
        a_t = np.array([p for p, _ in cands[t]])
        turn = np.abs(np.vectorize(wrap_angle)(a_t[:, None] - a_prev[None, :]))
        total = score[None, :] - impossible * (turn > max_turn)
        back.append(total.argmax(1))
        score = total.max(1) + np.array([s for _, s in cands[t]], float)
    k = int(score.argmax())
    path = [k]
    for b in reversed(back):
        k = int(b[k])
        path.append(k)
    path.reverse()
    broken = set()
    for i in range(1, len(seen)):
        turn = wrap_angle(cands[seen[i]][path[i]][0] - cands[seen[i - 1]][path[i - 1]][0])
        if abs(turn) > max_turn:
            broken |= {seen[i - 1], seen[i]}
    for t, k in zip(seen, path):
        c = cands[t]
        own_margin = c[0][1] - (c[1][1] if len(c) > 1 else 0.0)
        if t in broken or (k != 0 and own_margin >= cfg.decisive_mm):
            flags[t] = UNRESOLVED
            continue
        phis[t] = float(c[k][0])
        flags[t] = OK if k == 0 else TRACKED
    return phis, flags
