"""A command said aloud ("what do you know", "stop", "show me again", "forget around") is understood
in every dialogue state the agent decodes by: a request may come, a demonstration is awaited, a
yes/no question is open, "Which part is wrong?" was asked. Real synthetic WAVs (tests/speechgen.py),
decoded as the agent decodes them (nlu.listen.Listener with the grammar of the state and the meaning
chooser), compared by meaning with the same words typed."""

import pytest

from nlu.grammar import Grammars
from nlu.listen import Heard, Listener
from nlu.meaning import Context, MeaningChooser, meaning, read_as
from paper import paper_parts

PARTS = tuple(paper_parts())
CONTROLS = ("what do you know", "show me what you know", "stop", "show me again", "forget around")
STATES = ("utterance", "demonstration", "yes_no", "which")
VOICES = (("piper", 1.0), ("espeak:en-gb", 1.0))


@pytest.mark.parametrize("voice", VOICES, ids=lambda v: f"{v[0]}@{v[1]}")
def test_spoken_commands_are_understood_in_every_dialogue_state(vosk_recognizer, parser, utterance_wav, voice):
    from nlu.audio import load_pcm16k

    chooser = MeaningChooser(parser.parse)
    grammars = Grammars(vosk_recognizer.missing_words)
    grammars.learn(["around"])  # "forget X" names a learned action
    wrong = {}
    for text in CONTROLS:
        pcm = load_pcm16k(utterance_wav(text, *voice))
        for state in STATES:
            listener = Listener(vosk_recognizer, grammars, chooser=chooser)
            listener.expect(state, PARTS if state == "which" else ())
            events = [e for i in range(0, len(pcm), 3200) for e in listener.push(pcm[i:i + 3200])] + listener.flush()
            said = " ".join(e.text for e in events if isinstance(e, Heard))
            context = Context(expects=state, parts=PARTS)
            want = meaning(read_as(parser.parse, text, context))
            assert want[0] == "command", (text, want)
            if meaning(read_as(parser.parse, said, context)) != want:
                wrong[(text, state)] = said
    assert not wrong, wrong
