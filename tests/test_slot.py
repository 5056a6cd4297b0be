"""One word that keeps being misheard, asked about alone (nlu.slot): the candidates come from the hearings and
from what the recognizer is known to hear for a word; the gate asks "Did you say around or below?" after a no,
reads the one-word answer with a grammar of those words, and goes on with the request put right."""

import sys
from pathlib import Path

import pytest

from nlu.asr import Alternative, Transcript, Word
from nlu.audio import load_pcm16k
from nlu.grammar import Grammars
from nlu.listen import ConfirmGate, Heard, Listener, did_you_say
from nlu.meaning import Choice, Hypothesis
from nlu.slot import Hearing, SlotQuestion, ask, question_text, read_answer, slots_of

sys.path.insert(0, str(Path(__file__).resolve().parent))
import speechgen  # noqa: E402


def test_slot_slots_of_a_request_are_its_path_and_its_two_blocks():
    s = slots_of("move the red block in front of the green one")
    assert s["path"][:2] == ("in_front_of", "in front of") and s["path"][2:] == (4, 7)
    assert s["theme"][:2] == ("red", "red") and s["landmark"][:2] == ("green", "green")
    assert slots_of("move violet block along green block")["theme"][0] == "purple"


def test_slot_candidates_come_from_the_hearings_and_what_a_word_is_heard_for():
    """The path the hearings disagree on is asked about; the reading the person turned down is not offered
    again; "along" brings "around" (nlu.heard_as: how "around" is often heard), not a fixed list."""
    hs = [Hearing("move the red block along the green block", 0.7, rejected=True),
          Hearing("move the red block below the green block", 0.2),
          Hearing("move the red block past the green one", 0.1)]
    q = ask(hs)
    assert q.slot == "path" and set(q.candidates) == {"around", "below", "past"}
    assert q.filled("around") == "move the red block around the green block"
    assert ask(hs, heard_as={}).candidates == ("below", "past")  # without the table: the hearings only
    # one hearing turned down: the one word it is known to be heard for is left
    assert ask([Hearing("move the red block along the green block", 1.0, rejected=True)]).candidates == ("around",)
    assert ask([Hearing("move the red block along the green block", 1.0, rejected=True)], heard_as={}) is None
    assert ask([Hearing("cancel", 1.0)]) is None
    # a block: "violet" is how "the red" is heard; the path settled already is skipped
    q = ask([Hearing("move violet block around green block", 1.0)], skip=("path",))
    assert q.slot == "theme" and q.candidates == ("violet", "red")
    assert ask([Hearing("move violet block around green block", 1.0)], skip=("path",), colours=("red", "green")) \
        .candidates == ("red",)  # no violet block on the table


def test_slot_question_is_plain_english_and_the_answer_is_read_among_the_words_offered():
    q = SlotQuestion("path", "move the red block along the green block", (4, 5), ("around", "below", "past"),
                     (1.0, 0.5, 0.2))
    assert question_text(q) == ("Sorry, I keep mishearing one word: move the red block ... the green block. "
                                "Did you say around, below or past?")
    assert question_text(q, again=True) == "Please say just one word: around, below or past."
    assert read_answer([("around", 0.6), ("i said below", 0.3), ("[unk]", 0.1)], q) == ("around", pytest.approx(2 / 3))
    assert read_answer([("none of those", 0.9)], q)[0] == "none"
    assert read_answer([("[unk]", 1.0)], q) == (None, 0.0)
    assert q.without("around").candidates == ("below", "past")


def _doubtful(texts_shares, p=0.3):
    """A request heard unsurely: its n-best readings (text, share) read as requests."""
    import math

    hyps = tuple(Hypothesis(t, math.log(s), None, ("request", t), {}, math.log(s)) for t, s in texts_shares)
    text = texts_shares[0][0]
    return Heard(Transcript(text=text, words=tuple(Word(w, 0.5, i * 0.3, i * 0.3 + 0.2)
                                                   for i, w in enumerate(text.split()))),
                 choice=Choice(hyps[0], hyps, texts_shares[0][1], p))


def _slot_reply(*alts):
    return Heard(Transcript(text=alts[0][0], alternatives=tuple(Alternative(t, 0.0, p, ()) for t, p in alts)),
                 plan="slot")


def test_slot_gate_asks_about_the_one_word_after_a_no_and_goes_on_with_the_answer(parser):
    """"Did you say: move the red block along the green block?" - "no" - "Sorry, I keep mishearing one word:
    ... Did you say around or below?" - "around" - "Did you say: move the red block around the green block?" -
    "yes": forwarded. A no to that turns the word down, and the other one is asked about."""
    gate = ConfirmGate(parse=parser.parse)
    r = gate.hear(_doubtful([("move the red block along the green block", 0.8),
                             ("move the red block below the green block", 0.2)]))
    assert r.say == did_you_say("move the red block along the green block")
    r = gate.hear(Heard(Transcript(text="no")))
    assert r.expects == "slot" and gate.expects == "slot" and set(gate.slot_words) == {"around", "below"}, r
    assert "along" not in gate.slot_words  # turned down
    assert r.say.startswith("Sorry, I keep mishearing one word: move the red block ... the green block.")
    r = gate.hear(_slot_reply(("around", 0.7), ("below", 0.3)))
    assert r.say == did_you_say("move the red block around the green block") and r.expects == "yes_no"
    r = gate.hear(Heard(Transcript(text="no")))  # not around after all: the word left
    assert r.say == did_you_say("move the red block below the green block"), r
    r = gate.hear(Heard(Transcript(text="yes")))
    assert r.forward is not None and r.forward.text == "move the red block below the green block"
    assert gate.hearings == [] and gate.expects is None

    # "none of those": the request again, please; nothing heard: asked once more, then "did not catch"
    gate = ConfirmGate(parse=parser.parse)
    gate.hear(_doubtful([("move the red block along the green block", 0.8), ("move the red block past it", 0.2)]))
    gate.hear(Heard(Transcript(text="no")))
    assert gate.hear(_slot_reply(("none of those", 1.0))).say == "Sorry. Please say it again."
    gate = ConfirmGate(parse=parser.parse)
    gate.hear(_doubtful([("move the red block along the green block", 0.8),
                         ("move the red block below the green block", 0.2)]))
    gate.hear(Heard(Transcript(text="no")))
    r = gate.hear(_slot_reply(("[unk]", 1.0)))
    assert r.say.startswith("Please say just one word:") and r.expects == "slot"
    assert "did not catch" in gate.hear(_slot_reply(("[unk]", 1.0))).say

    # without a parser (no correction, no slot) the old behaviour: a no asks to say it again
    plain = ConfirmGate()
    plain.hear(_doubtful([("move the red block along the green block", 1.0)]))
    assert plain.hear(Heard(Transcript(text="no"))).expects != "slot"


def test_slot_listener_decodes_a_spoken_one_word_answer_with_the_words_offered(vosk_recognizer, utterance_wav):
    """The answer "around" (real audio, real Vosk) is decoded with a grammar of the words offered only."""
    grammars = Grammars(vosk_recognizer.missing_words)
    pcm = load_pcm16k(utterance_wav("around"))
    listener = Listener(vosk_recognizer, grammars)
    listener.expect("slot", ("along", "around", "below"), also="utterance")
    assert listener.plan().name == "slot" and "around" in listener.plan().grammar
    assert "move the red block around the green block" not in listener.plan().grammar
    heard = speechgen.heard_in(listener, pcm)
    assert heard.plan == "slot" and heard.text == "around"
    q = SlotQuestion("path", "move the red block along the green block", (4, 5), ("along", "around", "below"),
                     (1.0, 1.0, 1.0))
    assert read_answer([(a.text, a.posterior) for a in heard.transcript.alternatives], q)[0] == "around"


def test_slot_the_lessons_teacher_answers_the_word_it_said_in_that_place():
    frame = "move the red block ... the green block"
    ask_path = f"Sorry, I keep mishearing one word: {frame}. Did you say along, below or around?"
    assert speechgen.slot_answer(ask_path, frame) == "around"
    assert speechgen.slot_answer("Please say just one word: along or below.", frame) == "none of those"
    frame = "move violet block ... green block"
    assert speechgen.slot_answer(f"Sorry, I keep mishearing one word: {frame}. Did you say around or past?",
                                 frame) == "around"  # the word in that place, though the block is wrong too
    frame = "move ... block around green block"
    assert speechgen.slot_answer(f"Sorry, I keep mishearing one word: {frame}. Did you say violet or red?",
                                 frame) == "red"


def test_slot_listener_reads_a_request_said_again_instead_of_the_word_as_a_request(vosk_recognizer, utterance_wav,
                                                                                  parser):
    """Asked "Did you say along or below?", a person may say the whole request again: a reply that holds none of
    the words offered is read again as the dialogue expects behind the question (a request), not as a word."""
    from nlu.meaning import MeaningChooser

    grammars = Grammars(vosk_recognizer.missing_words)
    pcm = load_pcm16k(utterance_wav("move the red block around the green block"))
    listener = Listener(vosk_recognizer, grammars, chooser=MeaningChooser(parser.parse))
    listener.expect("slot", ("along", "below"), also="utterance")
    heard = speechgen.heard_in(listener, pcm)
    assert heard.plan != "slot" and heard.choice is not None and heard.choice.best.meaning[0] == "request", heard.text
    assert "around" in heard.text
