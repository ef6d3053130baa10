"""The upper bound: the simulator itself as the world model (a perfect model, never a method).

A prediction copies the simulated world (``copy.deepcopy`` of a ``SimWorld``, its random state
included) and runs the action through ``SimRig.execute`` on the copy with rendering switched off,
so the predicted state is exactly what the real step would give, read from ground truth. A state
the planner got from the camera carries no world: it is predicted from the live rig's world
(``live_world()``); every predicted state carries its own world in ``extras['sim_world']``, so a
tree search rolls forward from it.

It has no model file: the policy stage builds it around its own rig.
"""
from __future__ import annotations

import copy
from typing import Callable, Sequence

from ..rig.base import ActionCommand
from .base import SystemState, WorldModel
from .registry import register

WORLD_KEY = "sim_world"


def _blind_rig_class():
    from ..sim.rig import SimRig

    class BlindSimRig(SimRig):
        """A SimRig that steps its world without rendering (``execute``'s frames are None)."""

        def observe(self):
            return None

    return BlindSimRig


@register("simulator")
class SimulatorWorldModel(WorldModel):
    uses_images = False

    def __init__(self, live_world: Callable[[], object] | None = None, input_spec=None):
        super().__init__(input_spec)
        self.live_world = live_world
        self._rig = None

    def save(self, path):
        raise ValueError(f"simulator: the upper bound has no model file ({path}); build it around a simulated rig")

    def _blind(self, world):
        if self._rig is None or self._rig.cfg is not world.cfg:
            rig = _blind_rig_class()(world.cfg)
            rig.connect()
            rig.kind = "robot"
            self._rig = rig
        self._rig.world = world
        return self._rig

    def _world_of(self, state: SystemState, i: int):
        w = state.extras.get(WORLD_KEY)
        if w is None:
            if self.live_world is None or self.live_world() is None:
                raise ValueError(f"simulator: states[{i}] carries no simulated world and no live rig is bound "
                                 f"(SimulatorWorldModel(live_world=lambda: rig.world))")
            w = self.live_world()
        return w

    def step(self, states: Sequence[SystemState], actions: Sequence[str]) -> list[SystemState]:
        self._check_batch(states, actions)
        out = []
        for i, (s, a) in enumerate(zip(states, actions)):
            world = copy.deepcopy(self._world_of(s, i))
            self._blind(world).execute(ActionCommand(a))
            out.append(state_of(world))
        if self._rig is not None:
            self._rig.world = None  # the blind rig holds no world between calls
        return out


def state_of(world) -> SystemState:
    """Ground-truth poses of a simulated world (robot None once flipped), the world in ``extras``."""
    robot = None if world.flipped or world.robot is None else world.robot.as_list()
    return SystemState(robot=robot, obstacles=[[ob.x, ob.y] for ob in world.obstacles],
                       extras={WORLD_KEY: world})
