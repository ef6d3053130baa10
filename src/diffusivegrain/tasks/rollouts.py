"""Run policy trials in closed loop on a rig and record each as a raw trial (resumable)."""
from __future__ import annotations

from pathlib import Path
from typing import Callable

from ..capture.runner import capture_trial
from ..raw import RawTrial
from ..raw.format import RawFormatError
from ..rig.base import Rig
from ..vision import TankGrid
from .closed_loop import Limits, Observer, PlannerSource, StepInfo
from .definitions import Task
from .trials import PolicyTrial


def run_rollouts(rig: Rig, trials: list[PolicyTrial], make_planner: Callable[[Task], object],
                 limits_for: Callable[[str], Limits], raw_root: str | Path, model_grid: TankGrid | None = None,
                 progress: bool = True, desc: str = "rollouts") -> list[Path]:
    """Each trial: reset, then observe -> plan -> act until the trial ends; a trial already
    recorded (same spec, rig and model, so the same id) is kept. Returns the trial folders."""
    from tqdm import tqdm

    raw_root = Path(raw_root)
    out = []
    bar = tqdm(total=len(trials), desc=desc, unit="trial", disable=not progress)
    for pt in trials:
        tid = pt.spec.trial_id(rig.signature())
        final = raw_root / pt.spec.protocol / tid
        if final.exists():
            try:
                RawTrial(final)
            except RawFormatError as e:
                raise RawFormatError(f"{final}: exists but is not a valid trial ({e}); move it aside") from None
            out.append(final)
            bar.update()
            continue

        def show(info: StepInfo, index=pt.spec.index) -> None:
            bar.set_postfix_str(f"trial {index} step {info.step} cost {info.cost:.3f}"
                                + (f" -> {info.action}" if info.action else ""))

        source = PlannerSource(pt.task, make_planner(pt.task), Observer(model_grid), limits_for(pt.task.kind),
                               on_step=show)
        out.append(capture_trial(rig, pt.spec, raw_root, tid, source))
        bar.update()
    bar.close()
    return out
