"""Multi-object actions with the paper's dynamic binding: learning a row, planning it, performing it."""

from __future__ import annotations

import numpy as np
import pytest

from agent.core import synthetic
from agent.core.concepts import DYNAMIC_ROLES, Concept, Pattern
from agent.core.learner import finish, recognize, start_lesson
from agent.core.planner import PlanError, World2D
from agent.core.sequence import SequencePlanner, is_dynamic, square_gap
from agent.perform import perform, world2d
from sim.scene import Block, Scene, Table, random_scene

ROW_PATTERNS = {Pattern("step", "qdc", DYNAMIC_ROLES, "="), Pattern("step", "cardir", DYNAMIC_ROLES, "=")}
"""The paper's row: the next block keeps the same distance and direction from the last moved one."""


def _row_concept(demo=None, confirm=ROW_PATTERNS) -> Concept:
    lesson = start_lesson([demo or synthetic.row()], roles=(), dynamic=True)
    while (m := lesson.queue.peek()) is not None and not set(confirm) <= {c.pattern for c in lesson.queue.confirmed}:
        lesson.queue.answer(m.pattern, m.pattern in confirm)
    lesson.queue.stop()
    return finish(lesson, "row")


def is_even_row(pos: np.ndarray, order: list[int], block: float, tol: float = 0.25) -> tuple[bool, str]:
    """Independent checker: the blocks (in the order they were moved) are evenly spaced
    along one axis. Centres within `tol` blocks of their best-fit line; consecutive
    gaps equal within `tol` blocks; each next block further along the line."""
    p = pos[order] / block
    centre = p.mean(axis=0)
    _, _, vt = np.linalg.svd(p - centre)
    axis, normal = vt[0], vt[1]
    off_line = np.abs((p - centre) @ normal)
    if off_line.max() > tol:
        return False, f"a centre lies {off_line.max():.2f} blocks off the line"
    along = (p - centre) @ axis
    gaps = np.diff(along)
    if not (np.all(gaps > 0) or np.all(gaps < 0)):
        return False, f"the blocks are not in order along the line: {np.round(along, 2)}"
    gaps = np.abs(gaps)
    if gaps.max() - gaps.min() > tol:
        return False, f"gaps differ: {np.round(gaps, 2)} blocks"
    if gaps.min() < 1.0:
        return False, f"blocks overlap: gaps {np.round(gaps, 2)} blocks"
    return True, "even row"


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_sequence_row_demo_queues_the_papers_row_patterns_first(seed):
    lesson = start_lesson([synthetic.row(rng=np.random.default_rng(seed))], roles=(), dynamic=True)
    head = {m.pattern for m in lesson.queue.open[:3]}
    assert ROW_PATTERNS <= head, [m.pattern.key for m in lesson.queue.open[:5]]


def test_sequence_row_demo_series_has_one_value_per_move_after_the_first():
    lesson = start_lesson([synthetic.row()], roles=(), dynamic=True)
    s = lesson.series[0].series
    assert s[("qdc", DYNAMIC_ROLES)].tolist() == [1, 1, 1]  # close: 1.5 blocks apart
    assert s[("cardir", DYNAMIC_ROLES)].tolist() == [6, 6, 6]  # w: the last moved is west of the next


def test_sequence_learned_row_recognizes_its_demo_and_not_a_scatter():
    concept = _row_concept()
    assert is_dynamic(concept)
    assert recognize(concept, synthetic.row(rng=np.random.default_rng(7))).is_instance
    scatter = synthetic.row(rng=np.random.default_rng(7))
    rng = np.random.default_rng(3)
    starts = scatter.pos[0]
    goals = np.array([[-0.25, -0.2], [0.2, -0.05], [-0.05, -0.3], [0.3, -0.35]])
    frames = [starts.copy()]
    cur = starts.copy()
    for i in rng.permutation(4):
        a = cur[i].copy()
        for s in np.linspace(0, 1, 20)[1:]:
            s = s * s * (3 - 2 * s)
            cur[i] = (1 - s) * a + s * goals[i]
            frames.append(cur.copy())
    from agent.core.concepts import Demonstration

    demo = Demonstration(t=np.arange(len(frames)) / 30, pos=np.asarray(frames), objects=scatter.objects, binding={})
    assert not recognize(concept, demo).is_instance


@pytest.mark.parametrize("seed", range(6))
def test_sequence_plans_an_even_row_in_random_scenes(seed):
    concept = _row_concept()
    scene = random_scene(np.random.default_rng(seed), 4)
    plan = SequencePlanner(concept).plan(world2d(scene), np.random.default_rng(seed))
    assert plan.ok, plan.reason
    assert sorted(plan.order) == sorted(scene.ids)
    ids = list(scene.ids)
    ok, why = is_even_row(plan.frames[-1], [ids.index(o) for o in plan.order], scene.block_size)
    assert ok, why
    assert set(plan.values["qdc(last_moved,next_moved)"]) == {"close"}
    assert len(set(plan.values["cardir(last_moved,next_moved)"])) == 1


def _walled_scene():
    # a wall of five blocks half a block apart along y = 0: nothing slides through it
    blocks = [Block("red", "red", 0.05, (-0.1, -0.2)), Block("green", "green", 0.05, (0.0, 0.2)),
              Block("blue", "blue", 0.05, (0.2, 0.2))]
    blocks += [Block(c, c, 0.05, (x, 0.0)) for c, x in (("grey", -0.15), ("black", -0.075), ("white", 0.0),
                                                           ("brown", 0.075), ("pink", 0.15))]
    return Scene(table=Table(size=(1.2, 0.9)), block_size=0.05, objects=tuple(blocks))


def test_sequence_path_detours_round_a_wall():
    scene = _walled_scene()
    world = world2d(scene)
    planner = SequencePlanner(_row_concept())
    green = scene.ids.index("green")
    path = planner._path(green, np.array([0.0, -0.2]), np.asarray(world.pos), np.zeros(len(scene.ids)), world)
    assert path is not None and len(path) == 2  # one waypoint, then the target
    assert abs(path[0][0]) > 0.15  # round the end of the wall


def test_sequence_plan_steps_never_slide_through_a_block():
    scene = _walled_scene()
    plan = SequencePlanner(_row_concept()).plan(world2d(scene), np.random.default_rng(0),
                                                objects=("red", "green", "blue"))
    assert plan.ok, plan.reason
    pos = {b.id: np.array(b.position) for b in scene.objects}
    for step in plan.steps:
        a, b = pos[step["obj"]], np.array([step["x"], step["y"]])
        assert np.linalg.norm(b - a) <= 3.0 * 0.05 + 1e-9  # legs cut to at most max_leg blocks
        pts = a + np.linspace(0, 1, 200)[:, None] * (b - a)
        for other, q in pos.items():
            if other != step["obj"]:
                assert square_gap(pts, 0.0, q, 0.0, 0.05).min() > 0.0, (step, other)
        pos[step["obj"]] = b


def test_sequence_square_gap_matches_axis_aligned_and_turned_squares():
    gap = square_gap(np.array([[0.1, 0.0], [0.07, 0.07]]), 0.0, np.array([0.0, 0.0]), 0.0, 0.05)
    assert gap == pytest.approx([0.05, 0.02])
    # a square turned 45 degrees reaches out half a diagonal
    assert square_gap(np.array([[0.1, 0.0]]), np.pi / 4, np.array([0.0, 0.0]), 0.0, 0.05)[0] == \
        pytest.approx(0.1 - 0.025 - 0.025 * np.sqrt(2))


def test_sequence_planner_refuses_concepts_without_dynamic_patterns():
    lesson = start_lesson([synthetic.around()], ("theme", "landmark"))
    lesson.queue.answer(lesson.queue.peek().pattern, True)
    with pytest.raises(PlanError, match="last moved"):
        SequencePlanner(finish(lesson, "around"))


def test_sequence_planner_says_when_the_table_has_no_room():
    concept = _row_concept()
    # a table one row too short for four blocks at 1.5 blocks spacing, blocks packed in
    world = World2D(objects=("a", "b", "c", "d"), block_size=0.05, table=(0.2, 0.2),
                    pos=np.array([[-0.05, -0.05], [0.05, -0.05], [-0.05, 0.05], [0.05, 0.05]]))
    plan = SequencePlanner(concept).plan(world, np.random.default_rng(0))
    assert not plan.ok
    assert "no" in plan.reason


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_sequence_performs_a_row_in_pybullet_in_a_new_scene(world, seed):
    concept = _row_concept()
    scene = random_scene(np.random.default_rng(seed), 4)
    result = perform(concept, scene, {}, world, np.random.default_rng(seed))
    assert result.ok, result.message
    ex = result.execution
    ok, why = is_even_row(ex.pos[-1], [ex.objects.index(o) for o in result.plan.order], scene.block_size)
    assert ok, why
    assert not any(r.pushed for r in ex.steps)
