"""Performing learned concepts by search, executed in pybullet and judged independently."""

from __future__ import annotations

import numpy as np
import pytest

from agent.core import synthetic
from agent.core.concepts import Pattern
from agent.core.learner import finish, start_lesson
from agent.core.planner import Planner, PlanError, World2D
from agent.perform import perform
from sim.scene import Block, Scene, Table

TL = ("theme", "landmark")
PAPER_FOUR = [
    Pattern("always", "mos", ("landmark",), "=", "s"),
    Pattern("always", "mos", ("theme",), "=", "m"),
    Pattern("step", "qdc", TL, "="),
    Pattern("step", "qtc_c3", TL, "="),
]


def _concept(demo, confirm, name):
    lesson = start_lesson([demo], TL)
    while (m := lesson.queue.peek()) is not None:
        lesson.queue.answer(m.pattern, m.pattern in confirm)
    return finish(lesson, name)


def _scene(theme_xy, landmark_xy=(0.0, 0.0), extra=()):
    blocks = [Block("red", "red", 0.05, tuple(theme_xy)), Block("green", "green", 0.05, tuple(landmark_xy))]
    blocks += [Block(c, c, 0.05, tuple(xy)) for c, xy in extra]
    return Scene(table=Table(size=(1.2, 0.9)), block_size=0.05, objects=tuple(blocks))


def test_planner_performs_around_from_the_paper_scenario(world):
    concept = _concept(synthetic.around(wobble=0.25), PAPER_FOUR, "around")
    result = perform(concept, _scene((0.0, -0.12)), {"theme": "red", "landmark": "green"}, world,
                     np.random.default_rng(0))
    assert result.ok, result.message
    pos = result.execution.pos
    red, green = result.execution.objects.index("red"), result.execution.objects.index("green")
    rel = pos[:, red] - pos[:, green]
    sweep = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
    assert abs(sweep[-1] - sweep[0]) >= 1.1 * np.pi
    assert np.linalg.norm(pos[-1, green] - pos[0, green]) < 0.025


def test_planner_performs_toward_from_a_straight_demonstration(world):
    demo = synthetic.straight(start=(0.35, 0.0), end=(0.07, 0.0))
    confirm = {Pattern("always", "mos", ("landmark",), "=", "s"), Pattern("always", "mos", ("theme",), "=", "m"),
               Pattern("step", "qdc", TL, ">="), Pattern("step", "qtc_c1", TL, "="), Pattern("start_end", "qdc", TL, ">")}
    concept = _concept(demo, confirm, "toward")
    result = perform(concept, _scene((-0.3, 0.1)), {"theme": "red", "landmark": "green"}, world,
                     np.random.default_rng(1))
    assert result.ok, result.message
    d = np.linalg.norm(result.execution.pos[:, 0] - result.execution.pos[:, 1], axis=1)
    assert d[-1] <= 2 / 3 * d[0] and np.all(np.diff(d) <= 0.005)


def test_planner_keeps_clear_of_other_blocks():
    concept = _concept(synthetic.around(wobble=0.25), PAPER_FOUR, "around")
    world = World2D(objects=("red", "green", "blue"), pos=np.array([[0.0, -0.12], [0.0, 0.0], [0.12, 0.0]]))
    plan = Planner(concept).plan(world, {"theme": "red", "landmark": "green"}, np.random.default_rng(2))
    gaps = np.abs(plan.frames[:, 0] - plan.frames[:, 2]).max(axis=1)
    assert gaps.min() >= 0.05
    assert np.allclose(plan.frames[:, 2], [0.12, 0.0]) and np.allclose(plan.frames[:, 1], [0.0, 0.0])


def test_planner_explains_impossible_requests():
    concept = _concept(synthetic.around(wobble=0.25), PAPER_FOUR, "around")
    world = World2D(objects=("red", "green"), pos=np.array([[0.0, -0.12], [0.0, 0.0]]))
    with pytest.raises(PlanError, match="no block 'purple'"):
        Planner(concept).plan(world, {"theme": "purple", "landmark": "green"}, np.random.default_rng(0))
    with pytest.raises(PlanError, match="role 'landmark'"):
        Planner(concept).plan(world, {"theme": "red"}, np.random.default_rng(0))
