"""Receding-horizon planners over a world model's action tree.

``TreeSearch`` rolls a :class:`~diffusivegrain.worldmodels.WorldModel` forward level by level, one
batched ``step`` per level: with ``beam_width=None`` it is the paper's exhaustive search (6^4 action
sequences, 6 + 36 + 216 + 1,296 = 1,554 system steps per real step); with a beam width K it keeps
the K lowest discounted costs after each level (6 + 3 * 6K steps). Both minimise
sum_{t=0..H-1} gamma^t C(s_{t+1}) and return the first action of the best sequence.

``GreedySearch`` is GRAIN's policy (Hu et al. 2024): GRAIN predicts poses, not the next image, so it
is not rolled four steps forward; it takes the one action that lowers the cost most and stops
(action ``None``) when none lowers it.

``RandomPolicy`` is the floor of the policy tables: uniformly random actions, seeded per trial.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from ..geometry import ROBOT_ACTIONS
from ..worldmodels import SystemState, WorldModel

CostFn = Callable[[Sequence[SystemState]], np.ndarray]
ACTIONS: tuple[str, ...] = tuple(ROBOT_ACTIONS)


@dataclass
class Plan:
    action: str | None  # None: stop
    sequence: list[str]
    cost: float  # discounted cost of the chosen sequence (greedy: the one-step cost)
    predicted: list[SystemState]  # predicted states along the chosen sequence
    model_steps: int  # system steps the world model predicted for this decision
    seconds: float
    first_costs: dict[str, float] = field(default_factory=dict)  # best discounted cost under each first action

    def summary(self) -> dict:
        """JSON-able record: beside the frames of a closed-loop trial."""
        return {"action": self.action, "sequence": self.sequence, "cost": round(float(self.cost), 6),
                "model_steps": self.model_steps, "seconds": round(self.seconds, 4),
                "first_costs": {a: round(float(c), 6) for a, c in self.first_costs.items()},
                "predicted": [state_record(s) for s in self.predicted]}


def state_record(s: SystemState) -> dict:
    return {"robot": None if s.robot is None else [round(float(v), 3) for v in s.robot],
            "obstacles": [[round(float(v), 3) for v in o] for o in s.obstacles]}


def batched_step(model: WorldModel, states: Sequence[SystemState], actions: Sequence[str],
                 batch_size: int) -> list[SystemState]:
    out: list[SystemState] = []
    for i in range(0, len(states), batch_size):
        out += model.step(states[i:i + batch_size], actions[i:i + batch_size])
    return out


class TreeSearch:
    """Exhaustive (``beam_width=None``) or beam search over ``horizon`` steps of ``actions``."""

    def __init__(self, model: WorldModel, cost: CostFn, horizon: int = 4, gamma: float = 0.8,
                 beam_width: int | None = None, batch_size: int = 256, actions: Sequence[str] = ACTIONS):
        if horizon < 1 or not 0 < gamma <= 1 or batch_size < 1 or (beam_width is not None and beam_width < 1):
            raise ValueError(f"planner: horizon >= 1, 0 < gamma <= 1, batch_size >= 1 and beam_width >= 1 or null; "
                             f"got {horizon}, {gamma}, {batch_size}, {beam_width}")
        self.model, self.cost, self.horizon, self.gamma = model, cost, horizon, gamma
        self.beam_width, self.batch_size, self.actions = beam_width, batch_size, tuple(actions)

    def plan(self, state: SystemState) -> Plan:
        t0 = time.perf_counter()
        k = len(self.actions)
        frontier = [state]
        paths: list[list[int]] = [[]]
        values = np.zeros(1)
        trail: list[list[SystemState]] = [[]]
        steps = 0
        for t in range(self.horizon):
            parents = np.repeat(np.arange(len(frontier)), k)
            acts = np.tile(np.arange(k), len(frontier))
            nxt = batched_step(self.model, [frontier[p] for p in parents], [self.actions[a] for a in acts],
                               self.batch_size)
            steps += len(nxt)
            values = values[parents] + self.gamma ** t * np.asarray(self.cost(nxt), float)
            paths = [paths[p] + [int(a)] for p, a in zip(parents, acts)]
            trail = [trail[p] + [s] for p, s in zip(parents, nxt)]
            keep = np.arange(len(nxt))
            if self.beam_width is not None and t < self.horizon - 1 and len(nxt) > self.beam_width:
                keep = np.argsort(values, kind="stable")[: self.beam_width]
            frontier = [nxt[i] for i in keep]
            values, paths, trail = values[keep], [paths[i] for i in keep], [trail[i] for i in keep]
        best = int(np.argmin(values))
        first = {}
        for p, v in zip(paths, values):
            a = self.actions[p[0]]
            first[a] = min(first.get(a, np.inf), float(v))
        seq = [self.actions[a] for a in paths[best]]
        return Plan(seq[0], seq, float(values[best]), trail[best], steps, time.perf_counter() - t0, first)


class GreedySearch:
    """One step ahead; stops when no action lowers the cost of the current state."""

    def __init__(self, model: WorldModel, cost: CostFn, batch_size: int = 256, actions: Sequence[str] = ACTIONS):
        self.model, self.cost, self.batch_size, self.actions = model, cost, batch_size, tuple(actions)

    def plan(self, state: SystemState) -> Plan:
        t0 = time.perf_counter()
        nxt = batched_step(self.model, [state] * len(self.actions), list(self.actions), self.batch_size)
        costs = np.asarray(self.cost(nxt), float)
        now = float(np.asarray(self.cost([state]), float)[0])
        i = int(np.argmin(costs))
        first = {a: float(c) for a, c in zip(self.actions, costs)}
        action = self.actions[i] if costs[i] < now else None
        return Plan(action, [] if action is None else [action], float(costs[i]), [nxt[i]], len(nxt),
                    time.perf_counter() - t0, first)


class RandomPolicy:
    """The floor: each action uniform over ``actions``, from its own seeded stream; never stops early."""

    def __init__(self, seed: Sequence[int] | int, actions: Sequence[str] = ACTIONS):
        self.rng = np.random.default_rng(seed)
        self.actions = tuple(actions)

    def plan(self, state: SystemState) -> Plan:
        t0 = time.perf_counter()
        a = self.actions[int(self.rng.integers(len(self.actions)))]
        return Plan(a, [a], 0.0, [], 0, time.perf_counter() - t0)  # no model, no predicted cost


def planner_from_params(model: WorldModel, cost: CostFn, p: dict, mode: str | None = None):
    """``planning`` params -> a planner; ``mode``: exhaustive | beam | greedy (default ``p['mode']``)."""
    mode = mode or p.get("mode", "beam")
    h, g, bs = int(p.get("horizon", 4)), float(p.get("gamma", 0.8)), int(p.get("batch_size", 256))
    if mode == "exhaustive":
        return TreeSearch(model, cost, h, g, None, bs)
    if mode == "beam":
        return TreeSearch(model, cost, h, g, int(p.get("beam_width", 4)), bs)
    if mode == "greedy":
        return GreedySearch(model, cost, bs)
    raise ValueError(f"params: planning.mode must be exhaustive, beam or greedy, got {mode!r}")
