"""The learning core end to end: the paper's scenario, real demonstrations, recognition."""

from __future__ import annotations

import dataclasses
import io
import json

import numpy as np
import pytest

from agent import realdata
from agent.commands.recognize import recognize_files
from agent.core import preprocess, synthetic
from agent.core.concepts import Concept, Pattern
from agent.core.contrast import contrasts
from agent.core.learner import contrast_signatures, finish, recognize, recognize_among, start_lesson, teach
from agent.core.patterns import learn_params
from agent.core.preprocess import Preprocess, debounce, interpolated, key_frames, repair_jumps
from agent.demo_files import load_demos
from agent.teacher import TruthfulTeacher
from nlg.questions import group_question, names_for, question

TL = ("theme", "landmark")
REAL = str(realdata.default_path())
PAPER_FOUR = [
    Pattern("always", "mos", ("landmark",), "=", "s"),
    Pattern("always", "mos", ("theme",), "=", "m"),
    Pattern("step", "qdc", TL, "="),
    Pattern("step", "qtc_c3", TL, "="),
]


def _asked(lesson, teacher, n):
    out = []
    q = lesson.queue
    while q.peek() is not None and len(out) < n:
        m = q.peek()
        out.append(m.pattern)
        q.answer(m.pattern, teacher(m.pattern))
    return out


@pytest.fixture(scope="module")
def real():
    return realdata.load()


def test_learner_paper_scenario_asks_the_papers_four_questions_first():
    # One clockwise demonstration, as a person would slide it (the radius drifts a little):
    # the first question is the paper's four at once, each worded as in the paper.
    demo = synthetic.around(clockwise=True, wobble=0.25, noise=0.0005, rng=np.random.default_rng(3))
    lesson = start_lesson([demo], TL)
    first = [m.pattern for m in lesson.queue.group()]
    assert first == PAPER_FOUR
    names = names_for(demo.binding)
    assert [question(p, names) for p in first] == [
        "Is the green block always stationary?",
        "Is the red block always moving?",
        "Is the red block always about the same distance from the green block?",
        "Does the red block always move in the same direction relative to the green block?",
    ]
    assert group_question(first, names, "around") == (
        "So around means: the green block is always stationary, and the red block is always moving, is always "
        "about the same distance from the green block and always moves in the same direction relative to the "
        "green block. Is that right?")


def test_learner_asks_only_what_changes_what_the_agent_does():
    demo = synthetic.around(clockwise=True, wobble=0.25, noise=0.0005, rng=np.random.default_rng(3))
    lesson = start_lesson([demo], TL)
    q = lesson.queue
    landmark_still, theme_moving = PAPER_FOUR[:2]
    # once the green block is known to stay put, "is the red block always moving?" tells no
    # alternative apart any more: it is moot, never asked on its own
    assert q.decides(theme_moving)
    q.answer(landmark_still, True)
    assert not q.decides(theme_moving)
    asked = []
    while (m := q.peek()) is not None:
        asked.append(m.pattern)
        q.answer(m.pattern, True)
    assert theme_moving not in asked and any(m.pattern == theme_moving for m in q.moot)
    # what was never asked but held stays as the planner's soft preference
    concept = finish(lesson, "around")
    assert theme_moving in concept.preferred and not set(concept.preferred) & set(concept.confirmed)
    # a pattern that held on no frame of the demonstration is never asked
    assert all(q.shown[m.pattern] for m in q.confirmed)


def test_learner_contrasts_are_alternatives_the_demonstration_did_not_show():
    demo = synthetic.around(clockwise=True, wobble=0.1)
    kd = start_lesson([demo], TL).series[0].demo
    made = {c.name: c.demo for c in contrasts(kd)}
    assert {"backwards", "mirrored", "stopped halfway", "still blocks moved", "took turns"} <= set(made)
    theme, landmark = kd.index("red"), kd.index("green")
    # the still block moves in "still blocks moved", and the mover is still in "took turns" for a while
    assert np.ptp(made["still blocks moved"].pos[:, landmark], axis=0).max() > kd.block_size
    steps = np.linalg.norm(np.diff(made["took turns"].pos[:, theme], axis=0), axis=1)
    assert (steps < 0.25 * kd.block_size).sum() >= 3
    # backwards goes round the other way: clockwise becomes counterclockwise
    cw = Pattern("always", "qtc_c3", TL, "=", "-")
    sig, shown = contrast_signatures([cw], start_lesson([demo], TL).series, TL, False, learn_params(), Preprocess())
    names = [c.name for c in contrasts(kd)]
    assert shown[cw] and sig[cw][names.index("backwards")] and sig[cw][names.index("mirrored")]
    assert not sig[cw][names.index("turned a quarter")]  # turning the table keeps the way round


def test_learner_no_orientation_questions_without_orientations():
    demo = synthetic.around(clockwise=True, wobble=0.25)
    assert demo.yaw is None
    lesson = start_lesson([demo], TL)
    assert not any(m.pattern.feature in ("align", "turn") for m in lesson.mined)


def test_learner_real_around_demos_open_with_what_the_recordings_share(real):
    # On most real recordings of "around" the first question holds the landmark still and the
    # same way round; the truthful teacher confirms them (or names the distance as wrong).
    opened = 0
    for r in realdata.select(real, "SlideAround"):
        first = {m.pattern for m in start_lesson([r.demo], TL).queue.group()}
        opened += {PAPER_FOUR[0], PAPER_FOUR[3]} <= first
    assert opened >= 5, opened


def test_learner_teach_counts_a_grouped_question_and_its_follow_up():
    demo = synthetic.around(clockwise=True, wobble=0.25, noise=0.0005, rng=np.random.default_rng(3))
    lesson = start_lesson([demo], TL)
    wrong = {PAPER_FOUR[2]}

    def teacher(patterns):
        bad = [p for p in patterns if p in wrong]
        return True if not bad else (bad if len(patterns) > 1 else False)

    log = teach(lesson, teacher)
    assert log[0] == (tuple(PAPER_FOUR), [PAPER_FOUR[2]])
    assert lesson.queue.n_asked == len(log) + 1  # "which part is wrong?" is a question too
    assert PAPER_FOUR[2] in {m.pattern for m in lesson.queue.rejected}
    assert {PAPER_FOUR[0], PAPER_FOUR[1], PAPER_FOUR[3]} <= {m.pattern for m in lesson.queue.confirmed}


def test_learner_clockwise_and_counterclockwise_keep_only_same_direction():
    cw = synthetic.around(clockwise=True, wobble=0.08)
    ccw = synthetic.around(clockwise=False, wobble=0.08)
    both = {m.pattern: m.probability for m in start_lesson([cw, ccw], TL).mined}
    one = {m.pattern: m.probability for m in start_lesson([cw], TL).mined}
    always_cw = Pattern("always", "qtc_c3", TL, "=", "-")
    same = Pattern("step", "qtc_c3", TL, "=")
    assert one[always_cw] == pytest.approx(1.0) and both[always_cw] == pytest.approx(0.5)
    assert both[same] == pytest.approx(1.0)


@pytest.mark.parametrize("action,growing", [("SlideToward", False), ("SlideAway", True)])
def test_learner_real_toward_and_away_ask_about_the_distance_changing(real, action, growing):
    shrink = {Pattern("step", "qdc", TL, ">="), Pattern("start_end", "qdc", TL, ">")}
    grow = {Pattern("step", "qdc", TL, "<="), Pattern("start_end", "qdc", TL, "<")}
    for r in realdata.select(real, action):
        others = [o.demo for o in realdata.select(real, action) if o is not r]
        teacher = TruthfulTeacher.from_demos(others, TL)
        lesson = start_lesson([r.demo], TL)
        asked = _asked(lesson, teacher, 100)
        confirmed = {m.pattern for m in lesson.queue.confirmed}
        assert confirmed & (grow if growing else shrink), (r.selector, [p.key for p in asked])
        assert not confirmed & (shrink if growing else grow), r.selector


@pytest.mark.parametrize("action", ["SlideAround", "SlideToward", "SlideAway", "SlideNext", "SlidePast"])
def test_learner_real_demos_never_ask_about_a_moving_landmark_or_jitter_turns(real, action):
    for r in realdata.select(real, action):
        lesson = start_lesson([r.demo], TL)
        for m in lesson.queue.open:
            p = m.pattern
            assert not (p.feature == "mos" and p.roles == ("landmark",) and p.value == "m"), r.selector
            assert not (p.template in ("always", "initial", "final") and p.feature in ("turn", "qtc_c3")
                        and p.value in ("-", "+") and action != "SlideAround"), (r.selector, p.key)


def test_learner_concept_round_trips_through_json():
    demo = synthetic.around(wobble=0.08)
    lesson = start_lesson([demo], TL)
    for p in PAPER_FOUR:
        lesson.queue.answer(p, True)
    concept = finish(lesson, "around")
    again = Concept.from_json(concept.to_json())
    assert again.confirmed == concept.confirmed and again.name == "around"
    assert recognize(again, demo).score == 1.0


def test_learner_recognition_confusion_matrix_prefers_the_own_action(real):
    actions = sorted({r.action for r in real})
    hits = {}
    for action in actions:
        first, *rest = realdata.select(real, action)
        teacher = TruthfulTeacher.from_demos([o.demo for o in rest], TL)
        lesson = start_lesson([first.demo], TL)
        _asked(lesson, teacher, 50)
        concept = finish(lesson, action)
        for other in actions:
            demos = [o for o in realdata.select(real, other) if o is not first]
            hits[(action, other)] = np.mean([recognize(concept, o.demo).is_instance for o in demos])
    for action in actions:
        own = hits[(action, action)]
        assert own >= 0.5, (action, own)
        assert own > np.mean([hits[(action, o)] for o in actions if o != action]), hits


def _taught(real, action, name):
    shown, *rest = realdata.select(real, action)
    lesson = start_lesson([shown.demo], TL)
    teach(lesson, TruthfulTeacher.from_demos([o.demo for o in rest], TL).all)
    return finish(lesson, name)


def test_learner_relative_verdict_gives_a_demo_to_the_more_specific_concept(real, tmp_path):
    toward, next_to = _taught(real, "SlideToward", "toward"), _taught(real, "SlideNext", "next to")
    for d in realdata.select(real, "SlideNext")[1:]:
        alone = recognize(toward, d.demo)
        by_toward, by_next = recognize_among([toward, next_to], d.demo)
        # each concept's own verdict is kept; a demo both fit goes to the one whose teaching
        # demo the other accepts (a move next to a block is a move toward it, not conversely)
        assert by_toward.fits == alone.fits and by_toward.failed == alone.failed
        if by_toward.fits and by_next.fits:
            assert by_toward.beaten_by == ("next to",) and not by_toward.is_instance and by_next.is_instance
    moved_toward = [recognize_among([toward, next_to], d.demo) for d in realdata.select(real, "SlideToward")[1:]]
    assert sum(t.is_instance for t, _ in moved_toward) >= 0.6 * len(moved_toward)
    assert all(not n.is_instance for _, n in moved_toward if not n.fits)
    # the command names the concept that took it, in words
    paths = []
    for c in (toward, next_to):
        paths.append(tmp_path / f"{c.name}.json")
        paths[-1].write_text(json.dumps(c.to_json()))
    out = io.StringIO()
    recognize_files([f"{REAL}#SlideNext:Session1:1"], [str(p) for p in paths], out=out)
    row = json.loads(out.getvalue())
    assert row["instance_of"] == ["next to"]
    (by_toward,) = [s for s in row["scores"] if s["concept"] == "toward"]
    assert by_toward["fits"] and by_toward["why_not"] == ["'next to' fits it too and is more specific"]


def test_learner_preprocess_removes_glitches_and_keeps_key_frames():
    t = np.arange(60) / 30.0
    pos = np.zeros((60, 1, 2))
    pos[:, 0, 0] = np.linspace(0, 0.3, 60)
    glitch = pos.copy()
    glitch[20:24, 0, 1] = 0.2  # leaps 4 blocks away and back
    fixed = repair_jumps(glitch, t, 0.5 * 0.05, 1.0)
    assert np.max(np.abs(fixed[:, 0, 1])) < 1e-9
    stays = pos.copy()
    stays[20:, 0, 1] = 0.2  # a leap that stays is real motion seen late
    assert np.array_equal(repair_jumps(stays, t, 0.5 * 0.05, 1.0), stays)
    assert key_frames(pos, 0.025).shape[0] == 13
    # a straight line of exactly constant speed over 6 blocks is an interpolated gap
    assert interpolated(pos, 4 * 0.05)[5:55].all()
    assert debounce(np.array([0, 0, 1, 0, 0, 2, 2, 2]), 2).tolist() == [0, 0, 0, 0, 0, 2, 2, 2]
    assert debounce(np.array([1, 0, 0, 2, 2, 1]), 2).tolist() == [1, 0, 0, 2, 2, 1]  # ends are states
    with pytest.raises(ValueError, match="key_step"):
        Preprocess(key_step=0)


def _straight(bearing_deg: float, n: int = 90, rng=None) -> "Demonstration":
    """The red block slides 6 blocks straight along `bearing_deg` (clockwise from north) past a
    still green block 2 blocks to its side, with 1 mm of tracker jitter."""
    from agent.core.concepts import Demonstration

    rng = rng or np.random.default_rng(5)
    b = np.radians(bearing_deg)
    u, side = np.array([np.sin(b), np.cos(b)]), np.array([np.cos(b), -np.sin(b)])
    s = np.linspace(0.0, 0.30, n)[:, None]
    red = -0.15 * u + s * u
    green = np.broadcast_to(0.10 * side, red.shape)
    pos = np.stack([red, green], axis=1) + rng.normal(0.0, 0.001, (n, 2, 2))
    return Demonstration(t=np.arange(n) / 30.0, pos=pos, objects=("red", "green"),
                         binding={"theme": "red", "landmark": "green"})


@pytest.mark.parametrize("bearing", [21.5, 22.5, 157.7])
def test_learner_a_straight_slide_along_a_compass_edge_keeps_its_direction(bearing):
    """A slide a hair off the edge between two compass sectors (north and north-east at 22.5
    degrees) is one direction, as it is on a table turned a little: the direction relations
    read with hysteresis (patterns.STEADY_TURN), so "keeps heading the same way" holds on it as
    on a slide down the middle of a sector, and turning the table does not change the lesson."""
    from agent.core.patterns import demo_series, holds

    same = Pattern("step", "move_dir", ("theme",), "=")
    for b in (bearing, bearing + 22.5):
        series = demo_series(_straight(b), TL).series
        frac, _ = holds(same, series[("move_dir", ("theme",))])
        assert frac == pytest.approx(1.0), (b, series[("move_dir", ("theme",))])
    # firm evidence (kept on every key frame), so a question and not a mere preference
    assert start_lesson([_straight(bearing)], TL).queue.firm[same]


def test_learner_where_a_block_ends_is_read_as_it_stands():
    """Hysteresis is for the motion in between: the end state is read where the block stands
    (4 blocks east and 1.5 north of the green block is east of it, whichever way it came)."""
    from agent.core.patterns import demo_series

    d = _straight(90.0)
    pos = np.array(d.pos)
    pos[:, 1] = pos[-1, 0] + np.array([-0.2, 0.075])  # the green block 4 west, 1.5 south of the end
    from agent.core.concepts import Demonstration
    d = Demonstration(t=d.t, pos=pos, objects=d.objects, binding=d.binding)
    cardir = demo_series(d, TL).series[("cardir", TL)]
    from agent.core.features import FEATURES
    assert FEATURES["cardir"].alphabet[cardir[-1]] == "e"


@pytest.mark.parametrize("radius_blocks,firm", [(2.5, True), (2.95, False)])
def test_learner_a_pattern_kept_by_a_hairs_breadth_is_no_question(radius_blocks, firm):
    """Circling 2.95 blocks from the green block is "within 3 blocks" only by a hair's breadth:
    with the distance bands 5% tighter (RECOGNITION_MARGIN) the demonstration breaks it, so it is
    no firm evidence and stays a soft preference; circling 2.5 blocks away it is firm."""
    within = Pattern("always", "qdc", TL, "<=", "close")
    lesson = start_lesson([synthetic.around(radius=0.05 * radius_blocks)], TL)
    assert any(m.pattern == within for m in lesson.mined)
    assert lesson.queue.firm[within] is firm


def test_tracking_noise_is_read_off_the_frames_and_drawn_again():
    """A slide recorded with 2 mm of tracker jitter (and 0.03 rad on the yaw): the noise the
    learner estimates from the frames is that jitter, not the hand's motion, and a renoised
    reading of the recording shakes as much again (the same draw for the same generator)."""
    from agent.core.concepts import Demonstration
    from agent.core.preprocess import renoised, tracking_noise
    rng = np.random.default_rng(5)
    t = np.arange(0, 6, 1 / 30)
    path = np.stack([np.stack([0.2 * np.sin(t / 3), 0.1 * t / 6], axis=1), np.zeros((t.size, 2))], axis=1)
    yaw = np.stack([0.3 * t / 6, np.zeros(t.size)], axis=1)
    clean = Demonstration(t=t, pos=path, objects=("red", "green"), binding={"theme": "red", "landmark": "green"},
                          yaw=yaw)
    assert tracking_noise(clean)[0] < 1e-4
    shaken = Demonstration(t=t, pos=path + rng.normal(0, 0.002, path.shape), objects=clean.objects,
                           binding=clean.binding, yaw=yaw + rng.normal(0, 0.03, yaw.shape))
    pos_sigma, yaw_sigma = tracking_noise(shaken)
    assert 0.0016 < pos_sigma < 0.0024 and 0.024 < yaw_sigma < 0.036
    again = renoised(shaken, np.random.default_rng(1))
    extra = np.asarray(again.pos) - np.asarray(shaken.pos)
    assert 0.0016 < extra.std() < 0.0024
    np.testing.assert_array_equal(again.pos, renoised(shaken, np.random.default_rng(1)).pos)
    assert np.abs(np.asarray(renoised(clean, np.random.default_rng(1)).pos) - path).max() < 1e-3


@pytest.mark.parametrize("selector,pattern,knob", [
    ("SlideAround:Session2:2", Pattern("step", "qtc_c3", TL, "="), "FIRM_KEY_STEPS"),
    ("SlideAway:Session1:4", Pattern("step", "align", ("landmark", "theme"), "="), "FIRM_NOISE_DRAWS"),
    # a circle closed 4 degrees short of its start, across a compass sector's edge: "ends up on a
    # different side" only as the table stood
    ("SlideAround:Session1:1", Pattern("start_end", "cardir", TL, "!="), "FIRM_TURNS"),
])
def test_learner_a_pattern_only_one_reading_keeps_is_no_question(real, monkeypatch, selector, pattern, knob):
    """Firm evidence is what the person showed, not what one grid of key frames or one reading of
    the tracker made of it: a pattern the recording keeps on every key frame as read, but not
    with its key frames taken a little coarser or finer (learner.FIRM_KEY_STEPS), or not with its
    own tracking noise drawn again (FIRM_NOISE_DRAWS), or not with the whole table turned a little
    (FIRM_TURNS), stays a soft preference."""
    from agent.core import learner
    demo = next(r.demo for r in real if r.selector == selector)
    assert learner.start_lesson([demo], TL).queue.firm[pattern] is False
    monkeypatch.setattr(learner, knob, () if knob in ("FIRM_KEY_STEPS", "FIRM_TURNS") else 0)
    assert learner.start_lesson([demo], TL).queue.firm[pattern] is True


def _questions_of(demo, teacher):
    """The questions a lesson from `demo` asks `teacher`, as pattern keys in order."""
    lesson = start_lesson([demo], TL)
    return [tuple(p.key for p in patterns) for patterns, _ in teach(lesson, teacher.all)]


@pytest.mark.parametrize("selector", ["SlideAround:Session2:1", "SlideToward:Session1:0", "SlideNext:Session2:0"])
def test_learner_a_slower_hand_is_asked_what_the_quick_one_was(real, selector):
    """The same recording with its clock running at half speed (a hand half as quick, every
    frame as tracked) is the same demonstration: the filters stretch with the hand's pace
    (Preprocess.slow_pace), so the lesson asks the same questions. With windows fixed in
    seconds, the slow copy was smoothed over half as many frames and asked otherwise."""
    shown = next(r for r in real if r.selector == selector)
    teacher = TruthfulTeacher.from_demos([r.demo for r in real if r.action == shown.action and r is not shown], TL)
    slow = dataclasses.replace(shown.demo, t=2.0 * np.asarray(shown.demo.t))
    assert preprocess.hand_pace(slow) == pytest.approx(preprocess.hand_pace(shown.demo) / 2, rel=0.1)
    assert preprocess.stretch(slow, Preprocess()) > 1.0
    assert _questions_of(slow, teacher) == _questions_of(shown.demo, teacher)


def test_preprocess_stretch_leaves_quick_hands_and_key_frame_demos_alone():
    """Only a hand slower than slow_pace gets longer windows, at most MAX_STRETCH times; a
    key-frame demonstration (one frame a second) still passes through unchanged."""
    pp = Preprocess()
    quick = synthetic.around(clockwise=True, noise=0.0005, rng=np.random.default_rng(3))
    pace = preprocess.hand_pace(quick)
    assert pace is not None
    for factor, expected in ((pace / (2 * pp.slow_pace), 1.0), (pace / (0.5 * pp.slow_pace), 2.0),
                             (pace / (0.1 * pp.slow_pace), preprocess.MAX_STRETCH)):
        timed = dataclasses.replace(quick, t=np.asarray(quick.t) * factor)
        assert preprocess.stretch(timed, pp) == pytest.approx(expected, rel=0.1)
    assert preprocess.stretch(quick, dataclasses.replace(pp, slow_pace=0.0)) == 1.0
    still = dataclasses.replace(quick, pos=np.repeat(np.asarray(quick.pos)[:1], len(quick.t), axis=0))
    assert preprocess.hand_pace(still) is None and preprocess.stretch(still, pp) == 1.0
    keyframes = dataclasses.replace(quick, t=np.arange(len(quick.t), dtype=float))  # one frame a second
    smoothed = preprocess.smooth_positions(keyframes, pp)
    np.testing.assert_allclose(smoothed, preprocess.points(keyframes))


def test_recognition_does_not_judge_what_a_recording_without_orientations_cannot_show(real):
    """A concept confirmed to end 'straight out from a side' (align, read from orientations)
    judges a recording with no yaw by the rest of what was confirmed: lining up is neither kept
    nor broken by it (learner.shows), and the verdict names what it could not judge. Before, the
    missing orientations read as 'never lined up' and every such recording was rejected."""
    concept = _taught(real, "SlideNext", "next to")
    others = realdata.select(real, "SlideNext")[1:]
    align = [p for p in concept.confirmed if p.feature == "align"]
    assert align
    for other in others:
        with_yaw = recognize(concept, other.demo)
        without = recognize(concept, dataclasses.replace(other.demo, yaw=None))
        assert without.fits == with_yaw.fits
        assert set(without.not_shown) == set(align) and not with_yaw.not_shown
        assert not set(align) & {p for p, _ in without.held}
        assert without.to_json()["not_shown"] == [p.key for p in align]
    assert sum(recognize(concept, dataclasses.replace(o.demo, yaw=None)).fits for o in others) >= 6


def test_learner_recognition_tells_past_from_around_by_how_far_round_it_goes(real, tmp_path):
    """A "past" keeps everything a truthful teacher confirms of an "around" recording too (the
    landmark stays put, the mover goes round it one way, ends about as far from it as it began):
    alone, a past concept accepted 92% of the around recordings and an around concept 19% of the
    past ones. How far round the landmark the mover went (65-110 degrees for past, 270-360 for
    around in these recordings) is part of the verdict (learner.SWEEP_FACTOR), and the command
    says so in words; a demonstration of the concept's own action still fits."""
    past, around = _taught(real, "SlidePast", "past"), _taught(real, "SlideAround", "around")
    rounds = realdata.select(real, "SlideAround")[1:]
    passes = realdata.select(real, "SlidePast")[1:]
    by_past = [recognize(past, d.demo) for d in rounds]
    assert sum(r.fits for r in by_past) == 0, [r.failed for r in by_past]
    assert any(not r.failed and not r.sweep_ok for r in by_past)  # only how far round tells them apart
    assert sum(recognize(past, d.demo).fits for d in passes) >= 0.85 * len(passes)
    assert sum(recognize(around, d.demo).fits for d in rounds) >= 0.85 * len(rounds)
    assert not any(recognize(around, d.demo).fits for d in passes)
    path = tmp_path / "past.json"
    path.write_text(json.dumps(past.to_json()))
    out = io.StringIO()
    recognize_files([f"{REAL}#SlideAround:Session1:1"], [str(path)], out=out)
    row = json.loads(out.getvalue())
    (score,) = row["scores"]
    assert row["instance_of"] == [] and not score["sweep_ok"]
    names = names_for(load_demos(f"{REAL}#SlideAround:Session1:1")[0].binding)
    assert any(w.startswith(f"{names['theme']} goes about ") and f"degrees round {names['landmark']}, and about " in w
               and w.endswith("in the teaching") for w in score["why_not"]), score["why_not"]
