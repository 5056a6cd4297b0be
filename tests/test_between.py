"""An action between two blocks (roles landmark and landmark2), learned and planned in another scene."""

from __future__ import annotations

import numpy as np
import pytest

from agent.core import synthetic
from agent.core.learner import demo_series, finish, start_lesson, teach, truthful_answer
from agent.core.planner import Planner, World2D

B = 0.05
ROLES = ("theme", "landmark", "landmark2")


@pytest.fixture(scope="module")
def concept():
    """Taught from one demonstration; the teacher answers from ten others with blocks and starts anywhere."""
    others = synthetic.betweens(np.random.default_rng(11), 10)
    shown = [demo_series(d, ROLES) for d in others]

    def teacher(patterns):
        if len(patterns) == 1:
            return truthful_answer(patterns[0], shown)
        return [p for p in patterns if not truthful_answer(p, shown)]

    lesson = start_lesson([synthetic.between()], ROLES)
    log = teach(lesson, teacher)
    assert len(log) <= 4
    return finish(lesson, "between")


def test_between_is_begun_where_the_teaching_began_as_seen_from_both_blocks(concept):
    """Two blocks 10.5 blocks apart, the mover below and to the side of them: the confirmed patterns
    (it ends on another side of each block than it began, never farther from either) cannot all hold
    from where it stands, nor from the starts proposed on a ring round the first block (the only
    proposals before). A start proposed where the teaching began in the frame of the two blocks
    (halfway along, as far across as apart) lets the plan end between them."""
    pos = np.array([[5.5, -5.8], [1.0, -3.6], [9.9, 1.9]]) * B
    world = World2D(("blue", "red", "green"), pos, yaw=np.array([0.3, -1.1, 2.0]))
    binding = {"theme": "blue", "landmark": "red", "landmark2": "green"}
    planner = Planner(concept)
    x, y, yaw, via = planner.starts(world, binding)[0]
    plan = planner.plan(world.moved("blue", x, y, yaw), binding, np.random.default_rng(0))
    assert plan.ok, plan.reason
    end, red, green = plan.frames[-1][0], pos[1], pos[2]
    along = np.dot(end - red, green - red) / np.dot(green - red, green - red)
    across = abs(np.cross(np.append(green - red, 0), np.append(end - red, 0))[2]) / np.linalg.norm(green - red) / B
    assert 0.25 <= along <= 0.75 and across < 1.0, (along, across)
    np.testing.assert_allclose(planner.framed_starts_, [(0.5, 1.0)], atol=1e-6)
