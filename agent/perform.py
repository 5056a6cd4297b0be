"""Performing a learned concept in the simulated world: plan, check the plan, execute, check again.

The agent acts only on a plan that passes the concept's own check (the recogniser, on the
plan as the executor will slide it); when no such plan is found within the time budget it
says so, in plain English, before moving anything. When the action cannot begin where the
blocks stand, it first puts the mover where it could begin (and slides unbound blocks out
of the way), and says so; those setup moves are executed and reported apart from the action.
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from agent.core import features as F
from agent.core.concepts import Concept, Demonstration, DemoError, Pattern
from agent.core.learner import RECOGNITION_MARGIN, Recognition, recognize
from agent.core.planner import Budget, Plan, Planner, PlanError, World2D, driven_points
from agent.core.sequence import SequencePlanner, is_dynamic
from nlg.questions import names_for, statement
from sim.executor import (ANGULAR_SPEED_RAD_S, REACHED_M, REACHED_RAD, SAMPLE_HZ, SETTLE_S, SPEED_M_S,
                           Execution, execute)
from sim.scene import Scene
from sim.world import TIME_STEP_S, World

TIME_BUDGET_S = 2.5
"""CPU seconds the agent spends looking for a plan (all starts together) before it says it
found none; on a busy machine the wait is capped at WAIT_CAP times as many seconds (a person
is not left in silence)."""
WAIT_CAP = 4.0

EXECUTED_SLACK = 0.2
"""Blocks an executed distance confirmed never to shrink (or grow) may go back before the agent
says it did not match: twice what the plan may (planner.MONOTONE_SLACK), for the slides' physics."""

WHAT_NEXT = "You could show me again, or ask me to try in another scene."


@dataclass(frozen=True, slots=True)
class PerformResult:
    """What happened when the agent performed a concept."""

    ok: bool
    """The plan was complete and passed the concept's check, every step executed, and the
    executed action is an instance of the concept."""
    message: str
    """What went right or wrong, in plain English for the person."""
    plan: Plan | None
    execution: Execution | None
    """The action itself as executed (after any setup moves), or None when nothing was done."""
    recognition: Recognition | None
    planning_s: float
    """Seconds spent planning (all starts tried, and the checks of the plans)."""
    failed: tuple[Pattern, ...] = ()
    """For programs: the confirmed patterns that did not hold (on the best plan found when
    none passed, else on the execution)."""
    setup: Execution | None = None
    """The setup moves as executed before the action (None when there were none)."""
    setup_steps: tuple[Mapping[str, Any], ...] = ()
    """The setup moves: other blocks out of the way, then the mover to where it begins."""
    planning_cpu_s: float = 0.0
    """CPU seconds of planning (the part of planning_s this process spent computing)."""

    def to_json(self) -> dict[str, Any]:
        return {"ok": self.ok, "message": self.message, "planning_s": round(self.planning_s, 4),
                "planning_cpu_s": round(self.planning_cpu_s, 4),
                "steps": list(self.plan.steps) if self.plan else [],
                "setup_steps": list(self.setup_steps),
                "failed": [{**p.to_json(), "key": p.key} for p in self.failed],
                "recognition": self.recognition.to_json() if self.recognition else None,
                "setup": self.setup.to_json() if self.setup else None,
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


def _moved(scene: Scene, obj: str, x: float, y: float, yaw: float | None = None) -> Scene:
    return scene.with_objects(b.moved(x, y, yaw) if b.id == obj else b for b in scene.objects)


def _block_name(obj: str) -> str:
    return names_for({"x": obj})["x"]


def _english(patterns, binding: Mapping[str, str], limit: int = 2) -> str:
    """'the red block is right next to the green block at the end and ...' for the first few."""
    names = names_for(binding)
    said = [statement(p, names) for p in list(dict.fromkeys(patterns))[:limit]]
    return " and ".join(said)


DRIVE_KEEP = 0.8
"""Of how far a driven block lags behind its commanded pose, the part it keeps after one physics
step (sim.executor's constraint at MAX_FORCE_N on a block: measured at 240 Hz on a straight
move, the block's speed is 0.20, 0.36, 0.49 ... of the commanded one, 1 - 0.8**k, and after
the last command it slows by 0.8 a step)."""

SAMPLING_PHASES = (0.0, 0.5)
"""Where the executor's samples may fall (in samples) from the start of the action: a plan is
checked as recorded with each, so that what passes does not hang on the timing (a relation that
changes on the very edge of its threshold at the start or the end reads the other way once the
key frames fall a little elsewhere)."""


KEY_PHASES = (0.25, 0.5, 0.75)
"""Where the learner's chain of key frames may begin on what is executed, in key steps from the
start (perform.plan_check): each key frame is the first sample a key step from the one before, so
over a long action a hair's breadth of execution at each one moves all that follow. An around
from 9.8 blocks off (bench/perform.py fresh2 seed 306001) ended with a slide of 1.1 blocks: as
planned its last two key frames moved away, as executed the key frames fell a fifth of a step
later, one straddled the corner and the last alone moved away, and 'doing the same at the end as
at the start' failed. Read with the chain begun 0.75 of a step later, the plan fails it too."""


def executed_points(plan: Plan, phase: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The plan as sim.executor will slide and record it (planner.driven_points with the
    executor's speeds, lag, settling and sampling), each of its samples `phase` of a sample
    sooner than the executor's own fall."""
    every = max(1, round(1.0 / (SAMPLE_HZ * TIME_STEP_S)))
    return driven_points(plan, SPEED_M_S, SAMPLE_HZ, ANGULAR_SPEED_RAD_S, keep=DRIVE_KEEP,
                         physics_hz=1.0 / TIME_STEP_S, reached_m=REACHED_M, reached_rad=REACHED_RAD,
                         settle_s=SETTLE_S, at_rest_m_s=0.002, at_rest_rad_s=0.01,  # the executor's own "at rest"
                         offset=int(round(phase * every)))


def plan_check(concept: Concept, plan: Plan, scene: Scene, binding: Mapping[str, str],
               phases: tuple[float, ...] = SAMPLING_PHASES,
               key_phases: tuple[float, ...] = KEY_PHASES) -> Recognition:
    """The concept's own check on a plan: recognise it as the executor will slide and record it
    (executed_points: 30 Hz, the executor's speeds, the block gathering speed and settling at
    each corner), under the concept's noise handling (a pattern on motion with its thresholds as
    they are, own_check), sampled at each of `phases`: a plan whose
    verdict changes with where the samples fall may fail once it is really executed. Sampled at
    the last of them, the confirmed patterns on motion must also hold with the learner's chain of
    key frames begun each of `key_phases` of a key step later (KEY_PHASES). The first failing
    recognition is returned, else the last."""
    rec = None
    for phase in phases:
        t, pos, yaw = executed_points(plan, phase)
        demo = Demonstration(t=t, pos=pos, objects=scene.ids, binding=dict(binding), yaw=yaw,
                             block_size=scene.block_size, source="plan")
        rec = own_check(concept, demo)
        if rec.is_instance:
            # what a confirmed pattern on motion reads hangs on where the key frames fall: on the
            # plan it must hold with the thresholds as they are, the margin left for the execution
            later = [_key_phased(demo, concept, k) for k in (key_phases if phase == phases[-1] else ())]
            for d in [demo] + [d for d in later if d is not None]:
                strict = own_check(concept, d, margin=0.0)
                moving = tuple(p for p in strict.failed if F.FEATURES[p.feature].undefined_first)
                if moving:
                    rec = replace(rec, failed=moving)
                    break
        if not rec.is_instance:
            return rec
    return rec


def _key_phased(demo: Demonstration, concept: Concept, phase: float) -> Demonstration | None:
    """The recording from the first sample at which some block has moved `phase` of the concept's
    key step on: its key frames fall `phase` of a step later than the whole recording's (None
    when nothing moves that far)."""
    from agent.core.preprocess import Preprocess

    step = Preprocess.from_json((concept.params or {}).get("preprocess")).key_step * demo.block_size
    moved = np.max(np.linalg.norm(demo.pos - demo.pos[:1], axis=2), axis=1)
    k = int(np.argmax(moved >= phase * step))
    if k == 0 or demo.n_frames - k < 2:
        return None
    return replace(demo, t=demo.t[k:] - demo.t[k], pos=demo.pos[k:],
                   yaw=None if demo.yaw is None else demo.yaw[k:],
                   z=None if demo.z is None else demo.z[k:])


def own_check(concept: Concept, demo: Demonstration, margin: float = RECOGNITION_MARGIN) -> Recognition:
    """The agent's own check of a plan or of what it did: what was confirmed holds (what was
    only shown guided the plan as a preference, and a new scene may ask for another way, also
    in how far round the landmark it goes: the planner aims at the extent itself).
    `margin`: how far the features' length thresholds may be read either way (default the
    recogniser's, learner.RECOGNITION_MARGIN, as what it did is judged). On a plan, a confirmed
    pattern on motion is also held to the thresholds as they are (plan_check, margin 0): what the
    recogniser's margin allows is then what the executed slides may differ by from the plan (the
    lesson 'past' typed from 3 blocks south, bench/typed.py's held-out chat: plans that kept
    'moves another way relative to it at the end' only with a threshold read 5% off were executed
    and failed it). Patterns on state keep the margin on plans too: where a block stands is
    executed to within 2 mm, and a start right next to the landmark is planned on the edge of
    'right next to' (held to it, every typed 'it starts next to the ...' was refused)."""
    return recognize(concept, demo, min_agreement=0.0, margin=margin, sweep_factor=None)


def _failed(rec: Recognition) -> tuple[Pattern, ...]:
    return tuple(rec.failed)


def _setup_words(setup: list[dict[str, Any]], binding: Mapping[str, str]) -> str:
    words = []
    others = list(dict.fromkeys(st["obj"] for st in setup if st["obj"] != binding.get("theme")))
    if others:
        names = [_block_name(o) for o in others]
        listed = names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]
        words.append(f"I moved {listed} out of the way")
    if any(st["obj"] == binding.get("theme") for st in setup):
        words.append(f"I put {_block_name(binding['theme'])} where it could begin")
    return "First " + ", then ".join(words) + "." if words else ""


def _candidates(planner: Planner, scene: Scene, binding: Mapping[str, str]) -> Iterator[tuple[Scene, list]]:
    """Where the action may begin, in the order worth trying: the scene as it is; the unbound
    blocks near the landmark slid out of the action's reach (the other way round when one of them
    stands on the way round the landmark from where the mover is); then, taking turns, the mover put
    where the demonstrations began (as the patterns allow) with the other blocks where they are
    and with them cleared. A start proposed that keeps the preferred patterns the scene as it
    is would break comes first. Each is (scene to plan in, setup moves that lead there)."""
    theme = binding.get("theme")
    clearing = planner.clearing(world2d(scene), binding)
    cleared, clear_steps = scene, []
    for obj, x, y in clearing:
        cleared = _moved(cleared, obj, x, y)
        clear_steps.append({"op": "move", "obj": obj, "x": x, "y": y})

    def proposed() -> list[tuple[Scene, list]]:
        out: list[tuple[Scene, list]] = []
        if theme is None:
            return out
        plain = planner.starts(world2d(scene), binding)[:4]
        tidy = planner.starts(world2d(cleared), binding)[:4] if clearing else []
        pair = ((scene, [], plain), (cleared, clear_steps, tidy))
        if planner.round_:
            # a way round the landmark passes everything near it: with those blocks out of the way first
            pair = pair[::-1]
        for k in range(max(len(plain), len(tidy))):
            for sc, before, starts in pair:
                if k < len(starts):
                    x, y, yaw, via = starts[k]
                    steps, at, turned = list(before), sc.get(theme).position[:2], sc.get(theme).yaw
                    for w in via:  # (x, y), or (x, y, yaw): turned there before it slides on
                        if abs(w[0] - at[0]) > 1e-9 or abs(w[1] - at[1]) > 1e-9:
                            steps.append({"op": "move", "obj": theme, "x": w[0], "y": w[1]})
                            at = w[:2]
                        if len(w) > 2 and abs(w[2] - turned) > 1e-9:
                            steps.append({"op": "rotate", "obj": theme, "angle": w[2]})
                            turned = w[2]
                    steps.append({"op": "move", "obj": theme, "x": x, "y": y})
                    if abs(yaw - turned) > 1e-9:
                        steps.append({"op": "rotate", "obj": theme, "angle": yaw})
                    out.append((_moved(sc, theme, x, y, yaw), steps))
        return out

    as_is = [(scene, [])] + ([(cleared, clear_steps)] if clearing else [])
    if clearing and planner.on_the_way_round(world2d(scene), binding, [obj for obj, _, _ in clearing]):
        # going round from where it is would have to bend past a block: with it out of the way first
        as_is = as_is[::-1]
    # the proposals are worked out only when they are needed (the scene as it is may do)
    proposals = None
    if theme is not None and planner.start_ok(world2d(scene), binding, preferred=True):
        proposals = proposed()
        if proposals and not planner.start_ok(world2d(proposals[0][0]), binding, preferred=True):
            yield proposals.pop(0)
    yield from as_is
    yield from (proposed() if proposals is None else proposals)


def _no_plan_message(best: Plan | None, binding: Mapping[str, str], timed_out: bool, waited: float) -> str:
    """Why nothing was done, in plain English. A plan whose reason is "start" was never searched:
    what it fails are the patterns that cannot hold from where the mover stands, which is why it
    could not begin there, not what a search found no way to keep."""
    theme = _block_name(binding["theme"]) if binding.get("theme") else "the block"
    if best is None or (best.reason == "start" and not best.failed):
        why = ("I did not find in time a place to begin it the way you showed me" if timed_out
               else "I found no place to begin it the way you showed me")
    elif best.reason == "start":
        elsewhere = ("I did not find in time another place where it could begin" if timed_out
                     else f"I found no other place I could put {theme} where it could begin")
        why = (f"it cannot begin where {theme} is, because from there it could not be that "
               f"{_english(best.failed, binding)}; and {elsewhere}")
    elif best.failed:
        why = f"I found no way to do it here so that {_english(best.failed, binding)}"
    elif best.reason == "blocked":
        why = "the other blocks or the table's edge leave no room to do it the way you showed me"
    elif best.reason == "time":
        why = "I did not find in time a way that goes as far as you showed me"
    else:
        why = "I found no way to do it here that goes as far as you showed me"
    lead = f"I looked for {max(round(waited), 1)} seconds and did not move anything: " if timed_out \
        else "I did not move anything: "
    return f"{lead}{why}. {WHAT_NEXT}"


def perform(concept: Concept, scene: Scene, binding: Mapping[str, str], world: World,
            rng: np.random.Generator | None = None, planner: Planner | None = None,
            time_budget_s: float = TIME_BUDGET_S, wait_cap_s: float | None = None) -> PerformResult:
    """Plan the concept in `scene`, check the plan, execute it in `world`, and check the executed
    trajectory against the concept under the learner's noise handling.

    `binding` maps the concept's roles to blocks of the scene; for a multi-object concept
    (the dynamic binding, is_dynamic) its values are the blocks to move, each once
    ({}: every block of the scene)."""
    cpu0 = time.thread_time()
    clock: dict[str, float] = {}
    wait = WAIT_CAP * time_budget_s if wait_cap_s is None else wait_cap_s
    result = _perform(concept, scene, binding, world, rng, planner, time_budget_s, wait, clock)
    return replace(result, planning_cpu_s=clock.get("cpu", time.thread_time() - cpu0))


def _perform(concept: Concept, scene: Scene, binding: Mapping[str, str], world: World,
             rng: np.random.Generator | None, planner: Planner | None, time_budget_s: float, wait_s: float,
             clock: dict[str, float]) -> PerformResult:
    rng = rng or np.random.default_rng(0)
    t0, cpu0 = time.perf_counter(), time.thread_time()
    setup: list[dict[str, Any]] = []
    original = scene
    try:
        if planner is None and is_dynamic(concept):
            # the paper's dynamic binding: one move per block (agent/core/sequence.py)
            # the blocks to move are the binding's (a set request's members), or every block
            members = tuple(dict.fromkeys(binding.values())) or None
            plan = SequencePlanner(concept).plan(world2d(scene), rng, objects=members)
            if not plan.ok:
                failed = tuple(getattr(plan, "failed", ()) or ())
                why = (f"I found no order and places for the blocks so that {_english(failed, {})}" if failed
                       else "I found no order and places for the blocks that do what you showed me")
                return PerformResult(False, f"I did not move anything: {why}. {WHAT_NEXT}", plan, None, None,
                                     time.perf_counter() - t0, failed)
        else:
            planner = planner or Planner(concept)
            budget = Budget(time_budget_s, wait_s)
            plan, scene, setup, best = _search(planner, concept, scene, binding, rng, budget)
            if plan is None:
                timed_out = budget.left() <= 0.02 * time_budget_s
                return PerformResult(False, _no_plan_message(best, binding, timed_out, budget.wall_used()), best,
                                     None, None, time.perf_counter() - t0, best.failed if best else ())
    except PlanError as err:
        return PerformResult(False, f"I cannot do that: {err}.", None, None, None, time.perf_counter() - t0)
    planning_s = time.perf_counter() - t0
    clock["cpu"] = time.thread_time() - cpu0
    if not plan.steps:
        return PerformResult(False, f"I did not move anything: there was nothing to do. {WHAT_NEXT}", plan, None, None,
                             planning_s)
    first = None
    if setup:
        # the setup is its own execution: the action is checked from where it begins
        world.reset(original)
        first = _execute(world, setup)
        if not first.is_ok:
            bad = next(r for r in first.steps if not r.is_ok)
            what = _block_name(setup[bad.index]["obj"])
            hit = f": {_block_name(bad.collided_with)} was in the way" if getattr(bad, "collided_with", None) else ""
            return PerformResult(False, f"I could not get the blocks ready: I had to stop moving {what}{hit}. "
                                 f"{WHAT_NEXT}", plan, None, None, planning_s, setup=first, setup_steps=tuple(setup))
        scene = world.state()
    world.reset(scene)
    execution = _execute(world, list(plan.steps))
    if not execution.is_ok:
        bad = next(r for r in execution.steps if not r.is_ok)
        hit = f": {_block_name(bad.collided_with)} was in the way" if getattr(bad, "collided_with", None) else ""
        return PerformResult(False, f"I had to stop part way{hit}. {WHAT_NEXT}", plan, execution, None, planning_s,
                             setup=first, setup_steps=tuple(setup))
    try:
        rec = own_check(concept, execution.to_demonstration(dict(binding)))
    except DemoError as err:
        return PerformResult(False, f"What I did cannot be checked: {err}.", plan, execution, None, planning_s,
                             setup=first, setup_steps=tuple(setup))
    failed = _failed(rec)
    if rec.is_instance and planner is not None:
        # what the plan kept of a confirmed 'never nearer' beyond its classes, the execution must too
        back = planner.comes_back(execution.pos, execution.objects, binding, EXECUTED_SLACK, scene.block_size)
        if back:
            rec = replace(rec, failed=tuple(rec.failed) + tuple(back))
            failed = _failed(rec)
    if rec.is_instance and plan.ok:
        words = _setup_words(setup, binding)
        if getattr(plan, "short", False):
            # it keeps what was confirmed, but nothing that does went as far as the demonstrations
            words = (words[:-1] + "; " if words else "") + "it did not go quite as far as you showed me."
            words = words[0].upper() + words[1:]
        return PerformResult(True, words or "Done.", plan, execution, rec, planning_s, failed, first, tuple(setup))
    why = _english(failed, binding) if failed else "it went as far as you showed me"
    return PerformResult(False, f"I did it, but it does not quite match what you showed me: I expected that {why}. "
                         f"{WHAT_NEXT}", plan, execution, rec, planning_s, failed, first, tuple(setup))


def _search(planner: Planner, concept: Concept, scene: Scene, binding: Mapping[str, str],
            rng: np.random.Generator, budget: Budget):
    """The first plan, over the candidate starts, that is complete and passes the concept's own
    check, within the budget: (plan, scene it starts from, setup moves, best failed plan)."""
    best: Plan | None = None
    short = None  # a plan that keeps the patterns but does not go as far as the demonstrations
    fragile = None  # a complete plan that passes the check only as sampled at the commands, or
    # that keeps a confirmed pattern on motion only as planned exactly (Plan.fragile)
    tried = 0
    for sc, steps in _candidates(planner, scene, binding):
        if budget.over():
            break
        w = world2d(sc)
        if planner.start_ok(w, binding):
            if best is None:
                best = planner.plan(w, binding, rng, budget=Budget(0.0))  # reason "start", with the patterns
            continue
        # the first start gets the larger share, every later one a part of the rest; a start much
        # nearer or farther than the demonstrations began gets less
        share = budget.part((0.5 if tried == 0 else 0.4) if planner.like_demos(w, binding) else 0.2)
        tried += 1
        first_reading: dict[tuple, Recognition] = {}  # by the plan's steps: what `accept` read is not read again

        def first_check(p: Plan, sc: Scene = sc) -> Recognition:
            key = tuple(tuple(sorted(step.items())) for step in p.steps)
            if key not in first_reading:
                first_reading[key] = plan_check(concept, p, sc, binding, phases=SAMPLING_PHASES[:1], key_phases=())
            return first_reading[key]

        plan = planner.plan(w, binding, rng, budget=share, accept=lambda p: first_check(p).is_instance)
        if plan.ok:
            rec = first_check(plan)
            if rec.is_instance:
                late = plan_check(concept, plan, sc, binding, phases=SAMPLING_PHASES[1:])
                if not late.is_instance:
                    # it passes only as sampled one way (or with the key frames falling one way):
                    # kept in case no other start gives a plan that passes however it is read
                    if fragile is None:
                        fragile = (plan, sc, steps)
                    rec = late
            if rec.is_instance and plan.fragile:
                # it keeps a confirmed pattern on motion only as the plan is read exactly: another
                # start may give a plan that keeps it however the executed slides are read
                if fragile is None:
                    fragile = (plan, sc, steps)
                continue
            if rec.is_instance and plan.short:
                # another start may go all the way: this one is kept in case none does
                if short is None or plan.progress > short[0].progress:
                    short = (plan, sc, steps)
                continue
            if rec.is_instance:
                if planner.overshoot(plan, w, binding) > 0 and not steps:
                    # it only got round by a detour: with the other blocks out of the way it may go as the
                    # teacher did; keep whichever plan strays less
                    better = _detour_free(planner, concept, sc, binding, rng, budget, plan)
                    if better is not None:
                        return better + (best,)
                return plan, sc, steps, best
            plan = Plan(plan.steps, plan.frames, False, "check", plan.expansions, plan.yaws, _failed(rec),
                        plan.progress, plan.soft_cost)
        if best is None or best.reason == "start" or plan.progress > best.progress:
            best = plan
    if short is not None:
        return short + (best,)
    if fragile is not None:
        return fragile + (best,)
    return None, scene, [], best


def _detour_free(planner, concept, scene, binding, rng, budget, plan):
    clearing = planner.clearing(world2d(scene), binding)
    if not clearing or budget.over():
        return None
    cleared = scene
    for obj, x, y in clearing:
        cleared = _moved(cleared, obj, x, y)
    w = world2d(cleared)
    better = planner.plan(w, binding, rng, budget=budget.part(1.0))
    if better.ok and planner.overshoot(better, w, binding) < planner.overshoot(plan, world2d(scene), binding) \
            and plan_check(concept, better, cleared, binding).is_instance:
        return better, cleared, [{"op": "move", "obj": obj, "x": x, "y": y} for obj, x, y in clearing]
    return None
