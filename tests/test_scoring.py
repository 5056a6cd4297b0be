"""Confidence q(p), implication, the question queue (DESIGN.md section 3)."""

from __future__ import annotations

import numpy as np
import pytest

from agent.core import features as F
from agent.core.concepts import Demonstration, Pattern
from agent.core.patterns import DemoSeries, candidates, confidence, mine, support
from agent.core.scoring import QuestionQueue, equivalent, implies, is_tautology, order

QDC = F.FEATURES["qdc"]
TL = ("theme", "landmark")


def _series(values: list[int], key=("qdc", TL)) -> DemoSeries:
    demo = Demonstration(t=np.arange(2.0), pos=np.zeros((2, 1, 2)), objects=("x",))
    return DemoSeries(series={key: np.asarray(values, dtype=np.int8)}, demo=demo)


def _q(p: Pattern, demos) -> float:
    prob, _ = support(p, demos)
    return confidence(p, prob)


@pytest.mark.parametrize("template", ["initial", "final"])
def test_scoring_paper_worked_example_80_20(template):
    # 8 of 10 demonstrations have f = 0 (adjacent), 2 have f = 1 (close): the paper's example.
    demos = [_series([0, 0] if i < 8 else [1, 1]) for i in range(10)]
    assert _q(Pattern(template, "qdc", TL, "=", "adjacent"), demos) == pytest.approx(0.8)
    assert _q(Pattern(template, "qdc", TL, "<=", "close"), demos) == pytest.approx(0.75)


def test_scoring_paper_worked_example_50_50():
    demos = [_series([0, 0] if i < 5 else [1, 1]) for i in range(10)]
    eq = _q(Pattern("initial", "qdc", TL, "=", "adjacent"), demos)
    le = _q(Pattern("initial", "qdc", TL, "<=", "close"), demos)
    assert eq == pytest.approx(0.5) and le == pytest.approx(0.75) and le > eq


def test_scoring_value_free_patterns_have_q_equal_to_probability():
    demos = [_series([1, 1, 1, 2])]
    p = Pattern("step", "qdc", TL, "=")
    prob, obs = support(p, demos)
    assert (prob, obs) == (pytest.approx(2 / 3), 3)
    assert confidence(p, prob) == pytest.approx(prob)


def test_scoring_unordered_bias_favours_same_direction_over_a_value():
    # One demo moving east all the time: "always east" is specific, "always the same
    # direction" value-free; with b = 1/|alphabet| the latter has the higher q.
    s = _series([2] * 10, key=("move_dir", ("theme",)))
    east = Pattern("always", "move_dir", ("theme",), "=", "e")
    same = Pattern("step", "move_dir", ("theme",), "=")
    assert _q(same, [s]) > _q(east, [s])
    assert implies(east, same) and not implies(same, east)


@pytest.mark.parametrize("p1,p2,expected", [
    (("always", "=", "adjacent"), ("always", "<=", "close"), True),
    (("always", "<=", "close"), ("always", "<=", "far"), True),
    (("always", "<=", "far"), ("always", "<=", "close"), False),
    (("always", "=", "close"), ("initial", "=", "close"), True),
    (("always", "=", "close"), ("final", "=", "close"), True),
    (("always", "=", "close"), ("step", "=", None), True),
    (("always", "=", "close"), ("start_end", "=", None), True),
    (("always", "<=", "close"), ("step", "=", None), False),
    (("step", "=", None), ("start_end", "=", None), True),
    (("start_end", "=", None), ("step", "=", None), False),
    (("step", ">", None), ("start_end", ">", None), True),
    (("step", "=", None), ("step", ">=", None), True),
    (("initial", "=", "close"), ("always", "=", "close"), False),
])
def test_scoring_implication_is_computed(p1, p2, expected):
    a = Pattern(p1[0], "qdc", TL, p1[1], p1[2])
    b = Pattern(p2[0], "qdc", TL, p2[1], p2[2])
    assert implies(a, b) is expected


def test_scoring_equivalent_spellings_are_one_candidate():
    pats = [p for p in candidates([("mos", ("theme",))]) if p.template == "always"]
    # mos has two values: = m and = s; "!= s" is the same domain as "= m" and is not repeated
    assert sorted(p.key for p in pats) == ["always mos(theme) = m", "always mos(theme) = s"]
    assert equivalent(Pattern("always", "mos", ("theme",), "!=", "s"), Pattern("always", "mos", ("theme",), "=", "m"))


def test_scoring_tautologies_are_never_asked():
    assert is_tautology(Pattern("step", "qdc", TL, "<=")) is False
    # start_end f = f on a one-valued alphabet would be a tautology; on mos it is not
    assert not is_tautology(Pattern("start_end", "mos", ("theme",), "="))


def test_scoring_cross_feature_implication_a_still_block_has_no_motion_direction():
    still = Pattern("always", "mos", ("landmark",), "=", "s")
    assert implies(still, Pattern("step", "move_dir", ("landmark",), "="))
    assert implies(still, Pattern("always", "move_dir", ("landmark",), "=", "none"))
    assert not implies(still, Pattern("always", "mos", ("theme",), "=", "s"))
    assert not implies(Pattern("step", "cardir", TL, "="), Pattern("step", "qdc", TL, "="))


def _queue(values):
    s = _series(values)
    return QuestionQueue.build(mine([s]), threshold=0.0)


def test_scoring_queue_asks_specific_before_general_and_prunes_after_yes():
    q = _queue([1, 1, 1, 1, 1])
    keys = [m.pattern.key for m in q.open]
    specific = "always qdc(theme,landmark) = close"
    general = "always qdc(theme,landmark) <= close"
    assert keys.index(specific) < keys.index(general)
    q.answer(Pattern("always", "qdc", TL, "=", "close"), True)
    left = [m.pattern.key for m in q.open]
    assert general not in left and "step qdc(theme,landmark) =" not in left
    assert "initial qdc(theme,landmark) = close" not in left


def test_scoring_queue_prunes_what_implies_a_rejected_pattern():
    q = _queue([1, 1, 1, 1, 1])
    q.answer(Pattern("step", "qdc", TL, "="), False)
    left = [m.pattern.key for m in q.open]
    assert "always qdc(theme,landmark) = close" not in left  # it would imply the rejected one
    assert "step qdc(theme,landmark) >=" in left               # it does not


def test_scoring_queue_unknown_answer_drops_only_that_pattern():
    q = _queue([1, 1, 1, 1, 1])
    n = len(q.open)
    first = q.peek().pattern
    q.answer(first, None)
    assert len(q.open) == n - 1 and q.skipped[0].pattern == first


def test_scoring_queue_rejects_answers_about_patterns_not_open():
    q = _queue([1, 1, 1])
    with pytest.raises(KeyError, match="not open"):
        q.answer(Pattern("always", "qdc", TL, "=", "very_far"), True)


def test_scoring_order_never_puts_a_pattern_after_what_it_implies():
    q = _queue([0, 0, 1, 1, 1, 1, 2])
    items = q.open
    for i, a in enumerate(items):
        for b in items[i + 1:]:
            assert not (implies(b.pattern, a.pattern) and not implies(a.pattern, b.pattern)), (a.pattern.key, b.pattern.key)
    assert order(items) == items


def test_scoring_two_answers_together_can_make_a_third_known_false():
    """'ends farther' turned down and 'ends no closer' confirmed: 'ends at a different distance'
    cannot hold with them (different and no closer is farther), so it is never asked."""
    from agent.core.scoring import jointly_imply

    farther, no_closer, different = (Pattern("start_end", "qdc", TL, op) for op in ("<", "<=", "!="))
    no_farther = Pattern("start_end", "qdc", TL, ">=")
    assert jointly_imply(no_closer, different, farther) and not jointly_imply(no_farther, different, farther)
    assert not jointly_imply(no_closer, Pattern("start_end", "cardir", TL, "!="), farther)  # another feature
    for answers in ([(farther, False), (no_closer, True)], [(no_closer, True), (farther, False)]):
        q = _queue([1, 1, 2, 2, 3])
        assert {farther, no_closer, different} <= {m.pattern for m in q.open}
        for p, verdict in answers:
            q.answer(p, verdict)
        assert different not in {m.pattern for m in q.open}, answers


def test_scoring_a_pattern_the_demonstration_itself_broke_is_a_preference_not_a_question():
    """With `firm`, a pattern that held only within the tolerance (some key frames broke it) is
    never asked and stays among the unasked (the concept's soft preferences)."""
    q = _queue([1, 1, 1, 1, 1])
    weak = Pattern("step", "qdc", TL, "=")
    q.firm = {m.pattern: m.pattern != weak for m in q.open}
    q.shown = {m.pattern: True for m in q.open}
    q.signatures, q.ruled_out = {m.pattern: np.ones(1, dtype=bool) for m in q.open}, np.zeros(1, dtype=bool)
    asked = []
    while (m := q.peek()) is not None:
        assert m.pattern != weak and weak not in [g.pattern for g in q.group()]
        asked.append(m.pattern)
        q.answer(m.pattern, None)
    assert asked and weak in [m.pattern for m in q.unasked]


def test_a_grouped_question_never_asks_to_confirm_what_was_turned_down(make_session):
    """A typed lesson of around in the chat's scene (the red block brought in from afar, then
    round the blue one), answered by the truthful teacher of the real around recordings: after
    "the red block does not have to end up closer", the next grouped question asked the person to
    confirm that it "ends up at a different distance" and "ends up no farther", which together are
    "ends up closer": a question whose answer was no before it was asked. No grouped question
    may hold parts that together imply a pattern already turned down."""
    from agent import realdata
    from agent.core.scoring import jointly_imply
    from agent.dialogue import State
    from agent.teacher import TruthfulTeacher

    teacher = TruthfulTeacher.from_demos([d.demo for d in realdata.select(realdata.load(), "SlideAround")], TL)
    s = make_session()
    for line in ("move the red block around the blue block", "it moves to the east of the blue block",
                 "now to its south", "now to its west", "now to its north"):
        s.handle_text(line)
    reply = s.handle_text("done")
    turned_down: list[Pattern] = []
    groups = 0
    for _ in range(12):
        if s.state is not State.VERIFYING:
            break
        q = [a.question for a in reply.acts if a.question][-1]
        parts = [Pattern.from_json(p) for p in q.get("patterns") or [q]]
        if q.get("kind") != "which" and len(parts) > 1:
            groups += 1
            for i, a in enumerate(parts):
                for b in parts[i + 1:]:
                    bad = [r.key for r in turned_down if a.feature == b.feature == r.feature
                           and tuple(a.roles) == tuple(b.roles) == tuple(r.roles) and jointly_imply(a, b, r)]
                    assert not bad, (a.key, b.key, bad, q.get("text"))
        answer = teacher.reply(q)
        if q.get("kind") == "which" or len(parts) == 1:
            turned_down += [p for p in parts if not teacher(p)]
        reply = s.handle_text(answer)
    assert s.state is State.IDLE and groups >= 2
