"""What the agent understood and did, as bus messages for clients to draw and check (docs/api.md):
a session's `Understood` (dialogue/understood/<sid>), `Placed` (dialogue/setup/<sid>) and `Performed`
(dialogue/performance/<sid>)."""

from __future__ import annotations

from typing import Any

import numpy as np

from agent.bus.keys import Keys
from agent.bus.messages import DemoSetup, ObjectPose, Performance, ScenePoses, Step, StepResult, UnderstoodDemo
from agent.session import Performed, Placed, Understood
from sim.capture import pose_frames


def record_message(record: Understood | Performed | Placed) -> UnderstoodDemo | Performance | DemoSetup:
    """The message of a session's record."""
    if isinstance(record, Placed):
        frame = ScenePoses(t=0.0, objects=tuple(
            ObjectPose(id=b.id, colour=b.colour, size=b.size, position=(b.position[0], b.position[1], b.size / 2),
                       yaw=b.yaw) for b in record.scene.objects))
        table = record.scene.table.size
        return DemoSetup(concept=record.concept, frame=frame, table=(float(table[0]), float(table[1])),
                         placed=tuple(record.placed))
    if isinstance(record, Understood):
        kd = record.keyframes
        return UnderstoodDemo(concept=record.concept, binding=dict(kd.binding), n_frames=record.demo.n_frames,
                              frames=pose_frames(kd.t, kd.pos, kd.objects, heights=kd.heights, yaw=kd.yaw,
                                                 sizes=kd.block_size))
    execution = getattr(record.result, "execution", None)
    steps: tuple[StepResult, ...] = ()
    trajectory: tuple[Any, ...] = ()
    if execution is not None:
        steps = tuple(StepResult(index=r.index, step=Step.from_op(_step_doc(r.step)), status=r.status.value,
                                 collided_with=r.collided_with, pushed=tuple(r.pushed), message=r.message,
                                 final=None if r.final is None else tuple(float(v) for v in r.final))
                      for r in execution.steps)
        heights = execution.z if execution.z is not None else np.broadcast_to(
            np.asarray(execution.sizes, dtype=float) / 2, execution.pos.shape[:2])
        trajectory = pose_frames(execution.t, execution.pos, execution.objects, heights=heights,
                                 yaw=execution.yaw, colours=execution.colours, sizes=execution.sizes)
    return Performance(concept=record.concept, binding=dict(record.binding), ok=record.ok, message=record.message,
                       steps=steps, trajectory=trajectory)


def record_key(keys: Keys, sid: str, record: Understood | Performed | Placed) -> str:
    """Where a record is published."""
    if isinstance(record, Placed):
        return keys.dialogue_setup(sid)
    return keys.dialogue_understood(sid) if isinstance(record, Understood) else keys.dialogue_performance(sid)


def _step_doc(step: Any) -> dict[str, Any]:
    return dict(step) if isinstance(step, dict) else step.to_json()
