"""Performing learned concepts by search, executed in pybullet and judged independently."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from agent.core import synthetic
from agent.core.concepts import Pattern
from agent.core.learner import finish, start_lesson
from agent.core.planner import Planner, PlanError, World2D
from agent.perform import perform, world2d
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
    concept = finish(lesson, name)
    # what the test's teacher confirms though the question policy did not ask it
    told = tuple(p for p in concept.preferred if p in confirm)
    return replace(concept, confirmed=concept.confirmed + told,
                   preferred=tuple(p for p in concept.preferred if p not in told))


def _scene(theme_xy, landmark_xy=(0.0, 0.0), extra=()):
    blocks = [Block("red", "red", 0.05, tuple(theme_xy)), Block("green", "green", 0.05, tuple(landmark_xy))]
    blocks += [Block(c, c, 0.05, tuple(xy)) for c, xy in extra]
    return Scene(table=Table(size=(1.2, 0.9)), block_size=0.05, objects=tuple(blocks))


def _typed_lesson(session, lines):
    """Type a lesson's lines into a Session, then say yes to every question (the chat user of
    the repros) until the lesson is over."""
    from agent.dialogue import State

    for line in lines:
        session.handle_text(line)
    for _ in range(8):
        if session.state is not State.VERIFYING:
            break
        session.handle_text("yes")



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


# --- any setup: turned blocks, starts the patterns allow, far starts, honest failures --------

import re  # noqa: E402

from agent.core.planner import Budget  # noqa: E402
from sim.scene import separation  # noqa: E402

NOTATION = re.compile(r"[()=<>]|\b(qdc|qtc_c\d|mos|cardir|move_dir|align|turn|theme|landmark)\b")
"""What a person must never read: pattern keys and role names."""


def _straight_concept(end, confirm_finals=True):
    demo = synthetic.straight(start=(0.35, 0.0), end=end)
    confirm = {Pattern("always", "mos", ("landmark",), "=", "s"), Pattern("always", "mos", ("theme",), "=", "m"),
               Pattern("step", "qtc_c1", TL, "="), Pattern("start_end", "qdc", TL, ">")}
    if confirm_finals:
        confirm.add(Pattern("final", "qdc", TL, "=", "adjacent"))
    return _concept(demo, confirm, "next to" if confirm_finals else "toward")


def _turned_scene(theme_xy, theme_yaw, landmark_yaw):
    return Scene(table=Table(size=(1.2, 0.9)), block_size=0.05,
                 objects=(Block("red", "red", 0.05, tuple(theme_xy), theme_yaw),
                          Block("green", "green", 0.05, (0.0, 0.0), landmark_yaw)))


def test_planner_puts_a_block_right_next_to_a_turned_one(world):
    # 40 degrees between the two: face to face their centres are 1.2 blocks apart at the least,
    # so "adjacent" (1.2) needs the red block squared up; a diagonal keep-out (1.41) never gets there
    concept = _straight_concept((0.052, 0.0))
    assert Pattern("final", "qdc", TL, "=", "adjacent") in concept.confirmed
    scene = _turned_scene((-0.3, 0.12), 0.0, math.radians(40))
    result = perform(concept, scene, {"theme": "red", "landmark": "green"}, world, np.random.default_rng(0))
    assert result.ok, result.message
    ex = result.execution
    red, green = ex.objects.index("red"), ex.objects.index("green")
    assert np.linalg.norm(ex.pos[-1, red] - ex.pos[-1, green]) <= 1.2 * 0.05
    for k in range(0, ex.n_frames, 5):
        a = Block("a", "red", 0.05, tuple(ex.pos[k, red]), float(ex.yaw[k, red]))
        b = Block("b", "red", 0.05, tuple(ex.pos[k, green]), float(ex.yaw[k, green]))
        assert separation(a, b) >= -1e-4


def test_planner_starts_keep_the_confirmed_patterns():
    # the demonstration began 3.26 blocks away, but the teacher confirmed "always right next to
    # or close to" (at most 3 blocks): a start like the demonstration's would break it
    concept = _concept(synthetic.around(wobble=0.25), PAPER_FOUR + [Pattern("always", "qdc", TL, "<=", "close")],
                       "around")
    concept = replace(concept, extent={**concept.extent, "start_blocks": [3.26]})
    planner = Planner(concept)
    world = World2D(objects=("red", "green"), pos=np.array([[-0.4, 0.3], [0.1, -0.05]]))
    binding = {"theme": "red", "landmark": "green"}
    assert planner.start_ok(world, binding)  # from 11 blocks away it cannot begin
    starts = planner.starts(world, binding)
    assert starts
    for x, y, yaw, via in starts:
        d = math.dist((x, y), (0.1, -0.05)) / 0.05
        assert 1.2 < d <= 3.0, d
        assert not planner.start_ok(world.moved("red", x, y, yaw), binding)
        plan = planner.plan(world.moved("red", x, y, yaw), binding, np.random.default_rng(0), Budget(2.0))
        if plan.ok:
            break
    else:
        raise AssertionError("no start led to a plan")


def test_planner_finishes_a_pass_from_the_far_side_of_the_table(world):
    # past: it goes by the green block and ends on its other side, from 16 blocks away
    demo = synthetic.straight(start=(-0.15, 0.1), end=(0.15, 0.1))
    confirm = {Pattern("always", "mos", ("landmark",), "=", "s"), Pattern("always", "mos", ("theme",), "=", "m"),
               Pattern("step", "qtc_c3", TL, "="), Pattern("start_end", "cardir", TL, "!=")}
    concept = _concept(demo, confirm, "past")
    scene = _scene((-0.5, -0.3), (0.2, 0.1))
    plan = Planner(concept).plan(World2D(("red", "green"), np.array([[-0.5, -0.3], [0.2, 0.1]])),
                                 {"theme": "red", "landmark": "green"}, np.random.default_rng(0), Budget(2.5))
    assert plan.ok and plan.reason.startswith("complete"), plan.reason
    result = perform(concept, scene, {"theme": "red", "landmark": "green"}, world, np.random.default_rng(0))
    assert result.ok, result.message
    ex = result.execution
    red, green = ex.objects.index("red"), ex.objects.index("green")
    rel = ex.pos[:, red] - ex.pos[:, green]
    turned = abs(np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))[-1] - np.arctan2(rel[0, 1], rel[0, 0]))
    assert np.pi / 3 < turned < np.pi


def test_perform_says_why_before_acting_and_moves_nothing(world):
    concept = _concept(synthetic.around(wobble=0.25), PAPER_FOUR, "around")
    scene = _scene((0.0, -0.12))
    # no time to find a plan: it says so, and nothing is executed
    result = perform(concept, scene, {"theme": "red", "landmark": "green"}, world, np.random.default_rng(0),
                     time_budget_s=1e-4)
    assert not result.ok and result.execution is None and result.setup is None
    assert world.objects == ()  # the world was never even set up
    assert "did not move anything" in result.message and "show me again" in result.message
    assert not NOTATION.search(result.message), result.message
    doc = result.to_json()
    assert doc["execution"] is None and isinstance(doc["failed"], list)
    # the green block in the table's corner: no room to go round it, said in words
    corner = Scene(table=Table(size=(1.2, 0.9)), block_size=0.05,
                   objects=(Block("red", "red", 0.05, (0.3, 0.2)), Block("green", "green", 0.05, (0.57, 0.42))))
    result = perform(concept, corner, {"theme": "red", "landmark": "green"}, world, np.random.default_rng(0))
    assert not result.ok and result.execution is None
    assert not NOTATION.search(result.message), result.message
    assert result.planning_s < 4 * 2.5 + 1.0


def test_planner_treats_preferred_patterns_as_preferences_only():
    # toward, shown ending 3 blocks away: without a preference it stops about there; preferring
    # "right next to at the end" it goes on to touch; an impossible preference never stops it
    concept = _straight_concept((0.15, 0.0), confirm_finals=False)
    world = World2D(objects=("red", "green"), pos=np.array([[-0.4, 0.0], [0.0, 0.0]]))
    binding = {"theme": "red", "landmark": "green"}

    def end_distance(c):
        plan = Planner(c).plan(world, binding, np.random.default_rng(0), Budget(2.0))
        assert plan.ok, plan.reason
        return np.linalg.norm(plan.frames[-1, 0] - plan.frames[-1, 1]) / 0.05, plan

    plain, _ = end_distance(concept)
    near, plan = end_distance(replace(concept, preferred=(Pattern("final", "qdc", TL, "=", "adjacent"),)))
    # (ending touching, farther from where the demonstration ended than planner.END_SLACK, costs a little)
    assert plain > 1.2 and near <= 1.2 and plan.soft_cost < 0.05
    _, plan = end_distance(replace(concept, preferred=(Pattern("always", "qdc", TL, "=", "very_far"),)))
    assert plan.soft_cost > 0
    # a confirmed pattern moved to the preferred ones: the plan keeps it where it can
    around = _concept(synthetic.around(wobble=0.25), PAPER_FOUR, "around")
    soft = replace(around, confirmed=PAPER_FOUR[:3], preferred=(PAPER_FOUR[3],))
    plan = Planner(soft).plan(World2D(("red", "green"), np.array([[0.0, -0.12], [0.0, 0.0]])), binding,
                              np.random.default_rng(0), Budget(2.0))
    assert plan.ok and plan.soft_cost < 0.1


def test_plan_reads_a_motion_relation_at_its_ends_as_the_learner_does():
    # the learner smooths away a value of a motion relation seen at one key frame only, at the
    # ends too: a start or end that rests on one such frame may be read either way
    from agent.core.planner import NONE, _Checks

    same = Pattern("start_end", "qtc_c1", TL, "=")
    index = {("qtc_c1", TL): 0}
    checks = _Checks([same], index)
    first, second, before, last = (np.array([[v] for v in col]) for col in
                                   ([1, 0, 1, 1], [1, 1, 1, 1], [1, 1, 0, 1], [1, 0, 1, 1]))
    raw = checks.punctual_fail(first, last)[:, 0]
    read = checks.punctual_fail(first, last, second, before)[:, 0]
    assert list(raw) == [False, False, False, False]
    # 0 at the start for one key frame, then 1: the learner may read 0 or 1 as the start
    assert list(read) == [False, True, True, False]
    # a value of state (no previous frame needed) is kept at the ends as it is
    state = _Checks([Pattern("start_end", "qdc", TL, "=")], {("qdc", TL): 0})
    assert not state.punctual_fail(first, last, second, before)[:, 0].any()
    # one key frame of motion only: nothing else to read it as
    none = np.array([[NONE]])
    assert not checks.punctual_fail(np.array([[1]]), np.array([[1]]), none, none)[0, 0]


def test_a_plan_read_as_executed_gathers_speed_settles_and_may_be_sampled_elsewhere():
    from agent.core.planner import Plan
    from agent.perform import executed_points

    frames = np.array([[[0.0, 0.0]], [[0.1, 0.0]], [[0.1, 0.1]]])
    steps = ({"op": "move", "obj": "red", "x": 0.1, "y": 0.0}, {"op": "move", "obj": "red", "x": 0.1, "y": 0.1})
    plan = Plan(steps, frames, True, "complete")
    _, on_time, _ = executed_points(plan)
    _, late, _ = executed_points(plan, 0.5)
    pace = np.linalg.norm(np.diff(on_time[:, 0], axis=0), axis=1)
    full = 0.25 / 30
    assert pace[0] < 0.7 * full and abs(pace[5] - full) < 0.02 * full  # from rest, then at speed
    assert np.any(pace[5:-5] < 0.1 * full)  # at rest on the corner before it slides on
    assert np.max(np.abs(on_time[-1, 0] - (0.1, 0.1))) < 0.005
    assert late[1, 0, 0] < on_time[1, 0, 0]  # sampled half a sample sooner


@pytest.mark.parametrize("lesson", ["around_dragged_1", "around_dragged_2"])
def test_a_dragged_around_performs_keeping_its_change_of_heading(world, lesson):
    # concepts from the web page's dragged lesson (tests/test_web.py: red dragged clockwise round
    # green, "the red block is always moving" wrong, the rest yes), one of which confirms "moves in
    # a different direction at the end than at the start"; performed in the scene that lesson
    # performs in, the executed action used to end heading the way it began (the plan's last
    # slides each turned just off that way, and the learner read them together)
    import json
    from pathlib import Path

    from agent.app import CHAT_SCENE
    from agent.core.concepts import Concept
    from agent.session import rearranged
    from sim.scene import scene_from_json

    concept = Concept.from_json(json.loads((Path(__file__).parent / "data" / f"{lesson}.json").read_text()))
    turn = Pattern("start_end", "move_dir", ("theme",), "!=")
    assert turn in concept.confirmed
    scene = rearranged(scene_from_json(dict(CHAT_SCENE)), np.random.default_rng(0))
    # a generous budget: what is tested is what the plan keeps once executed, not the search's speed
    result = perform(concept, scene, {"theme": "red", "landmark": "green"}, world, np.random.default_rng(0),
                     time_budget_s=6.0, wait_cap_s=60.0)
    assert result.ok, result.message
    assert not result.plan.fragile


def test_a_start_nearer_than_the_demonstration_began_measures_the_change_by_distance(world):
    # "around" learned from a real demo (SlideAround:Session2:0, bench/perform.py's truthful
    # lesson) that began 3.8 blocks off ("far") and ended 2.9 off ("close"), with "always close"
    # confirmed: every start it may take is already "close", and from there one class nearer is
    # "adjacent", which turned blocks cannot reach. It used to refuse every start ("I found no
    # place to begin it"); the distance the demonstration went (3/4 of it) is the measure instead.
    import json
    from pathlib import Path

    from agent.core.concepts import Concept
    from sim.scene import task_scene

    concept = Concept.from_json(json.loads((Path(__file__).parent / "data" / "around_far_start.json").read_text()))
    assert Pattern("always", "qdc", ("theme", "landmark"), "<=", "close") in concept.confirmed
    rng = np.random.default_rng(5004)
    scene, a, b = task_scene(rng)
    planner = Planner(concept)
    assert planner.start_ok(world2d(scene), {"theme": a, "landmark": b})  # it cannot begin as it stands
    result = perform(concept, scene, {"theme": a, "landmark": b}, world, rng, wait_cap_s=60.0)
    assert result.ok, result.message
    assert result.setup_steps


def test_confirmed_never_nearer_holds_of_the_distance_not_only_of_its_class(world):
    # "away" learned from a real demo (SlideAway:Session2:1, bench/perform.py's truthful lesson)
    # with "never comes nearer" confirmed (step qdc <=) and "turns" preferred: its plan turned and
    # wobbled out, came back 0.4-0.6 block within the class "far", and the agent said done while
    # anyone watching saw it come back nearer (bench/perform.py held-out seeds 106002, 106004)
    import json
    from pathlib import Path

    from agent.core.concepts import Concept
    from sim.scene import task_scene

    concept = Concept.from_json(json.loads((Path(__file__).parent / "data" / "away_turning.json").read_text()))
    assert Pattern("step", "qdc", ("theme", "landmark"), "<=") in concept.confirmed
    for seed in (106002, 106004):
        rng = np.random.default_rng(seed)
        scene, a, b = task_scene(rng)
        result = perform(concept, scene, {"theme": a, "landmark": b}, world, rng, wait_cap_s=60.0)
        assert result.ok, result.message
        ex = result.execution
        ia, ib = ex.objects.index(a), ex.objects.index(b)
        d = np.linalg.norm(ex.pos[:, ia] - ex.pos[:, ib], axis=1) / scene.block_size
        assert np.max(np.maximum.accumulate(d) - d) < 0.25, seed


def test_comes_back_finds_an_executed_never_nearer_distance_that_went_back():
    # perform checks the executed trajectory for what the plan keeps beyond the learner's classes
    # (planner.comes_back): a "never nearer" that came back half a block is not called done
    import json
    from pathlib import Path

    from agent.core.concepts import Concept

    concept = Concept.from_json(json.loads((Path(__file__).parent / "data" / "away_turning.json").read_text()))
    planner = Planner(concept)
    d = np.concatenate([np.linspace(2.0, 5.0, 30), np.linspace(5.0, 4.4, 10)])  # out, then half a block back
    pos = np.zeros((40, 2, 2))
    pos[:, 0, 0] = d * 0.05
    binding = {"theme": "red", "landmark": "green"}
    back = planner.comes_back(pos, ("red", "green"), binding, 0.2, 0.05)
    assert back == [Pattern("step", "qdc", ("theme", "landmark"), "<=")]
    pos[30:, 0, 0] = 5.0 * 0.05
    assert planner.comes_back(pos, ("red", "green"), binding, 0.2, 0.05) == []


def _data_concept(name):
    """A concept kept from a failing run (tests/data/NAME.json)."""
    import json
    from pathlib import Path

    from agent.core.concepts import Concept

    return Concept.from_json(json.loads((Path(__file__).parent / "data" / f"{name}.json").read_text()))


def _performed_in_task_scene(concept, seed, world):
    """perform in bench/perform.py's scene of `seed`: (result, execution, theme index, landmark index)."""
    from sim.scene import task_scene

    rng = np.random.default_rng(seed)
    scene, a, b = task_scene(rng)
    result = perform(concept, scene, {"theme": a, "landmark": b}, world, rng, wait_cap_s=60.0)
    assert result.ok, result.message
    ex = result.execution
    return result, ex, ex.objects.index(a), ex.objects.index(b)


def test_a_confirmed_same_at_both_ends_prefers_the_values_the_demonstration_showed(world):
    # "around" learned from a real demo (SlideAround:Session2:1, bench/perform.py's truthful
    # lesson) confirming "doing the same at the end as at the start" (start_end qtc_c1 =): its
    # plans began by coming in and ended coming in, which keeps it as planned, while the executed
    # slides were read as keeping the distance at the end, so every start was refused (fresh seed
    # 206007). What the demonstration did at both ends (keeping its distance) is now a preference.
    concept = _data_concept("around_same_at_both_ends")
    same = Pattern("start_end", "qtc_c1", ("theme", "landmark"), "=")
    assert same in concept.confirmed
    planner = Planner(concept)
    prefs = planner._end_values(planner.hard_)
    assert {(p.template, p.feature) for p in prefs} >= {("initial", "qtc_c1"), ("final", "qtc_c1")}
    assert not any(p.feature in ("cardir", "move_dir") for p in prefs)  # they turn with the table
    _, ex, ia, ib = _performed_in_task_scene(concept, 206007, world)
    rel = ex.pos[:, ia] - ex.pos[:, ib]
    sweep = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
    assert abs(sweep[-1] - sweep[0]) >= 1.1 * np.pi


def test_a_pass_from_beside_the_landmark_ends_where_the_demonstration_did(world):
    # "past" learned from a real demo (SlidePast:Session1:1, bench/perform.py's truthful lesson)
    # that confirms four patterns only; from a start 1.8 blocks from the landmark the plan, a
    # copy of the demonstration's shape ending within half a start distance of its end, went by
    # the landmark too early (0.18 of its way) and the agent said done (tuning seed 1004)
    concept = _data_concept("past_beside_start")
    assert len(concept.confirmed) == 4
    _, ex, ia, ib = _performed_in_task_scene(concept, 1004, world)
    s, e, l_ = ex.pos[0, ia], ex.pos[-1, ia], ex.pos[0, ib]
    v = e - s
    along = float(np.dot(l_ - s, v)) / float(np.dot(v, v))
    assert 0.2 <= along <= 0.8  # the landmark lies alongside the way (bench's checker), not at its start


def test_a_preference_no_plan_from_the_start_can_keep_costs_nothing():
    # the same "past": 'ends far' is preferred (the demonstration ended so), 'as far at the end as
    # at the start' is confirmed; from a start 'close' no plan keeps both, so the preference ranks
    # nothing and does not keep the search polishing
    from sim.scene import task_scene

    concept = _data_concept("past_beside_start")
    planner = Planner(concept)
    far = Pattern("final", "qdc", ("theme", "landmark"), "=", "far")
    assert far in planner.soft_
    from agent.core.planner import ALONG_SLACK

    scene, a, b = task_scene(np.random.default_rng(1004))
    w = world2d(scene)
    plan = planner.plan(w, {"theme": a, "landmark": b}, np.random.default_rng(0))
    # what it costs to come abeam of the landmark elsewhere along the way than the demonstration
    # did (planner.ALONG_SLACK) is the plan's own departure, not the preference's
    ia, ib = w.objects.index(a), w.objects.index(b)
    s, e, l_ = plan.frames[0, ia], plan.frames[-1, ia], plan.frames[0, ib]
    x = (l_ - s) / np.linalg.norm(l_ - s)
    local = np.array([(e - s) @ x, (e - s) @ np.array([-x[1], x[0]])]) / np.linalg.norm(l_ - s)
    shown = planner.end_[0] / (planner.end_ @ planner.end_)
    abeam = 0.5 * min(abs(local[0] / (local @ local) - shown) / ALONG_SLACK, 2.0)
    assert plan.ok and plan.soft_cost - abeam < 0.5, (plan.soft_cost, abeam)


def test_a_block_about_as_far_from_the_landmark_as_the_mover_is_on_the_way_round():
    # perform tries the scene with such a block cleared before the scene as it is, for a concept
    # that goes round (as it is, plans bent past the block and stopped short: tuning around 0/0,
    # 1004, 1006, 2003, 3003, 5003); a concept that does not go round is never asked to
    concept = _data_concept("around_far_start")
    planner = Planner(concept)
    assert planner.round_
    binding = {"theme": "red", "landmark": "green"}
    world = World2D(objects=("red", "green", "blue"), pos=np.array([[0.15, 0.0], [0.0, 0.0], [-0.02, 0.16]]))
    assert planner.on_the_way_round(world, binding, ["blue"])
    world = World2D(objects=("red", "green", "blue"), pos=np.array([[0.15, 0.0], [0.0, 0.0], [0.0, 0.06]]))
    assert not planner.on_the_way_round(world, binding, ["blue"])  # beside the landmark: inside the way round
    away = _data_concept("away_turning")
    assert not Planner(away).on_the_way_round(world.moved("blue", -0.02, 0.16), binding, ["blue"])


def test_a_change_of_side_asked_for_must_not_end_on_the_edge_of_a_side():
    # "ends on a different side" confirmed (start_end cardir !=): a plan that ended a hair inside
    # the next side passed its check and, executed, read as the side it began on (tuning around
    # 1000); an end within planner.EDGE_MARGIN of the edge between two sides is not clear
    concept = _data_concept("around_far_start")
    planner = Planner(concept)
    assert planner.edge_keys_
    world = World2D(objects=("red", "green"), pos=np.array([[0.15, 0.0], [0.0, 0.0]]))
    ctx = planner._context(world, {"theme": "red", "landmark": "green"})
    r = 0.13
    poses = np.array([[r, 0.0], [r * math.cos(math.radians(22.5)), r * math.sin(math.radians(22.5))],
                      [r * math.cos(math.radians(24.0)), r * math.sin(math.radians(24.0))],
                      [r * math.cos(math.radians(45.0)), r * math.sin(math.radians(45.0))]])
    edge = planner._on_edge(ctx, poses, np.zeros(4))
    assert edge.tolist() == [False, True, True, False]


def test_a_preferred_never_farther_the_demonstration_kept_as_a_distance_is_kept_as_one(world):
    # "toward" learned from a real demo (SlideToward:Session1:1, bench/perform.py's truthful
    # lesson): 'never farther' (step qdc >=) is only preferred, and the plans came in, then went
    # back out by half a block and in again inside the class 'close' (more key frames made what
    # the plan broke of the other preferences a smaller fraction) and the agent said done while
    # anyone watching saw it go away again (tuning seeds 1000-1007, all eight). The demonstration
    # never went back by a key step, so the preference is now read as a distance.
    concept = _data_concept("toward_wobble")
    never_farther = Pattern("step", "qdc", ("theme", "landmark"), ">=")
    assert never_farther in concept.preferred and never_farther not in concept.confirmed
    planner = Planner(concept)
    assert [planner.softc_.dur_patterns[i] for _, _, i in planner.soft_monotone_] == [never_farther]
    for seed in (1000, 1004):
        _, ex, ia, ib = _performed_in_task_scene(concept, seed, world)
        d = np.linalg.norm(ex.pos[:, ia] - ex.pos[:, ib], axis=1) / 0.05
        assert np.max(d - np.minimum.accumulate(d)) < 0.25, seed  # bench/perform.py's check_toward
    # a preferred 'never nearer' the demonstration broke by the whole way in cannot hold beside the
    # confirmed 'ends nearer': it does not steer at all (nor as a distance)
    never_nearer = Pattern("step", "qdc", ("theme", "landmark"), "<=")
    assert never_nearer in planner.contradicted_ and never_nearer not in planner.soft_


def test_a_block_right_beside_the_landmark_is_cleared_too():
    # a block a fifth of a block from the landmark: every slide out of the way began nearer it than
    # the gap a clearing slide keeps, so it stayed, and no way round the two was found in the
    # whole budget ("around" SlideAround:Session2:0, tuning seed 5002); it may part from it
    concept = _data_concept("around_far_start")
    planner = Planner(concept)
    binding = {"theme": "red", "landmark": "green"}
    world = World2D(objects=("red", "green", "blue"), pos=np.array([[-0.3, 0.0], [0.0, 0.0], [0.06, 0.0]]))
    moves = planner.clearing(world, binding)
    assert [m[0] for m in moves] == ["blue"]
    _, x, y = moves[0]
    assert math.hypot(x, y) > 4 * 0.05  # well beyond where the mover goes round


def test_a_complete_plan_the_caller_refuses_is_no_end_of_the_search():
    # perform's check reads a complete plan as the learner will read it executed; a plan it refused
    # ended the search from that start, and the next start began from nothing ("around" refused
    # with plans the planner called complete in every start, fresh2 seed 306007): the search
    # goes on from the same start for a plan the check accepts
    from agent.core import planner as planner_mod

    concept = _straight_concept((0.07, 0.0), confirm_finals=False)
    planner = Planner(concept)
    world = World2D(objects=("red", "green"), pos=np.array([[-0.3, 0.1], [0.0, 0.0]]))
    binding = {"theme": "red", "landmark": "green"}
    offered = []

    def all_but_first(plan):
        offered.append(plan)
        return len(offered) > 1

    plan = planner.plan(world, binding, np.random.default_rng(1), accept=all_but_first)
    assert plan.ok and len(offered) >= 2
    assert any(p.steps == plan.steps for p in offered[1:])  # what is returned is what was accepted
    assert plan.steps != offered[0].steps
    refused = []
    plan = planner.plan(world, binding, np.random.default_rng(1), accept=lambda p: refused.append(p) and False)
    # none accepted: the best of those refused, as without a check (perform says why it did not act)
    assert len(refused) == planner_mod.MAX_REFUSED and plan.ok and plan.reason == "complete"


def test_a_typed_around_from_far_away_goes_in_and_round(make_session, store, world):
    """A typed lesson (the red block from 8 blocks away to the west, south and east of the blue
    one) confirms 'ends within 3 blocks' and 'ends closer than it started'; its preferences that
    the distance keeps its class step by step cannot hold with those from a start that far away.
    They must not keep the search from going in: before, every row of the beam stayed on the
    class edge 6 blocks out and the search gave up ("no way to do it here so that the red block
    ends up closer ...")."""
    from agent.core.planner import Budget
    from agent.dialogue import State

    s = make_session()
    # (the lesson as it was typed when "it moves to the north of the blue block" came first and was
    # refused, green being in the way: typed moves now go round both blocks, another demonstration)
    _typed_lesson(s, ("move the red block around the blue block", "it moves to the west of the blue block",
                      "now to its south", "now to its east", "done"))
    concept = store.get("around")
    assert concept is not None and s.state is State.IDLE
    confirmed = {(p.template, p.feature, p.op, p.value) for p in concept.confirmed}
    assert ("final", "qdc", "<=", "close") in confirmed and ("start_end", "qdc", ">", None) in confirmed
    # the scene the session rearranged to perform in: red 9 blocks from blue, green near blue's south
    scene = _scene((-0.240, -0.070), (0.138, -0.105), extra=[("blue", (0.128, 0.207))])
    binding = {"theme": "red", "landmark": "blue"}
    plan = Planner(concept).plan(world2d(scene), binding, np.random.default_rng(0), budget=Budget(30.0))
    assert plan.ok and plan.reason == "complete", (plan.reason, plan.failed)
    result = perform(concept, scene, binding, world, np.random.default_rng(0), time_budget_s=30.0, wait_cap_s=120.0)
    assert result.ok, result.message
    pos, objs = result.execution.pos, result.execution.objects
    red, blue = objs.index("red"), objs.index("blue")
    assert np.linalg.norm(pos[-1, red] - pos[-1, blue]) <= 3 * 0.05


def test_preferences_the_confirmed_patterns_rule_out_do_not_steer(make_session, store):
    """The typed past of the chat (the red block to the west of the blue one, then to its east,
    both answers yes): the demonstration kept 'the way it moves toward or away stays the same'
    and 'the distance class stays the same' on most of its key frames, so they came as
    preferences beside the confirmed 'changes in whether it moves toward or away' and 'ends
    closer', which no plan can keep together with them. They steered the search anyway (a plan
    that kept them was cheaper until the end), and "slide the green block past the red block"
    was refused after the search ran out of time. Worked out from the operators, nothing per
    feature: what can hold with the confirmed patterns stays."""
    from agent.core.planner import contradicted, possible
    from agent.core import features as F
    from agent.dialogue import State

    s = make_session()
    _typed_lesson(s, ("move the red block past the blue block", "it moves to the west of the blue block",
                      "now to its east", "done"))
    concept = store.get("past")
    assert concept is not None and s.state is State.IDLE
    assert Pattern("start_end", "qtc_c1", TL, "!=") in concept.confirmed
    assert Pattern("start_end", "qdc", TL, ">") in concept.confirmed
    planner = Planner(concept)
    ruled_out = {Pattern("step", "qtc_c1", TL, "="), Pattern("step", "qdc", TL, "=")}
    assert ruled_out <= set(concept.preferred)
    assert ruled_out <= set(planner.contradicted_) and not ruled_out & set(planner.soft_)
    for p in planner.soft_:  # what stays can hold beside what was confirmed on its feature
        same = [h for h in concept.confirmed if (h.feature, h.roles) == (p.feature, p.roles)]
        assert possible(F.FEATURES[p.feature], same + [p]), p
    # 'never farther' goes with 'ends closer'; 'never nearer' cannot; two start_end ones together
    closer = [Pattern("start_end", "qdc", TL, ">")]
    assert contradicted([Pattern("step", "qdc", TL, ">="), Pattern("step", "qdc", TL, "<="),
                         Pattern("start_end", "qdc", TL, "="), Pattern("final", "qdc", TL, "=", "far")],
                        closer) == [Pattern("step", "qdc", TL, "<="), Pattern("start_end", "qdc", TL, "=")]
    # a preference on a feature nothing confirmed speaks of is never ruled out
    assert contradicted([Pattern("step", "qtc_c3", TL, "=")], closer) == []


def test_a_start_where_the_table_leaves_no_room_to_go_as_far_is_set_up_anew(make_session, store, world):
    """A typed away (the blue block nudged 2 blocks up and 4 to the right, from 7 blocks off the
    green one to 12: 1.6 times as far) asked in a scene where the mover stands 17 blocks off the
    landmark, in a corner of the table: there is room for one block more, and the plan went
    that one block and said done (the goal was capped to the room the table leaves). Such a plan
    is short of the demonstration; from where the demonstration began it goes as far."""
    from agent.dialogue import State

    s = make_session()
    _typed_lesson(s, ("nudge the blue block away from the green block", "move it 2 blocks up",
                      "then 4 blocks to the right", "done"))
    concept = store.get("away_from")
    assert concept is not None and s.state is State.IDLE
    # as far as the table lets it from here is not as far as shown
    result, scene, a, b = _short_here_so_set_up(concept, 7001, 16, world)
    d, _, _, _ = _track(result, a, b, scene.block_size)
    assert d[-1] - d[0] >= 2.0 and d[-1] / d[0] > 1.3, (d[0], d[-1])


def _short_here_so_set_up(concept, seed, farther_than, world):
    """In bench/perform.py's task scene of `seed`, whose mover stands more than `farther_than`
    blocks off the landmark: the plan from the scene as it is is complete but short, and perform
    sets the mover up first and is done. (result, scene, theme id, landmark id)."""
    from sim.scene import task_scene

    rng = np.random.default_rng(seed)
    scene, a, b = task_scene(rng)
    d0 = np.linalg.norm(np.subtract(scene.get(a).position, scene.get(b).position)) / scene.block_size
    assert d0 > farther_than
    binding = {"theme": a, "landmark": b}
    plan = Planner(concept).plan(world2d(scene), binding, np.random.default_rng(0))
    assert plan.ok and plan.short, (plan.ok, plan.reason)
    result = perform(concept, scene, binding, world, rng, time_budget_s=5.0, wait_cap_s=120.0)
    assert result.ok and result.setup is not None, result.message
    return result, scene, a, b


def _typed_concept(make_session, store, lines):
    """The one concept a typed lesson (yes to every question) taught."""
    from agent.dialogue import State

    s = make_session()
    _typed_lesson(s, lines)
    assert s.state is State.IDLE and len(store.names()) == 1, (s.state, store.names())
    return store.get(store.names()[0])


def _track(result, a, b, block):
    """Distances (blocks) and the unwrapped bearing of `a` round `b` over the executed action."""
    ex = result.execution
    ia, ib = ex.objects.index(a), ex.objects.index(b)
    rel = ex.pos[:, ia] - ex.pos[:, ib]
    return np.linalg.norm(rel, axis=1) / block, np.unwrap(np.arctan2(rel[:, 1], rel[:, 0])), ex.pos[:, ia], ex.pos[0, ib]


def test_a_typed_step_straight_out_is_performed_as_getting_that_much_farther(make_session, store, world):
    """A typed away: 3 blocks straight down from 8.5 blocks off the blue block, to 10.8 (1.27
    times as far: under the 1.3 at which the distance the demonstration gained was a goal). Asked
    with the mover 4.5 blocks off, the plan had no distance to reach and said done after gaining
    1.4 blocks; most of the way the demonstration went was getting farther, so that is the goal."""
    from sim.scene import task_scene

    concept = _typed_concept(make_session, store, ("push the red block away from the blue block",
                                                   "move it 3 blocks down", "done"))
    rng = np.random.default_rng(12000)
    scene, a, b = task_scene(rng)
    result = perform(concept, scene, {"theme": a, "landmark": b}, world, rng, time_budget_s=5.0, wait_cap_s=120.0)
    assert result.ok, result.message
    d, _, _, _ = _track(result, a, b, scene.block_size)
    assert d[-1] - d[0] >= 2.0, (d[0], d[-1])
    assert np.all(np.diff(d) > -0.15), "it never comes nearer on the way"


def test_every_start_proposed_for_next_to_is_one_the_planner_begins_from(make_session, store, world):
    """A typed next-to ("put the green block next to the red block", 2 blocks off it) asked in a
    crowded scene (task_scene seed 18001: the landmark turned, with two blocks beside it, the mover
    11 blocks off): every start `starts` proposed came straight in to the landmark at a bearing
    where the two turned squares touch farther apart than 'right next to' allows, and plan()
    refused each ("start"); the agent moved nothing. Proposals are now read as plan() reads them,
    and include the bearings straight off the landmark's faces."""
    from agent.core.planner import Budget
    from agent.perform import _moved
    from sim.scene import task_scene

    concept = _typed_concept(make_session, store, ("put the green block next to the red block",
                                                   "move it next to the red block", "done"))
    rng = np.random.default_rng(18001)
    scene, a, b = task_scene(rng)
    binding = {"theme": a, "landmark": b}
    planner = Planner(concept)
    proposed = planner.starts(world2d(scene), binding)
    assert proposed
    for x, y, yaw, _ in proposed:
        plan = planner.plan(world2d(_moved(scene, a, x, y, yaw)), binding, np.random.default_rng(0), budget=Budget(0.0))
        assert plan.reason != "start", (x, y, yaw)
    result = perform(concept, scene, binding, world, rng, time_budget_s=5.0, wait_cap_s=120.0)
    assert result.ok, result.message
    d, _, _, _ = _track(result, a, b, scene.block_size)
    assert d[-1] <= 1.2, d[-1]


def test_a_typed_pass_ends_on_the_side_it_went_round_by(make_session, store, world):
    """A typed past: 2 blocks to the right then 6 up from 2 blocks south of the green block (153
    degrees round it). Performed from the same start, the plan ended as near the demonstration's
    end, read with left and right alike, by going on round the far side: 190 degrees, round the
    landmark rather than past it. The end is read on the side the plan went round by."""
    from sim.scene import task_scene

    concept = _typed_concept(make_session, store, ("slide the red block past the green block",
                                                   "move it 2 blocks to the right", "now 6 blocks up", "done"))
    rng = np.random.default_rng(17000)
    scene, a, b = task_scene(rng)
    result = perform(concept, scene, {"theme": a, "landmark": b}, world, rng, time_budget_s=5.0, wait_cap_s=120.0)
    assert result.ok, result.message
    d, ang, mover, landmark = _track(result, a, b, scene.block_size)
    assert math.pi / 2 < abs(ang[-1] - ang[0]) < math.pi, np.degrees(ang[-1] - ang[0])
    v = mover[-1] - mover[0]
    along = float(np.dot(landmark - mover[0], v)) / float(np.dot(v, v))
    assert 0.1 < along < 0.6, along  # the landmark lies alongside the way, nearer its start (theirs: 0.3)


def test_a_pass_that_must_end_near_is_begun_where_the_demonstration_began(make_session, store, world):
    """A typed past: 8 blocks to the right from 7.2 blocks off the blue block, passing it 4 blocks
    off and ending 4.5 off, with 'ends within 6 blocks' confirmed. Asked from 19 blocks off, the
    plan came in to within 6 blocks and ended abeam of the landmark (the pass seen from 2.7 times
    as far must go round farther than the demonstration did, which the turn cap rules out): such a
    start cannot keep the demonstration's shape (a plan from it is short), and the mover is put where
    it began."""
    concept = _typed_concept(make_session, store, ("move the green block past the blue block",
                                                   "move it 8 blocks to the right", "done"))
    concept = replace(concept, confirmed=concept.confirmed + (Pattern("final", "qdc", TL, "<=", "far"),))
    result, scene, a, b = _short_here_so_set_up(concept, 19013, 19, world)
    d, ang, mover, landmark = _track(result, a, b, scene.block_size)
    assert d[0] < 10 and d[-1] <= 6.0, (d[0], d[-1])
    v = mover[-1] - mover[0]
    along = float(np.dot(landmark - mover[0], v)) / float(np.dot(v, v))
    assert along < 0.8, along  # it went on past the landmark, not only up to it


def test_an_around_that_went_most_of_the_way_round_is_not_held_to_a_signed_end():
    # Reading where the plan ends on the side it went round by (Planner._end_side) is for passes
    # that went less than half-way round: "around" learned from a real demo (SlideAround:Session1:4,
    # 324 degrees round; bench/perform.py's truthful lesson) is not held to it, "past" learned from
    # SlidePast:Session1:1 (75 degrees) is. Held to it, the around of bench/perform.py's tuning scene
    # 4000 ended as planned and its execution did not quite match "doing the same at the end as at
    # the start". The performance itself is bench/perform.py's to count: that scene stays borderline
    # (the chord mismatch, reported open), so a unit test of it failed one run in several.
    from agent import realdata
    from agent.teacher import TruthfulTeacher
    from agent.core.learner import teach

    def planner_of(selector):
        action = selector.split(":")[0]
        mine = realdata.select(realdata.load(), action)
        shown = next(d for d in mine if d.selector == selector)
        lesson = start_lesson([shown.demo], ("theme", "landmark"))
        teach(lesson, TruthfulTeacher.from_demos([d.demo for d in mine if d is not shown], ("theme", "landmark")).all)
        return Planner(finish(lesson, action))

    around = planner_of("SlideAround:Session1:4")
    assert around.sweep_ > math.pi and not around._end_side()
    past = planner_of("SlidePast:Session1:1")
    assert 0.5 < past.sweep_ < math.pi and past._end_side()


def _away_from_touching():
    """Away shown from right next to the landmark (1.16 blocks) out to 'far' (5.2), every
    pattern confirmed (the yes-teacher): 'always no farther than far' among them."""
    from agent.core.learner import teach

    demo = synthetic.straight(start=(0.055, 0.0), end=(0.26, 0.0), n_frames=60, noise=0.0005,
                              rng=np.random.default_rng(1))
    lesson = start_lesson([demo], TL)
    teach(lesson, lambda ps: True)
    concept = finish(lesson, "away")
    assert Pattern("always", "qdc", TL, "<=", "far") in concept.confirmed
    return concept


def test_an_away_begun_a_class_out_from_where_it_was_shown_goes_as_far_as_the_concept_allows(world):
    """The demonstration went two distance classes out (right next to -> far). From a start one
    class out ('close', 1.3 blocks), two more would be 'very far', which the confirmed 'always
    within 6 blocks' rules out: the plan asked for it anyway and every start was 'blocked' (the
    lead's repro: 0 of 5 task scenes). As much of the change as the confirmed patterns leave is
    the target, so from 'close' it ends 'far'."""
    from sim.scene import task_scene

    concept = _away_from_touching()
    planner = Planner(concept)
    world2 = World2D(objects=("red", "green"), pos=np.array([[0.065, 0.0], [0.0, 0.0]]))
    plan = planner.plan(world2, {"theme": "red", "landmark": "green"}, np.random.default_rng(0))
    assert plan.ok and plan.reason == "complete", plan.reason
    d = np.linalg.norm(plan.frames[:, 0] - plan.frames[:, 1], axis=1) / 0.05
    assert 3.0 < d[-1] < 6.0, d[-1]
    for k in range(3):
        rng = np.random.default_rng(300 + k)
        scene, a, b = task_scene(rng)
        result = perform(concept, scene, {"theme": a, "landmark": b}, world, rng, wait_cap_s=60.0)
        assert result.ok, (k, result.message)
        d, _, _, _ = _track(result, a, b, scene.block_size)
        assert d[0] < 3.0 and 3.0 < d[-1] < 6.0 and d[-1] - d[0] >= 2.0, (k, d[0], d[-1])


def test_a_start_right_next_to_a_turned_landmark_is_reached_turned_first(make_session, store, world):
    """A typed away that begins 'next to the green block' confirms 'right next to it at the
    start'. Squared up with the landmark, the mover cannot turn once it is there (a square reaches
    out to half its diagonal while it turns), and unturned it cannot come that near: no start was
    proposed, and the agent moved nothing in every task scene with the blocks turned (bench/
    typed_setup.py away, 0 of 4). The mover now turns where it stands and slides in turned."""
    from sim.scene import task_scene

    concept = _typed_concept(make_session, store, ("shove the red block away from the green block",
                                                   "it starts next to the green block", "push it 4 blocks down",
                                                   "done"))
    assert Pattern("initial", "qdc", TL, "=", "adjacent") in concept.confirmed
    for seed in (204000, 205001):
        rng = np.random.default_rng(seed)
        scene, a, b = task_scene(rng)
        binding = {"theme": a, "landmark": b}
        result = perform(concept, scene, binding, world, rng, time_budget_s=5.0, wait_cap_s=120.0)
        assert result.ok and result.setup is not None, (seed, result.message)
        turned = [st for st in result.setup_steps if st["op"] == "rotate" and st["obj"] == a]
        assert turned, result.setup_steps
        d, _, _, _ = _track(result, a, b, scene.block_size)
        assert d[0] < 1.2 and d[-1] - d[0] >= 3.0, (seed, d[0], d[-1])


def test_a_pass_begun_where_it_cannot_end_as_shown_is_begun_where_it_was_shown(make_session, store, world):
    """A typed past: 8 blocks to the right from 7.2 blocks off the blue block ('very far'), ending
    4.5 off ('far'), with 'ends closer than it started' confirmed (the yes-teacher). Asked with the
    mover 5.7 blocks off ('far', task scene 19103), it must end 'close' or nearer: the plan hugged
    the landmark and ended abeam of it (along 0.85; the checker wants at most 0.8). From a start
    where a relation can no longer end as the demonstration ended it, a plan is short, and the
    mover is first put where it can (as far off as the demonstration began)."""
    concept = _typed_concept(make_session, store, ("move the green block past the blue block",
                                                   "move it 8 blocks to the right", "done"))
    assert Pattern("start_end", "qdc", TL, ">") in concept.confirmed
    result, scene, a, b = _short_here_so_set_up(concept, 19103, 5, world)
    d, _, _, _ = _track(result, a, b, scene.block_size)
    assert d[0] > 6.0 and d[-1] <= 6.0, (d[0], d[-1])


def _around_of_session1_4():
    """'around' learned from SlideAround:Session1:4 with bench/perform.py's truthful lesson
    (confirmed: the landmark stays put, keeps going round the same way, doing the same at the
    end as at the start, moving another way at the end, ends within 3 blocks)."""
    from agent import realdata
    from agent.core.learner import teach
    from agent.teacher import TruthfulTeacher

    mine = realdata.select(realdata.load(), "SlideAround")
    shown = next(d for d in mine if d.selector == "SlideAround:Session1:4")
    lesson = start_lesson([shown.demo], TL)
    teach(lesson, TruthfulTeacher.from_demos([d.demo for d in mine if d is not shown], TL).all)
    return finish(lesson, "SlideAround")


# Two plans the search found for that concept in bench/perform.py's tuning scene 4000, from the
# start its setup puts the mover at: the mover's waypoints after (-0.28626, 0.14612).
_CHORD_PLANS = {
    "ends as it began only on its corners": [(-0.272718, 0.255283), (-0.430168, 0.304626), (-0.508108, 0.191349),
                                             (-0.466603, 0.12005), (-0.358243, 0.138973)],
    "ends as it began however it is read": [(-0.269858, 0.226973), (-0.413365, 0.308402), (-0.510848, 0.25744),
                                            (-0.485861, 0.12223), (-0.349602, 0.140664)],
}


@pytest.mark.parametrize("which", sorted(_CHORD_PLANS))
def test_a_plan_is_checked_as_the_executor_slides_and_records_it(world, which):
    """The chord mismatch: the first plan's 6 corners read "keeping its distance" over its first
    and its last slide (start_end qtc_c1 =, confirmed), and so did the plan read as slid at an
    even speed from corner to corner. Executed, the block gathers speed from rest, settles at each
    corner, and the recorder's samples fall elsewhere: the learner's key frames of what was done
    read "coming nearer" over the last slide, and the agent said "I did it, but it does not quite
    match ... doing the same at the end as at the start" (1 run in 6-10 of that scene at a 1 s
    budget). The plan is now checked as the executor will slide and record it
    (perform.executed_points): what that reading says is what the execution's reading says, for
    this plan (refused before acting) and for the other (accepted), and sample for sample the
    recording is the execution's within a twentieth of a block."""
    from agent.core.planner import Plan
    from agent.perform import executed_points, own_check, plan_check
    from sim.executor import execute
    from sim.scene import task_scene

    concept = _around_of_session1_4()
    rng = np.random.default_rng(4000)
    scene, a, b = task_scene(rng)
    # where its setup put the blocks: two out of the way, the mover where it could begin
    for obj, x, y in (("white", -0.31034134998507323, -0.1052076339868504),
                      ("purple", -0.40046607495483527, -0.1213141382510346), (a, -0.2862603789746412, 0.14611970122751441)):
        scene = scene.with_objects(o.moved(x, y) if o.id == obj else o for o in scene.objects)
    assert (a, b) == ("magenta", "blue")
    binding = {"theme": a, "landmark": b}
    ia = scene.ids.index(a)
    start = np.array([o.position[:2] for o in scene.objects])
    frames = [start]
    for x, y in _CHORD_PLANS[which]:
        nxt = frames[-1].copy()
        nxt[ia] = (x, y)
        frames.append(nxt)
    frames = np.asarray(frames)
    yaws = np.repeat(np.array([[o.yaw for o in scene.objects]]), len(frames), axis=0)
    steps = tuple({"op": "move", "obj": a, "x": x, "y": y} for x, y in _CHORD_PLANS[which])
    plan = Plan(steps, frames, True, "complete", yaws=yaws)
    world.reset(scene)
    ex = execute(world, list(steps))
    assert ex.is_ok
    executed = own_check(concept, ex.to_demonstration(binding)).is_instance
    assert executed == (which == "ends as it began however it is read")  # real pybullet, the premise
    assert plan_check(concept, plan, scene, binding, phases=(0.0,)).is_instance == executed
    if not executed:
        assert "start_end qtc_c1(theme,landmark) =" in [p.key for p in plan_check(concept, plan, scene, binding).failed]
    _, pos, _ = executed_points(plan)
    assert pos.shape[0] == ex.n_frames
    assert np.max(np.linalg.norm(pos[:, ia] - ex.pos[:, ia], axis=1)) < 0.05 * scene.block_size


def test_a_refusal_before_any_search_says_it_could_not_begin_there_not_what_no_plan_kept():
    """A plan whose reason is "start" was never searched: its patterns are why the action cannot
    begin where the mover stands. It used to be said as what no plan could keep ("I found no way
    to do it here so that the red block is always within 6 blocks of the green block"), when the
    trouble was that no other place to begin was found (or none in time); and a search that ran
    out of time before planning anything said it "found no place to begin"."""
    from agent.core.planner import Plan
    from agent.perform import _no_plan_message

    binding = {"theme": "red", "landmark": "green"}
    start = Plan((), np.zeros((1, 2, 2)), False, "start", failed=(Pattern("always", "qdc", TL, "<=", "far"),))
    for timed_out, elsewhere in ((False, "found no other place I could put the red block where it could begin"),
                                 (True, "did not find in time another place where it could begin")):
        said = _no_plan_message(start, binding, timed_out, 2.0)
        assert "so that" not in said and "cannot begin where the red block is" in said, said
        assert "the green block" in said and elsewhere in said, said
        assert not NOTATION.search(said), said
    said = _no_plan_message(None, binding, True, 2.0)
    assert "did not find in time" in said and "found no place" not in said, said
    # a search that did run and found nothing keeping a pattern still says so
    blocked = replace(start, reason="blocked")
    assert "I found no way to do it here so that" in _no_plan_message(blocked, binding, False, 1.0)


def test_a_plan_is_held_to_the_thresholds_as_they_are_and_the_margin_left_to_the_execution(world):
    """'past' typed from 3 blocks south of the landmark (bench/typed.py lesson 36, the yes-teacher;
    tests/data/past_typed_from_south.json) confirms 'moves another way relative to it at the end
    than at the start' (start_end qtc_c1 !=). Asked of the red and the green block in the chat's
    scene (held-out seed 136000), the search found this plan: read as the executor will record it,
    the pattern held only with the features' thresholds read 5% off (the recogniser's margin, which
    is there for a person's noisy hand). Executed, it held at none of them: "I did it, but it does
    not quite match". A plan is now held to the thresholds as they are."""
    from agent.core.planner import Plan
    from agent.perform import own_check, plan_check
    from sim.executor import execute

    concept = _data_concept("past_typed_from_south")
    binding = {"theme": "red", "landmark": "green"}
    # the chat's scene with the red block where its setup put it
    scene = _scene((-0.09642878928902929, 0.15236644469116556), (0.03385404421572158, 0.22690766344946983),
                   extra=[("blue", (0.3314173025185704, 0.0664288080268352))])
    way = [(-0.13233817439991466, 0.25634007625685695), (-0.12305550255735193, 0.4210787541787807),
           (0.04193437167634262, 0.4229067039455052), (0.14829587950479506, 0.33576612985709314),
           (0.1655222191842608, 0.35720215610375705), (0.17684645174584784, 0.36920264596422075)]
    frames = [np.array([o.position[:2] for o in scene.objects])]
    for x, y in way:
        frames.append(frames[-1].copy())
        frames[-1][0] = (x, y)
    steps = tuple({"op": "move", "obj": "red", "x": x, "y": y} for x, y in way)
    plan = Plan(steps, np.asarray(frames), True, "complete", yaws=np.zeros((len(frames), 3)))
    world.reset(scene)
    ex = execute(world, list(steps))
    assert ex.is_ok
    executed = own_check(concept, ex.to_demonstration(binding))
    assert not executed.is_instance  # real pybullet, the premise
    assert "start_end qtc_c1(theme,landmark) !=" in [p.key for p in executed.failed]
    checked = plan_check(concept, plan, scene, binding, phases=(0.0,))
    assert not checked.is_instance
    assert "start_end qtc_c1(theme,landmark) !=" in [p.key for p in checked.failed]


def _truthful_concept(selector):
    """The concept bench/perform.py's truthful lesson gives from one real demonstration."""
    from agent import realdata
    from agent.core.learner import teach
    from agent.teacher import TruthfulTeacher

    action = selector.split(":")[0]
    mine = realdata.select(realdata.load(), action)
    shown = next(d for d in mine if d.selector == selector)
    lesson = start_lesson([shown.demo], TL)
    teach(lesson, TruthfulTeacher.from_demos([d.demo for d in mine if d is not shown], TL).all, group=True)
    return finish(lesson, action), shown


def test_an_away_from_nearer_than_it_was_shown_gains_at_least_as_much_as_the_demonstration(world):
    """'away' learned from SlideAway:Session2:1 (2.4 -> 4.6 blocks, 29 degrees round). From a start
    1.9 blocks off the plan kept the demonstration's ratio and ended 3.8 off: a gain of 1.9 blocks,
    less than any real away recording gained (2.1-6.1, the most from the nearest starts), and the
    agent said done (bench/perform.py held out seed 106004, fresh2 306005). It gains at least what
    the demonstration gained as well as the ratio."""
    from sim.scene import task_scene

    concept, shown = _truthful_concept("SlideAway:Session2:1")
    p, block = shown.demo.pos, shown.demo.block_size
    shown_d = np.linalg.norm(p[:, 0] - p[:, 1], axis=1) / block
    gained = shown_d[-1] - shown_d[0]
    assert 2.0 < gained < shown_d[0] and shown_d[-1] / shown_d[0] < 2.0  # the premise
    planner = Planner(concept)
    for d0 in (1.4, 1.9):
        world2 = World2D(objects=("red", "green"), pos=np.array([[0.0, d0 * 0.05], [0.0, 0.0]]))
        plan = planner.plan(world2, {"theme": "red", "landmark": "green"}, np.random.default_rng(0))
        assert plan.ok and plan.reason == "complete", (d0, plan.reason)
        d = np.linalg.norm(plan.frames[:, 0] - plan.frames[:, 1], axis=1) / 0.05
        assert d[-1] - d[0] >= 0.95 * gained, (d0, d[-1])
    rng = np.random.default_rng(106004)
    scene, a, b = task_scene(rng)
    result = perform(concept, scene, {"theme": a, "landmark": b}, world, rng, wait_cap_s=60.0)
    assert result.ok, result.message
    d, _, _, _ = _track(result, a, b, scene.block_size)
    assert d[0] < 2.0 and d[-1] - d[0] >= 2.0, (d[0], d[-1])


# The plan the search found for 'around' from SlideAround:Session2:1 in bench/perform.py's fresh2
# scene 306001 (the mover 9.8 blocks off), from where its setup put the grey block.
_FAR_AROUND_START = (-0.07380711615955203, 0.04303698378974247)
_FAR_AROUND_PLAN = [(-0.06105316732534849, 0.0186733471741935), (-0.050127696472981036, -0.006563215322590195),
                    (0.05309998143103828, -0.09739435818969304), (0.14941869031799937, 0.036574691662684594),
                    (0.2523235900475919, 0.1655536884475973), (0.1373036218536689, 0.2838558731977909),
                    (-0.011173103265551286, 0.35582574257290883), (-0.030876232511817755, 0.3750100251475823),
                    (-0.07807635033843213, 0.4032438502011191), (-0.10522629679069813, 0.26845093344493676),
                    (-0.16021529819636182, 0.26955080816867416)]
"""Full precision: rounded to a micrometre, the reading as planned at the executor's own sampling
already reads the end otherwise (its key frames fall a sample elsewhere) - the plan is that fragile."""


def test_a_plan_must_keep_its_ends_however_the_key_frames_fall_on_the_execution(world):
    """The around shown in SlideAround:Session2:1 confirms 'doing the same at the end as at the
    start' (start_end qtc_c1 =). From 9.8 blocks off, the plan it found ends with a slide of 1.1
    blocks moving away: read as the executor records it, its last two key frames move away, as at
    the start. Over 11 slides the learner's key frames fell a fifth of a step later on the
    execution than on that reading: one straddled the last corner and only the final one moved
    away, and the agent said "I did it, but it does not quite match ... doing the same at the end
    as at the start". A plan is now also read with the key frames begun a part of a step later
    (perform.KEY_PHASES), and this one is refused before acting."""
    from agent.core.planner import Plan
    from agent.perform import own_check, plan_check
    from sim.executor import execute
    from sim.scene import task_scene

    concept, _ = _truthful_concept("SlideAround:Session2:1")
    same = Pattern("start_end", "qtc_c1", TL, "=")
    assert same in concept.confirmed
    rng = np.random.default_rng(306001)
    scene, a, b = task_scene(rng)
    assert (a, b) == ("grey", "brown")
    d0 = np.linalg.norm(np.subtract(scene.get(a).position, scene.get(b).position)) / scene.block_size
    assert d0 > 9.0
    scene = scene.with_objects(o.moved(*_FAR_AROUND_START) if o.id == a else o for o in scene.objects)
    binding = {"theme": a, "landmark": b}
    ia = scene.ids.index(a)
    frames = [np.array([o.position[:2] for o in scene.objects])]
    for x, y in _FAR_AROUND_PLAN:
        frames.append(frames[-1].copy())
        frames[-1][ia] = (x, y)
    yaws = np.repeat(np.array([[o.yaw for o in scene.objects]]), len(frames), axis=0)
    steps = tuple({"op": "move", "obj": a, "x": x, "y": y} for x, y in _FAR_AROUND_PLAN)
    plan = Plan(steps, np.asarray(frames), True, "complete", yaws=yaws)
    world.reset(scene)
    ex = execute(world, list(steps))
    assert ex.is_ok
    executed = own_check(concept, ex.to_demonstration(binding))
    assert [p.key for p in executed.failed] == [same.key]  # real pybullet, the premise
    checked = plan_check(concept, plan, scene, binding)
    assert not checked.is_instance and same.key in [p.key for p in checked.failed]
    assert plan_check(concept, plan, scene, binding, key_phases=()).is_instance  # as it was read before


def test_a_pass_comes_abeam_of_the_landmark_where_along_its_way_the_demonstration_did(world):
    """'past' typed as "move it 8 blocks to the right" (bench/typed.py lesson 19, the truthful
    teacher; tests/data/past_typed_8_right.json) comes abeam of the landmark 0.75 of the way along.
    From the start its setup chose in tuning scene 19003 the plan ended within END_SLACK of where
    the demonstration ended, but on a shorter, straighter way abeam at 0.83: by the landmark and
    hardly beyond it (bench/perform.py's checker asks at most 0.8; every real recording of a pass is
    abeam at 0.30-0.60), and the agent said done. Where along its way a pass comes abeam is now
    held to the demonstration's too (planner.ALONG_SLACK)."""
    from sim.scene import task_scene

    concept = _data_concept("past_typed_8_right")
    planner = Planner(concept)
    shown = float(planner.end_[0]) / float(planner.end_ @ planner.end_)
    assert 0.7 < shown < 0.8 and planner._end_side()
    rng = np.random.default_rng(19003)
    scene, a, b = task_scene(rng)
    result = perform(concept, scene, {"theme": a, "landmark": b}, world, rng, wait_cap_s=60.0)
    assert result.ok, result.message
    _, _, way, landmark = _track(result, a, b, scene.block_size)
    v = way[-1] - way[0]
    along = float(np.dot(landmark - way[0], v)) / float(np.dot(v, v))
    assert abs(along - shown) <= 0.05 and along <= 0.8, along
