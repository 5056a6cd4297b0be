"""nlu.meaning: choosing among n-best hypotheses by what they mean in the dialogue and the scene (real parser)."""

import math

import pytest

from nlu.asr import Alternative, Transcript, Word, with_nbest
from nlu.meaning import CONFIRM_BELOW, Context, MeaningChooser, calibrate, describe, features, meaning

SCENE = ("red", "green", "blue", "yellow", "orange", "purple")


def nbest(*hyps):
    """A transcript whose n-best list is (text, score) pairs; words 0.3 s apart."""
    made = [(score, [Word(w, 1.0, 0.3 * i, 0.3 * i + 0.25) for i, w in enumerate(text.split())])
            for text, score in hyps]
    alts = with_nbest(made)
    return Transcript(text=alts[0].text, words=alts[0].words, alternatives=alts)


@pytest.fixture(scope="module")
def chooser(parser):
    return MeaningChooser(parser.parse)


@pytest.mark.parametrize("a, b, same", [
    ("move the red block around the green block", "slide the red one around the green block", True),
    ("move the red block around the green block", "move the red block around the blue block", False),
    ("make a stack of four blocks", "build a stack of four blocks", True),
    ("make a stack of four blocks", "make a stack of for blocks", False),
    ("yes", "yeah", True), ("yes it does", "yes", True), ("no, that's wrong", "no", True),
    ("no", "no it goes the other way", False),
])
def test_meaning_equal_when_the_agent_would_do_the_same(parser, a, b, same):
    expects = "yes_no" if a.split()[0] in ("yes", "no") else "utterance"
    assert (meaning(parser.parse(a, expects)) == meaning(parser.parse(b, expects))) is same


def test_meaning_count_decides_between_homophones(chooser):
    # Vosk ties "four" and "for" exactly; only "four" means a count
    t = nbest(("make a stack of for blocks", 100.0), ("make a stack of four blocks", 100.0))
    choice = chooser.choose(t, Context("utterance", SCENE))
    assert choice.text == "make a stack of four blocks"
    assert describe(choice.best.parsed)["goal"] == {"shape": "stack", "count": 4,
                                                    "members": {"text": "four blocks", "noun": "block", "count": 4,
                                                                "plural": True}}


def test_meaning_colours_on_the_table_win(chooser):
    t = nbest(("move the pink block around the green block", 101.0), ("move the red block around the green block", 100.0))
    assert chooser.choose(t, Context("utterance", SCENE)).text == "move the red block around the green block"
    # without a scene there is nothing to prefer it by: the recognizer's best stays
    assert chooser.choose(t, Context("utterance")).text == "move the pink block around the green block"


def test_meaning_what_the_state_expects_wins(chooser):
    t = nbest(("know", 86.75), ("no", 86.74))
    choice = chooser.choose(t, Context("yes_no"))
    assert choice.text == "no" and choice.meaning_posterior > 0.9
    assert chooser.choose(nbest(("now to its east", 50.0), ("now to its yeast", 50.3)),
                          Context("demonstration", SCENE)).text == "now to its east"


def test_meaning_same_block_twice_is_unlikely(chooser):
    t = nbest(("move the green block around the green block", 100.5), ("move the red block around the green block", 100.0))
    assert chooser.choose(t, Context("utterance", SCENE)).text == "move the red block around the green block"


def test_meaning_features_follow_from_the_parse(parser):
    ctx = Context("utterance", SCENE)
    f = features(parser.parse("make a row of nine blocks", "utterance"), "make a row of nine blocks", ctx)
    assert f["too_many"] == 1 and f["off_kind"] == 0
    f = features(parser.parse("yes", "utterance"), "yes", ctx)
    assert f["off_kind"] == 1
    f = features(parser.parse("blorp", "utterance"), "blorp", ctx)
    assert f["not_understood"] == 1 and f["unknown_words"] == 1
    # a word the dialogue knows (a concept being taught) is not unknown
    assert features(parser.parse("wiggle the red block", "utterance"), "wiggle the red block",
                    Context("utterance", SCENE, words=("wiggle",)))["unknown_words"] == 0


def test_meaning_an_answer_that_is_no_phrase_of_the_yes_no_grammar_is_a_stray(parser, chooser):
    """"not is right" (the bigrams "not right" and "is right" of other phrases strung together: "that's right"
    as some voices are heard) is marked, a phrase of the grammar is not; so "that's right" a little less likely
    than "not is right" by the recognizer is still chosen."""
    ctx = Context("yes_no", SCENE)
    for text, stray in (("not is right", 1), ("not say", 1), ("that's right", 0), ("no it doesn't", 0), ("yes", 0)):
        assert features(parser.parse(text, "yes_no"), text, ctx)["stray_answer"] == stray, text
    assert features(parser.parse("not is right", "utterance"), "not is right", Context("utterance"))["stray_answer"] == 0
    choice = chooser.choose(nbest(("not is right", 90.0), ("that's right", 89.0)), ctx)
    assert choice.best.text == "that's right" and choice.best.meaning == ("answer", "yes", False)
    # it steers the choice only: the calibration was fitted without it, so a lone stray is as sure as before
    lone = chooser.choose(nbest(("not is right", 90.0)), ctx)
    from nlu.meaning import WEIGHTS

    assert lone.best.features["stray_answer"] == 1
    assert lone.signals["penalty"] == pytest.approx(sum(WEIGHTS[k] * v for k, v in lone.best.features.items()
                                                        if k != "stray_answer"))


def test_meaning_confidence_is_lower_when_the_meanings_disagree(chooser):
    sure = chooser.choose(nbest(("yes", 90.0), ("yes yes", 80.0)), Context("yes_no"))
    unsure = chooser.choose(nbest(("yes", 90.0), ("no", 89.9)), Context("yes_no"))
    assert unsure.meaning_posterior < 0.6 < sure.meaning_posterior
    assert unsure.p_correct < sure.p_correct
    assert sure.p_correct >= CONFIRM_BELOW > unsure.p_correct
    assert [h.text for h in unsure.others()] == ["no"]


def test_meaning_calibration_is_monotonic_in_the_posterior():
    ps = [calibrate({"log_meaning_posterior": math.log(p), "best_alt_share": p}) for p in (0.1, 0.4, 0.7, 0.99)]
    assert ps == sorted(ps) and all(0 < p < 1 for p in ps)


def test_meaning_nothing_said(chooser):
    assert chooser.choose(Transcript(text=""), Context("utterance")) is None
    assert chooser.choose(nbest(("[unk]", 10.0)), Context("utterance")) is None


def test_meaning_nbest_posteriors_and_word_confidences():
    alts = with_nbest([(10.0, [Word("yes", 1, 0.0, 0.3)]), (10.0, [Word("yes", 1, 0.0, 0.3), Word("it", 1, 0.3, 0.5)]),
                       (8.0, [Word("no", 1, 0.0, 0.3)])])
    assert isinstance(alts[0], Alternative)
    assert abs(sum(a.posterior for a in alts) - 1) < 1e-9
    assert alts[0].words[0].word == "yes" and alts[0].words[0].conf == pytest.approx(2 / (2 + math.exp(-2)))
    assert alts[-1].text == "no" and alts[-1].words[0].conf < 0.1


def test_meaning_a_lost_or_misheard_verb_is_read_as_a_request(chooser):
    """The verb is the first word after silence and the one most often misheard ("black the orange block"
    for "drag the orange block"), or lost ("the yellow block next to the red block"): in the request
    state such a hypothesis is also read with "move" for its verb; elsewhere it is not."""
    from nlu.meaning import verb_readings

    assert verb_readings("black the orange block next to the blue one") == [
        "move black the orange block next to the blue one", "move the orange block next to the blue one"]
    assert verb_readings("okay the red block past the green one") == [
        "okay move the red block past the green one"]
    assert verb_readings("drag the red block past the green one") == []
    assert verb_readings("wiggle the red block past the green one") == []  # maybe a new verb: kept
    assert verb_readings("black the red block past the green one", new_words=("black",)) == []
    lost = chooser.choose(nbest(("the yellow block next to the red block", 100.0)), Context("utterance", SCENE))
    assert lost.text == "move the yellow block next to the red block" and lost.best.features["verb_repaired"] == 1
    misheard = chooser.choose(nbest(("block the green block away from the yellow block", 100.0)),
                              Context("utterance", SCENE))
    assert misheard.text == "move the green block away from the yellow block"
    # a request heard with its verb is not rewritten, and a demonstration step stays a step
    said = chooser.choose(nbest(("slide the red block around the green block", 100.0)), Context("utterance", SCENE))
    assert said.text == "slide the red block around the green block"
    step = chooser.choose(nbest(("the yellow block next to the red block", 100.0)), Context("demonstration", SCENE))
    assert step.text == "the yellow block next to the red block"


def test_meaning_a_count_heard_beside_a_goal_keeps_its_place(chooser, parser):
    """The goal sentences say "a SHAPE of N blocks"; the small word between shape and count is the one
    heard wrong ("make a line up four blocks", "a stack on four blocks"), and "for" just before the
    blocks is a count: such a hypothesis is also read with "of" and the count, and the reading that
    holds the count is chosen over the one that drops it. A count said is a count the meaning holds."""
    from nlu.meaning import count_readings

    assert count_readings("make a line up four blocks") == ["make a line of four blocks"]
    assert count_readings("make a stack on four blocks") == ["make a stack of four blocks"]
    assert count_readings("make a stack of for blocks") == ["make a stack of four blocks"]
    assert count_readings("make a line of two blocks") == [] and count_readings("move it to the red block") == []
    ctx = Context("utterance", SCENE, n_blocks=6)
    for heard in ("make a line up four blocks", "make a stack on four blocks", "make a stack of for blocks"):
        got = chooser.choose(nbest((heard, 100.0)), ctx)
        assert got.best.meaning == meaning(parser.parse(heard.split()[0] + " a " + heard.split()[2]
                                                        + " of four blocks", "utterance")), (heard, got.text)
        assert got.best.features["count_repaired"] == 1
    kept = features(parser.parse("make a line up four blocks", "utterance"), "make a line up four blocks", ctx)
    assert kept["unexplained"] >= 1  # "four" takes no part in that reading's meaning
    said = chooser.choose(nbest(("build a stack of three blocks", 100.0)), ctx)
    assert said.text == "build a stack of three blocks" and said.best.features["count_repaired"] == 0


def test_meaning_a_stretch_the_recognizer_hears_for_a_domain_word_is_read_as_that_word(chooser):
    """nlu.heard_as (learned from the tuning part by bench/asr.py --learn-heard-as): a hypothesis with a
    stretch the recognizer is known to hear for a domain word is also read with that word; the reading
    is kept only when it makes more sense than what was heard, and what makes sense already stays."""
    from nlu.meaning import heard_as_readings

    table = {("line",): (("clockwise",),), ("along",): (("around",),)}
    assert heard_as_readings("take the red block around the green block line", table) == [
        "take the red block around the green block clockwise"]
    assert heard_as_readings("move it to the left", table) == []
    ctx = Context("utterance", SCENE)
    import nlu.meaning as m

    saved, m.HEARD_AS = m.HEARD_AS, table
    try:
        fixed = chooser.choose(nbest(("take the green block around the red block line", 100.0)), ctx)
        assert fixed.text == "take the green block around the red block clockwise"
        assert fixed.best.features["heard_as"] == 1
        kept = chooser.choose(nbest(("slide the red block along the green block", 100.0)), ctx)
        assert kept.text == "slide the red block along the green block"  # "along" makes sense: no reading
        assert all(h.features["heard_as"] == 0 for h in kept.hypotheses)
    finally:
        m.HEARD_AS = saved


def test_meaning_the_words_of_the_answer_grammar_are_known_while_a_yes_no_is_open(parser):
    # "yeah it goes" (heard for "yeah it does") is an answer, not an answer with a word the agent does not know
    for expects, unknown in (("yes_no", 0), ("utterance", 1)):
        f = features(parser.parse("yeah it goes", expects), "yeah it goes", Context(expects, SCENE))
        assert f["unknown_words"] == unknown, expects


def test_meaning_a_compass_word_the_move_does_not_use_counts_against_it(chooser, parser):
    # "two" and "to" sound alike; "move it to blocks east" leaves "east" out of its meaning
    ctx = Context("demonstration", SCENE)
    idle = features(parser.parse("move it to blocks east", "demonstration"), "move it to blocks east", ctx)
    used = features(parser.parse("move it two blocks east", "demonstration"), "move it two blocks east", ctx)
    assert idle["unexplained"] >= 1 and used["unexplained"] == 0
    for said in ("now to its east", "move the red block to the east of the blue block",
                 "now two blocks north", "go north"):
        assert features(parser.parse(said, "demonstration"), said, ctx)["unexplained"] == 0, said
    t = nbest(("move it to blocks east", 100.0), ("move it two blocks east", 99.5))
    assert chooser.choose(t, ctx).text == "move it two blocks east"



def test_meaning_an_answer_heard_with_a_word_too_many_in_front_is_read_without_it(chooser):
    """While a yes/no is open, a hypothesis that is no answer ("are not sure" for "i'm not sure") is also
    read without its first word, kept only when that reading is an answer; an answer stays as heard."""
    ctx = Context("yes_no", SCENE)
    got = chooser.choose(nbest(("are not sure", 100.0)), ctx)
    assert got.text == "not sure" and got.best.meaning[0] == "answer" and got.best.features["heard_as"] == 1
    kept = chooser.choose(nbest(("not right", 100.0)), ctx)  # an answer as heard: not read otherwise
    assert kept.text == "not right" and all(h.features["heard_as"] == 0 for h in kept.hypotheses)
    request = chooser.choose(nbest(("are not sure", 100.0)), Context("utterance", SCENE))
    assert all(h.text != "not sure" for h in request.hypotheses)  # only while a yes/no is open


def test_meaning_a_move_is_most_likely_about_the_block_the_demonstration_moves(chooser, parser):
    """While a demonstration of the red block is under way (Context.mover), a move heard with another
    colour for its theme ("the green block" for "the red block") is also read with the red block,
    and that reading wins but is less sure than the move heard plainly; a move about another block
    that the recognizer heard so in several hypotheses is not rewritten when no reading is needed."""
    demo = Context("demonstration", SCENE, n_blocks=len(SCENE), mover="red")
    heard = nbest(("the green block behind the blue block", 100.0))
    plain = chooser.choose(heard, Context("demonstration", SCENE, n_blocks=len(SCENE)))
    assert describe(plain.best.parsed)["theme"]["colours"] == ["green"]  # no mover known: as heard
    got = chooser.choose(heard, demo)
    assert got.text == "the red block behind the blue block"
    assert got.best.features["mover_repaired"] == 1 and describe(got.best.parsed)["relation"] == "behind"
    sure = chooser.choose(nbest(("the red block behind the blue block", 100.0)), demo)
    assert sure.best.features["mover_repaired"] == 0 and got.p_correct < sure.p_correct
    # the reading never stands in for a hypothesis the recognizer gave: that one keeps no penalty
    both = chooser.choose(nbest(("move the purple block in front of the yellow block", 100.0),
                                ("move the red block in front of the yellow block", 99.8)), demo)
    assert both.text == "move the red block in front of the yellow block" and both.best.features["mover_repaired"] == 0
    # the moving block named as the landmark: no reading that would name it twice
    assert all(h.features["mover_repaired"] == 0 for h in chooser.choose(
        nbest(("move the blue block next to the red block", 100.0)), demo).hypotheses)
    f = features(parser.parse("put the green block to the north of the yellow block", "demonstration"),
                 "put the green block to the north of the yellow block", demo)
    assert f["other_mover"] == 1
    assert features(parser.parse("now to its east", "demonstration"), "now to its east", demo)["other_mover"] == 0


def test_meaning_a_bare_direction_after_moves_said_of_a_block_is_read_as_said_of_it(chooser, parser):
    """"and now to its west" is often heard "west" or "the right" when its first words are lost. After the
    person said their last move relative to a block (Context.relative), a bare direction is read as said
    of that block too ("to its west"), less sure than the same words heard plainly; after a move said as a
    step, or before any move, it stays a step; a step with a count is never rewritten."""
    def ctx(relative):
        return Context("demonstration", SCENE, n_blocks=len(SCENE), mover="red", relative=relative)

    for heard, said, relation in (("west", "to its west", "west_of"), ("and now the right", "and now to its right",
                                                                       "right_of")):
        got = chooser.choose(nbest((heard, 100.0)), ctx(True))
        assert got.text == said and describe(got.best.parsed)["relation"] == relation
        assert got.best.features["form_repaired"] == 1
        plain = chooser.choose(nbest((said, 100.0)), ctx(True))
        assert plain.best.features["form_repaired"] == 0 and got.p_correct < plain.p_correct
        for relative in (False, None):
            step = chooser.choose(nbest((heard, 100.0)), ctx(relative))
            assert step.text == heard and describe(step.best.parsed).get("relation") is None
    counted = chooser.choose(nbest(("now five blocks west", 100.0)), ctx(True))
    assert counted.text == "now five blocks west" and counted.best.features["other_form"] == 0
    assert features(parser.parse("west", "demonstration"), "west", ctx(True))["other_form"] == 1
    assert features(parser.parse("west", "demonstration"), "west", ctx(False))["other_form"] == 0


def test_meaning_a_move_relative_to_no_block_in_particular_is_unlikely(chooser, parser):
    """"move it to blocks" (heard for "move it two blocks east") is a move relative to "blocks": no
    block of the six on the table; the reading with the count wins over it."""
    ctx = Context("demonstration", SCENE, n_blocks=len(SCENE))
    f = features(parser.parse("move it to blocks", "demonstration"), "move it to blocks", ctx)
    assert f["vague_landmark"] == 1
    for said in ("now to its east", "move it next to the blue one", "now two blocks north"):
        assert features(parser.parse(said, "demonstration"), said, ctx)["vague_landmark"] == 0, said
    two = Context("demonstration", ("red", "green"), n_blocks=2)  # two blocks: "the block" is the other one
    assert features(parser.parse("move it to the block", "demonstration"), "move it to the block", two)[
        "vague_landmark"] == 0
    t = nbest(("move it to blocks", 100.0), ("move it two blocks east", 99.6))
    assert chooser.choose(t, ctx).text == "move it two blocks east"


def test_meaning_a_direction_word_the_move_does_not_use_counts_against_it(chooser, parser):
    """"up" in "move it to blocks up" (heard for "move it two blocks up": a move "to" some blocks) and
    "right" in "now move it to the right on the red block" (heard for "... right of ...": a move onto
    it) take no part in their meanings; a direction word inside a path phrase ("right next to", "to
    the right of") or in the move's direction does."""
    ctx = Context("demonstration", SCENE, n_blocks=len(SCENE))
    for said in ("move it to blocks up", "now move it to the right on the red block"):
        assert features(parser.parse(said, "demonstration"), said, ctx)["unexplained"] >= 1, said
    for said in ("move it two blocks up", "now move it to the right of the red block", "now to its right",
                 "move it right next to the blue block", "move it to the left", "now two blocks up and one left",
                 "move it down"):
        assert features(parser.parse(said, "demonstration"), said, ctx)["unexplained"] == 0, said
    t = nbest(("move it to blocks up", 100.0), ("move it two blocks up", 100.0))
    assert chooser.choose(t, ctx).text == "move it two blocks up"
    t = nbest(("now move it to the right on the red block", 100.0), ("now move it to the right of the red block", 99.7))
    assert chooser.choose(t, ctx).text == "now move it to the right of the red block"


def test_meaning_the_end_of_a_demonstration_is_a_commands_words(chooser, parser):
    """"i'm done" while a demonstration is under way is its end: its words are a command's, not a
    move's words no rule covers (it lost to "i don't", read as nothing, by three idle words)."""
    ctx = Context("demonstration", SCENE, n_blocks=len(SCENE))
    f = features(parser.parse("i'm done", "demonstration"), "i'm done", ctx)
    assert f["idle_words"] == 0 and f["unexplained"] == 0
    assert chooser.choose(nbest(("i don't", 100.0), ("i'm done", 99.5)), ctx).best.meaning[-1] is True
