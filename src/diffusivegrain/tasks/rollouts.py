"""Run policy trials in closed loop on a rig and record each as a raw trial (resumable).

``make_planner(task, spec, rig, model)`` builds a trial's planner: ``rig`` is the rig the trial runs
on (the upper bound predicts from its world), ``model`` the world model to plan with when the
trials run in lockstep (None: the factory's own). With ``lockstep`` > 1 on a simulated rig, groups
of that many trials run together, each on its own copy of the rig, and their planners share one
batched world-model call per tree level (:mod:`.lockstep`).
"""
from __future__ import annotations

import threading
from pathlib import Path
from typing import Callable

from ..capture.runner import capture_trial
from ..raw import RawTrial
from ..raw.format import RawFormatError
from ..rig.base import Rig
from ..vision import TankGrid
from ..worldmodels import WorldModel
from .closed_loop import Limits, Observer, PlannerSource, StepInfo
from .lockstep import LockstepModel
from .trials import PolicyTrial


def _recorded(raw_root: Path, pt: PolicyTrial, tid: str) -> Path | None:
    final = raw_root / pt.spec.protocol / tid
    if not final.exists():
        return None
    try:
        RawTrial(final)
    except RawFormatError as e:
        raise RawFormatError(f"{final}: exists but is not a valid trial ({e}); move it aside") from None
    return final


def run_rollouts(rig: Rig, trials: list[PolicyTrial], make_planner: Callable, limits_for: Callable[[str], Limits],
                 raw_root: str | Path, model_grid: TankGrid | None = None, progress: bool = True,
                 desc: str = "rollouts", make_reference: Callable | None = None,
                 reference_steps: tuple[int, ...] | None = None, lockstep: int = 1, lockstep_model: WorldModel | None = None, batch_size: int = 256) -> list[Path]:
    """Each trial: reset, then observe -> plan -> act until the trial ends; a trial already
    recorded (same spec, rig and model, so the same id) is kept. ``make_reference`` (same
    signature as ``make_planner``): a planner whose first action on each state is recorded beside
    the plan, at ``reference_steps`` only when given. ``lockstep_model``: the model the lockstep group batches (needed for ``lockstep`` > 1).
    Returns the trial folders, in the order of ``trials``."""
    from tqdm import tqdm

    raw_root = Path(raw_root)
    out: dict[int, Path] = {}
    todo = []
    for k, pt in enumerate(trials):
        tid = pt.spec.trial_id(rig.signature())
        done = _recorded(raw_root, pt, tid)
        if done is not None:
            out[k] = done
        else:
            todo.append((k, pt, tid))
    bar = tqdm(total=len(trials), initial=len(out), desc=desc, unit="trial", disable=not progress)
    lock = threading.Lock()

    def run_one(k: int, pt: PolicyTrial, tid: str, trial_rig: Rig, model: WorldModel | None) -> None:
        def show(info: StepInfo, index=pt.spec.index) -> None:
            with lock:
                bar.set_postfix_str(f"trial {index} step {info.step} cost {info.cost:.3f}"
                                    + (f" -> {info.action}" if info.action else ""))

        ref = make_reference(pt.task, pt.spec, trial_rig, None) if make_reference is not None else None
        source = PlannerSource(pt.task, make_planner(pt.task, pt.spec, trial_rig, model), Observer(model_grid),
                               limits_for(pt.task.kind), on_step=show, reference=ref,
                               reference_steps=reference_steps)
        path = capture_trial(trial_rig, pt.spec, raw_root, tid, source)
        with lock:
            out[k] = path
            bar.update()

    if lockstep <= 1 or lockstep_model is None or rig.rig_type != "sim" or len(todo) < 2:
        for k, pt, tid in todo:
            run_one(k, pt, tid, rig, None)
    else:
        for g in range(0, len(todo), lockstep):
            _run_group(todo[g:g + lockstep], rig, lockstep_model, batch_size, run_one)
    bar.close()
    return [out[k] for k in range(len(trials))]


def _run_group(group, rig: Rig, model: WorldModel, batch_size: int, run_one) -> None:
    """One lockstep group: a thread and a fresh simulated rig (same settings) per trial."""
    shared = LockstepModel(model, batch_size)
    errors: list[BaseException] = []

    def worker(k, pt, tid):
        member_rig = type(rig)(rig.cfg)
        member_rig.connect()
        try:
            run_one(k, pt, tid, member_rig, shared.for_member(k))
        except BaseException as e:  # reported after the group
            errors.append(e)
        finally:
            shared.leave(k)
            member_rig.disconnect()

    for k, _, _ in group:
        shared.join(k)
    threads = [threading.Thread(target=worker, args=item, name=f"trial-{item[0]}") for item in group]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    if errors:
        raise errors[0]
