"""A person's correction of a misheard request ("no, I said around the green block"): nlu.correct, the
correction grammar, the Listener's second reading of a reply to "Did you say ...?" and the gate's splice."""

import sys
from pathlib import Path

import pytest

from nlu.asr import Alternative, Transcript, Word
from nlu.audio import load_pcm16k
from nlu.correct import correction_fragment, correction_sentences, splice
from nlu.grammar import Grammars
from nlu.listen import ConfirmGate, Heard, Listener, did_you_say

sys.path.insert(0, str(Path(__file__).resolve().parent))
import speechgen  # noqa: E402


def transcript(*pairs):
    words = tuple(Word(w, c, i * 0.3, i * 0.3 + 0.25) for i, (w, c) in enumerate(pairs))
    return Transcript(text=" ".join(w for w, _ in pairs), words=words, confidence=sum(c for _, c in pairs) / len(pairs))


@pytest.mark.parametrize("text, fragment", [
    ("no, I said around the green block", "around the green block"),
    ("no around", "around"),
    ("I meant the red one", "the red one"),
    ("no no i said move the red block around the green block", "move the red block around the green block"),
    ("no", None), ("nope", None), ("around the green block", None), ("yes it does", None),
])
def test_correct_fragment_is_what_follows_the_no(text, fragment):
    assert correction_fragment(text) == fragment


@pytest.mark.parametrize("heard, fragment, fixed", [
    ("move the red block along the green block", "around the green block", "move the red block around the green block"),
    ("move the red block along the green block", "around", "move the red block around the green block"),
    ("move violet block along green block", "around the green block", "move violet block around the green block"),
    ("move the violet block around the green block", "the red block", "move the red block around the green block"),
    ("move the leftward around the green one", "the red block", "move the red block around the green one"),
    ("delete one one", "move the red block around the green block", "move the red block around the green block"),
    # nothing that says which block or which way, or two blocks in one: no correction
    ("move the red block along the green block", "the one", None),
    ("move the red block along the green block", "yellow green block", None),
])
def test_correct_splice_puts_the_fragment_in_place_of_what_it_restates(parser, heard, fragment, fixed):
    assert splice(heard, fragment, parser.parse) == fixed


def test_correct_splice_replaces_the_least_sure_colour_when_either_could_be_meant(parser):
    """"no, the red block" after "move the violet block around the green block": the block the recognizer was
    less sure of is the one put right."""
    heard = "move the violet block around the green block"
    conf = {2: 0.9, 6: 0.3}
    assert splice(heard, "the red block", parser.parse, lambda i: conf.get(i, 0.8)) == \
        "move the violet block around the red block"
    conf = {2: 0.3, 6: 0.9}
    assert splice(heard, "the red block", parser.parse, lambda i: conf.get(i, 0.8)) == \
        "move the red block around the green block"


def test_correct_sentences_name_the_blocks_on_the_table():
    s = correction_sentences(["red", "green"])
    assert "no i said around the red block" in s or "no i said around the green block" in s
    assert "no the red one" in s and "no i said the green block" in s
    assert not any("purple" in x for x in s)


def test_correct_gate_puts_a_misheard_request_right_and_asks_about_it(parser):
    """"Did you say: move the red block along the green block?" - "no, I said around the green block": the gate
    does not ask to say it all again; it says what it now takes the request to be ("Did you say: move the red
    block around the green block?"), and a yes forwards that. Without a parser it is a plain no."""
    doubtful = Heard(transcript(("move", 0.9), ("the", 0.9), ("red", 0.9), ("block", 0.9), ("along", 0.3),
                                ("the", 0.9), ("green", 0.9), ("block", 0.9)))
    said = "no i said around the green block"
    alt = Alternative(said, -1.0, 0.9, tuple(Word(w, 0.9, i * 0.3, i * 0.3 + 0.25) for i, w in enumerate(said.split())))
    correction = Heard(Transcript(text=said, words=alt.words, confidence=0.9, alternatives=(alt,)), corrects=True)

    gate = ConfirmGate(parse=parser.parse)
    assert gate.hear(doubtful).say == did_you_say("move the red block along the green block")
    assert gate.corrects  # the open question is about a request: the listener may read a correction
    r = gate.hear(correction)
    assert r.forward is None and r.say == did_you_say("move the red block around the green block"), r
    r = gate.hear(Heard(transcript(("yes", 1.0))))
    assert r.forward is not None and r.forward.text == "move the red block around the green block"

    plain = ConfirmGate()
    plain.hear(doubtful)
    assert not plain.corrects
    assert plain.hear(correction).forward is None and plain.pending is None


def test_correct_listener_reads_a_spoken_correction_with_the_correction_grammar(vosk_recognizer, utterance_wav,
                                                                                parser):
    """While a "Did you say ...?" about a request is open (corrects), "no, I said around the green block" is
    decoded again with the correction grammar and heard as a correction (the yes/no grammar alone has no "i
    said" and no block); a plain "no" stays a no."""
    from nlu.meaning import MeaningChooser

    grammars = Grammars(vosk_recognizer.missing_words)
    for text, corrects in (("no i said around the green block", True), ("no", False)):
        pcm = load_pcm16k(utterance_wav(text))
        listener = Listener(vosk_recognizer, grammars, chooser=MeaningChooser(parser.parse))
        listener.expect("yes_no", also="utterance", corrects=True)
        heard = speechgen.heard_in(listener, pcm)
        assert heard.corrects is corrects, heard.text
        if corrects:
            assert heard.plan == "correction" and correction_fragment(heard.text) == "around the green block"


def test_correct_session_takes_the_request_as_the_person_puts_it_right(make_session):
    """Asked to show what "along" means after "move the red block along the green block" was taken (misheard or
    mistyped), "no, I said around the green block" makes the agent take the request put right, from the start:
    it now asks what "around" means. A "no" that puts nothing right is still only a no."""
    s = make_session()
    r = s.handle_text("move the red block along the green block")
    assert "along" in r.acts[-1].text and s.state.value == "await_demo", r.acts[-1].text
    r = s.handle_text("no")
    assert "along" in r.acts[-1].text and s.request_text == "move the red block along the green block"
    for said in ("no, I said around the green block", "i said around the green block"):
        s = make_session(sid=said[:2])
        s.handle_text("move the red block along the green block")
        r = s.handle_text(said)
        assert "around" in r.acts[-1].text and "along" not in r.acts[-1].text, r.acts[-1].text
        assert s.request_text == "move the red block around the green block" and s.state.value == "await_demo"


def test_correct_a_correction_heard_as_a_move_is_read_as_the_correction_and_asked_about(
        vosk_recognizer, parser, tmp_path):
    """Asked to show "along" (the request taken, misheard), "no, I said around the green block" in an en-gb
    voice in pink noise is heard by the demonstration grammar as a move, "the south of the green block",
    and was taken as one ("the red block is there already"). The correction grammar hears it whole and
    scores it higher, with "I said", which no move has: it is read as the correction (displaced: the
    move's words), and the gate asks about the request put right instead of acting on it. A move said
    in the same voice and noise stays a move."""
    from agent.voice import scene_context
    from nlu.meaning import MeaningChooser

    voice, cond = speechgen.lesson_voices(12)[11]
    assert (voice.family, cond) == ("en-gb", "pink10")
    grammars = Grammars(vosk_recognizer.missing_words)
    chooser = MeaningChooser(parser.parse)

    def hear(text):
        listener = Listener(vosk_recognizer, grammars, chooser=chooser, context=scene_context)
        listener.expect("demonstration", corrects=True)
        return speechgen.heard_in(listener, load_pcm16k(speechgen.lesson_wav(tmp_path, voice, cond, text)))

    heard = hear("no i said around the green block")
    assert heard.corrects and heard.displaced, (heard.text, heard.displaced)
    assert correction_fragment(heard.text) == "around the green block"
    move = hear("now to its east")
    assert not move.corrects and not move.displaced and move.choice.best.meaning[0] == "move", move.text

    said = "move the red block along the green block"
    words = transcript(*[(w, 0.95) for w in said.split()]).words
    t = Transcript(text=said, words=words, confidence=0.95, alternatives=(Alternative(said, 0.0, 1.0, words),))
    taken = Heard(t, choice=chooser.choose(t, scene_context("utterance")))
    gate = ConfirmGate(parse=parser.parse)
    assert gate.hear(taken).forward is not None and gate.took_request
    r = gate.hear(heard)
    assert r.forward is None and r.say == did_you_say("move the red block around the green block"), r
    # confirmed, the correction goes on as said: the session puts its request right (Session._put_right)
    assert gate.hear(Heard(transcript(("yes", 1.0)))).forward.text == heard.text
