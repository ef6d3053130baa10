"""Trials stepped in lockstep: the world-model calls of several live trials made as one batched call.

Each trial of a group runs in its own thread on its own simulated rig (``capture_trial`` unchanged);
their planners share one :class:`LockstepModel`. A planner's ``step`` call waits until every live
trial of the group has made its call, then one of them makes a single call for all (ordered by
trial, so the batch is the same in every run) and hands each its share. A tree search thus makes
one world-model call per tree level for all live trials. A trial that ends leaves the group.

A learned model draws each sample's noise from its own seed, whatever else is in its batch, but
a CPU convolution's rounding depends on the batch's size (about 5e-5 mm in f_e's output between
batches of 6 and 24; none between batches of one size, whatever their other samples), so a
near-tie in a planner's costs can go the other way than it goes for the trial alone. A run is
still deterministic: the group's calls are the same in every run.
"""
from __future__ import annotations

import threading
from typing import Sequence

from ..planning.search import batched_step
from ..worldmodels import SystemState, WorldModel


class LockstepModel(WorldModel):
    """``model`` behind a barrier of ``members`` (trial keys) that join before and leave after a trial."""

    name = "lockstep"

    def __init__(self, model: WorldModel, batch_size: int = 256):
        super().__init__(model.input_spec)
        self.model, self.batch_size = model, batch_size
        self.uses_images = model.uses_images
        self._cv = threading.Condition()
        self._live: set = set()
        self._pending: dict = {}  # member -> (states, actions)
        self._results: dict = {}  # member -> list[SystemState] | BaseException
        self.calls = 0  # batched calls made (one per tree level for the group)

    def join(self, member) -> None:
        with self._cv:
            self._live.add(member)

    def leave(self, member) -> None:
        with self._cv:
            self._live.discard(member)
            self._flush_if_complete()

    def for_member(self, member) -> "MemberModel":
        return MemberModel(self, member)

    def step_for(self, member, states: Sequence[SystemState], actions: Sequence[str]) -> list[SystemState]:
        with self._cv:
            if member not in self._live:
                raise RuntimeError(f"lockstep: trial {member!r} called the model without joining the group")
            self._pending[member] = (list(states), list(actions))
            self._flush_if_complete()
            while member not in self._results:
                self._cv.wait()
            out = self._results.pop(member)
        if isinstance(out, BaseException):
            raise out
        return out

    def step(self, states, actions):
        raise RuntimeError("lockstep: call through for_member(trial)")

    def _flush_if_complete(self) -> None:
        """With the lock held: when every live member has a call pending, make them as one."""
        if not self._pending or set(self._pending) < self._live:
            return
        order = sorted(self._pending)
        states = [s for m in order for s in self._pending[m][0]]
        actions = [a for m in order for a in self._pending[m][1]]
        try:
            out = batched_step(self.model, states, actions, self.batch_size)
            self.calls += 1
            i = 0
            for m in order:
                n = len(self._pending[m][0])
                self._results[m] = out[i:i + n]
                i += n
        except BaseException as e:  # every waiting trial gets the error
            for m in order:
                self._results[m] = e
        self._pending.clear()
        self._cv.notify_all()


class MemberModel(WorldModel):
    """One trial's view of a :class:`LockstepModel` (what its planner calls)."""

    name = "lockstep_member"

    def __init__(self, group: LockstepModel, member):
        super().__init__(group.input_spec)
        self.group, self.member = group, member
        self.uses_images = group.uses_images

    def step(self, states, actions):
        return self.group.step_for(self.member, states, actions)
