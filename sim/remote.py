"""The simulator seen from another peer: reset, state and execute over zenoh.

`RemoteWorld` offers what agent.perform needs of a world (`reset`, `state`, and
`execute` through `execute_remote`) by querying a sim peer (sim/peer.py) on the bus,
in this process (the embedded default) or in another one (`showme sim`). The agent
thus performs in the same simulator that trackers, renderers and clients see.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import zenoh

from agent.bus.keys import Keys
from agent.bus.messages import SimExecute, SimProgress, SimReset, SimResult, SimState, Step
from agent.bus.node import Caller, request
from sim.executor import Execution, StepResult, StepStatus
from sim.scene import Scene, scene_from_json

_LOGGER = logging.getLogger(__name__)

EXECUTE_TIMEOUT_S = 120.0
"""The longest a plan may take to execute in the simulator."""


def _step(doc: dict[str, Any]) -> Step:
    return Step.from_op(doc)


class RemoteWorld:
    """A sim peer on the bus, used like sim.world.World by agent.perform."""

    def __init__(self, session: zenoh.Session, keys: Keys | None = None, *, timeout_s: float = EXECUTE_TIMEOUT_S,
                 on_progress: Callable[[SimProgress], None] | None = None):
        self.session = session
        self.keys = keys or Keys()
        self.timeout_s = timeout_s
        self.on_progress = on_progress
        """Called with each sim.progress reply as it arrives (a step starts), when given."""
        self.scene: Scene | None = None

    def reset(self, scene: Scene) -> None:
        (env,) = request(self.session, self.keys.sim_reset(), SimReset(scene=scene.to_json()), timeout_s=30.0)
        self.scene = scene_from_json(env.data.scene)

    def state(self) -> Scene:
        (env,) = request(self.session, self.keys.sim_state(), None, timeout_s=30.0)
        if not isinstance(env.data, SimState):
            raise RuntimeError(f"sim/state answered {env.type}")
        self.scene = scene_from_json(env.data.scene)
        return self.scene

    def execute(self, steps: Sequence[dict[str, Any]]) -> Execution:
        """Execute the steps in the sim peer; the Execution rebuilt from its sim.result."""
        msg = SimExecute(steps=tuple(_step(s) for s in steps), progress=self.on_progress is not None)
        result = None
        with Caller(self.session, self.keys.sim_execute(), timeout_s=self.timeout_s) as caller:
            for env in caller.stream(msg):
                if isinstance(env.data, SimProgress) and self.on_progress is not None:
                    self.on_progress(env.data)
                elif isinstance(env.data, SimResult):
                    result = env.data
        if result is None:
            raise RuntimeError("sim/execute sent no sim.result")
        return execution_of(result, steps, self.scene)


def execution_of(result: SimResult, steps: Sequence[dict[str, Any]], scene: Scene | None) -> Execution:
    """A sim.executor.Execution from a sim.result message (the trajectory's 30 Hz frames)."""
    frames = result.trajectory
    if not frames:
        raise RuntimeError("sim.result carries no trajectory")
    objects = tuple(o.id for o in frames[0].objects)
    t = np.array([f.t for f in frames], dtype=float)
    t = t - t[0]
    pos = np.array([[[o.position[0], o.position[1]] for o in f.objects] for f in frames], dtype=float)
    yaw = np.array([[o.yaw for o in f.objects] for f in frames], dtype=float)
    z = np.array([[o.position[2] for o in f.objects] for f in frames], dtype=float)
    results = tuple(StepResult(index=r.index, step=dict(steps[r.index]) if r.index < len(steps) else {},
                               status=StepStatus(r.status), collided_with=r.collided_with, pushed=tuple(r.pushed),
                               message=r.message, final=r.final) for r in result.steps)
    block = scene.block_size if scene is not None else float(frames[0].objects[0].size)
    table = tuple(scene.table.size) if scene is not None else (1.2, 0.9)
    return Execution(steps=results, t=t, pos=pos, yaw=yaw, z=z, objects=objects,
                     colours=tuple(o.colour for o in frames[0].objects), sizes=tuple(float(o.size) for o in frames[0].objects),
                     table_size=table, block_size=block)
