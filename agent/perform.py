"""Performing a learned concept in the simulated world: plan, execute, check again."""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from agent.core.concepts import Concept, DemoError
from agent.core.learner import Recognition, recognize
from agent.core.planner import Plan, Planner, PlanError, World2D
from agent.core.sequence import SequencePlanner, is_dynamic
from sim.executor import Execution, execute
from sim.scene import Scene
from sim.world import World


@dataclass(frozen=True, slots=True)
class PerformResult:
    """What happened when the agent performed a concept."""

    ok: bool
    """The plan was complete, every step executed, and the executed trajectory is an
    instance of the concept (every confirmed pattern holds on it)."""
    message: str
    """What went right or wrong, in a sentence for the user."""
    plan: Plan | None
    execution: Execution | None
    recognition: Recognition | None
    planning_s: float
    """Seconds spent planning."""

    def to_json(self) -> dict[str, Any]:
        return {"ok": self.ok, "message": self.message, "planning_s": round(self.planning_s, 4),
                "steps": list(self.plan.steps) if self.plan else [],
                "recognition": self.recognition.to_json() if self.recognition else None,
                "execution": self.execution.to_json() if self.execution else None}


def world2d(scene: Scene) -> World2D:
    return World2D(objects=scene.ids, pos=np.array([b.position for b in scene.objects], dtype=float),
                   block_size=scene.block_size, table=tuple(scene.table.size),
                   yaw=np.array([b.yaw for b in scene.objects], dtype=float))


def _execute(world: Any, steps: list[dict[str, Any]]) -> Execution:
    """Execute in a local World (sim.executor) or through a sim peer (sim.remote.RemoteWorld)."""
    if hasattr(world, "execute"):
        return world.execute(steps)
    return execute(world, steps)


def _moved(scene: Scene, obj: str, x: float, y: float) -> Scene:
    return scene.with_objects(b.moved(x, y) if b.id == obj else b for b in scene.objects)


def _cleared(planner: Planner, scene: Scene, binding: Mapping[str, str]) -> tuple[Scene, list[dict[str, Any]]]:
    """The scene with the unbound blocks slid out of the action's way, and those slides
    (the scene itself and no steps when nothing is in the way)."""
    clearing = planner.clearing(world2d(scene), binding)
    for obj, x, y in clearing:
        scene = _moved(scene, obj, x, y)
    return scene, [{"op": "move", "obj": obj, "x": x, "y": y} for obj, x, y in clearing]


def _prepare(planner: Planner, scene: Scene, binding: Mapping[str, str], rng: np.random.Generator,
             plan: Plan) -> tuple[Plan, Scene, list[dict[str, Any]]]:
    """When the action cannot be done from where the blocks stand: first put the mover
    where the demonstrations began, or slide the other blocks out of the way (or both).
    Returns the plan, the scene it starts from, and the setup moves (none if no luck)."""
    def starts_from(sc: Scene, before: list[dict[str, Any]]):
        for x, y in planner.starts(world2d(sc), binding)[:6]:
            moved = _moved(sc, binding["theme"], x, y)
            again = planner.plan(world2d(moved), binding, rng)
            if again.ok:
                return again, moved, before + [{"op": "move", "obj": binding["theme"], "x": x, "y": y}]
        return None

    found = starts_from(scene, [])
    if found:
        return found
    cleared, steps = _cleared(planner, scene, binding)
    if steps:
        again = planner.plan(world2d(cleared), binding, rng)
        if again.ok:
            return again, cleared, steps
        found = starts_from(cleared, steps)
        if found:
            return found
    return plan, scene, []


def perform(concept: Concept, scene: Scene, binding: Mapping[str, str], world: World,
            rng: np.random.Generator | None = None, planner: Planner | None = None) -> PerformResult:
    """Plan the concept in `scene`, execute the plan in `world`, and check the executed
    trajectory against the concept under the learner's noise handling.

    `binding` maps the concept's roles to blocks of the scene; for a multi-object concept
    (the dynamic binding, is_dynamic) its values are the blocks to move, each once
    ({}: every block of the scene)."""
    rng = rng or np.random.default_rng(0)
    t0 = time.perf_counter()
    setup: list[dict[str, Any]] = []
    original = scene
    try:
        if planner is None and is_dynamic(concept):
            # the paper's dynamic binding: one move per block (agent/core/sequence.py)
            # the blocks to move are the binding's (a set request's members), or every block
            members = tuple(dict.fromkeys(binding.values())) or None
            plan = SequencePlanner(concept).plan(world2d(scene), rng, objects=members)
            if not plan.ok:
                return PerformResult(False, f"I could not find a way to do it: {plan.reason}.", plan, None, None,
                                     time.perf_counter() - t0)
        else:
            planner = planner or Planner(concept)
            plan = planner.plan(world2d(scene), binding, rng)
            if not plan.ok:
                plan, scene, setup = _prepare(planner, scene, binding, rng, plan)
            elif planner.overshoot(plan, world2d(scene), binding) > 0:
                # it only got round by a detour: with the other blocks out of the way it may
                # go as the teacher did; keep whichever plan strays less
                cleared, steps = _cleared(planner, scene, binding)
                if steps:
                    better = planner.plan(world2d(cleared), binding, rng)
                    if better.ok and planner.overshoot(better, world2d(cleared), binding) < \
                            planner.overshoot(plan, world2d(scene), binding):
                        plan, scene, setup = better, cleared, steps
    except PlanError as err:
        return PerformResult(False, f"I cannot do that: {err}.", None, None, None, time.perf_counter() - t0)
    planning_s = time.perf_counter() - t0
    if not plan.steps:
        return PerformResult(False, f"I could not find a way to do it: {plan.reason}.", plan, None, None, planning_s)
    if setup:
        # the setup is its own execution: the action is checked from where it begins
        world.reset(original)
        first = _execute(world, setup)
        if not first.is_ok:
            bad = next(r for r in first.steps if not r.is_ok)
            return PerformResult(False, f"I could not get the blocks ready: moving the {setup[bad.index]['obj']} block ended "
                                 f"with {bad.status.value}.", plan, first, None, planning_s)
        scene = world.state()
    world.reset(scene)
    execution = _execute(world, list(plan.steps))
    if not execution.is_ok:
        bad = next(r for r in execution.steps if not r.is_ok)
        return PerformResult(False, f"I had to stop: step {bad.index + 1} ended with {bad.status.value}"
                             + (f" ({bad.detail})" if getattr(bad, "detail", None) else "") + ".",
                             plan, execution, None, planning_s)
    try:
        # the agent's own check: what was confirmed holds (what was only shown guided the plan
        # as a preference, and a new scene may ask for another way)
        rec = recognize(concept, execution.to_demonstration(dict(binding)), min_agreement=0.0)
    except DemoError as err:
        return PerformResult(False, f"What I did cannot be checked: {err}.", plan, execution, None, planning_s)
    failed = [p.key for p in rec.failed]
    if rec.is_instance and plan.ok:
        if setup:
            words = []
            others = [st["obj"] for st in setup if st["obj"] != binding.get("theme")]
            if others:
                words.append("I moved the " + " and the ".join(others) + " block" + ("s" if len(others) > 1 else "")
                             + " out of the way")
            if any(st["obj"] == binding.get("theme") for st in setup):
                words.append(f"I put the {binding['theme']} block where it could begin")
            return PerformResult(True, "First " + ", then ".join(words) + ".", plan, execution, rec, planning_s)
        return PerformResult(True, "Done.", plan, execution, rec, planning_s)
    why = "; ".join(failed) if failed else plan.reason
    return PerformResult(False, f"I did it, but it does not quite match what you showed me: {why}.",
                         plan, execution, rec, planning_s)
