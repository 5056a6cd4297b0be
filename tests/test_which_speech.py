"""Spoken answers to "Which part is wrong? 1: ..., 2: ..." (the follow-up of a grouped question
answered no), decoded as the agent decodes them: the grammar of the parts (nlu.grammar.which_sentences),
Vosk's n-best read by nlu.parts.parse_parts (nlu.meaning), from real synthetic WAVs in several voices."""

import pytest

from nlu.grammar import Grammars, which_sentences
from nlu.listen import Heard, Listener
from nlu.meaning import Context, MeaningChooser, meaning, read_as
from nlu.parts import parse_parts
from paper import paper_parts

PARTS = paper_parts()
ANSWERS = ("the second", "two and three", "the first one", "number three", "all of them", "none",
           "the distance one", "the fourth")
VOICES = (("piper", 1.0), ("espeak:en-gb", 1.0), ("espeak:en-us+f3", 1.15))


def test_which_grammar_covers_the_parts_by_number_order_and_words(parser):
    phrases = set(which_sentences(PARTS))
    assert {"the second", "two and three", "the first one", "number three", "all of them", "none",
            "the distance one", "the fourth", "i don't know"} <= phrases
    assert "the fifth" not in phrases and "five" not in phrases  # four parts listed: no fifth
    assert "the stationary one" in phrases and "the green one" not in phrases  # green names two parts
    context = Context(expects="which", parts=tuple(PARTS))
    unread = [p for p in phrases if meaning(read_as(parser.parse, p, context)) == ("unknown",)]
    assert not unread  # every phrase means something to the session: parts, an answer or a command


def heard(listener, pcm):
    events = [e for i in range(0, len(pcm), 3200) for e in listener.push(pcm[i:i + 3200])] + listener.flush()
    return [e for e in events if isinstance(e, Heard)]


@pytest.mark.parametrize("voice", VOICES, ids=lambda v: f"{v[0]}@{v[1]}")
def test_spoken_which_part_answers_are_understood(vosk_recognizer, parser, utterance_wav, voice):
    from nlu.audio import load_pcm16k

    listener = Listener(vosk_recognizer, Grammars(vosk_recognizer.missing_words), chooser=MeaningChooser(parser.parse))
    got = {}
    for text in ANSWERS:
        listener.expect("which", PARTS)
        assert listener.plan().name == "which"
        hs = heard(listener, load_pcm16k(utterance_wav(text, *voice)))
        said = " ".join(h.text for h in hs)
        got[text] = (said, parse_parts(said, PARTS))
    wrong = {t: g for t, g in got.items() if g[1] != parse_parts(t, PARTS)}
    assert not wrong, wrong
