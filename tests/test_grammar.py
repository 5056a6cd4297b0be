"""nlu.grammar: grammar plans by dialogue state, vocabulary checks, learned words (real Vosk model)."""

import pytest

from nlu.asr import UNK
from nlu.audio import load_pcm16k
from nlu.grammar import Grammars, GrammarPolicyError, concept_words, has_unk
from nlu.lexicon import all_words
from nlu.listen import decode


@pytest.fixture
def grammars(vosk_recognizer):
    return Grammars(vosk_recognizer.missing_words)


def test_grammar_yes_no_while_verifying(grammars):
    plan = grammars.for_expects("yes_no")
    assert plan.name == "yes_no" and plan.fallback_open
    assert {"yes", "no", "nope", "i don't know", "that's enough questions", UNK} <= set(plan.grammar)
    assert plan.grammar[-1] == UNK


@pytest.mark.parametrize("expects", ["utterance", "demonstration", "none"])
def test_grammar_domain_while_a_request_may_come(grammars, expects):
    plan = grammars.for_expects(expects)
    assert plan.name == "domain" and plan.fallback_open
    words = set(plan.grammar)
    assert UNK in words and {"move", "red", "block", "around", "clockwise", "done"} <= words
    # every lexicon word is in, except those the model lacks, which are left out
    assert words | set(grammars.dropped) == set(all_words()) | {UNK}
    assert all(" " not in w for w in plan.grammar)


def test_grammar_words_missing_from_the_model_are_left_out(vosk_recognizer, grammars):
    assert grammars.learn(["blorptastic around"])
    plan = grammars.domain()
    assert "blorptastic" in grammars.dropped and "blorptastic" not in plan.grammar
    vosk_recognizer.check_grammar(plan.grammar)  # what is left is all in the vocabulary


def test_grammar_rebuilt_when_a_word_is_learned(grammars):
    before = grammars.domain()
    assert "zigzag" not in before.grammar
    assert grammars.learn(["slide zigzag", "around"])
    after = grammars.domain()
    assert "zigzag" in after.grammar and after is not before
    assert not grammars.learn(["around", "zigzag"])  # nothing new: no rebuild
    assert grammars.domain() is after


def test_grammar_unknown_expects_is_an_error(grammars):
    with pytest.raises(GrammarPolicyError, match="expects must be one of utterance, yes_no"):
        grammars.for_expects("maybe")


@pytest.mark.parametrize("names, words", [(["away_from", "slide around clockwise"], ("away", "from", "slide", "around", "clockwise"))])
def test_grammar_concept_words(names, words):
    assert concept_words(names) == words


def test_grammar_domain_decodes_the_request(vosk_recognizer, grammars, speech_wavs):
    heard = decode(vosk_recognizer, load_pcm16k(speech_wavs["request"]), grammars.domain())
    # every content word, in order; an article may be swallowed (seen once in a full run)
    content = [w for w in heard.text.split() if w not in ("the", "a")]
    assert content == ["move", "red", "block", "around", "green", "block"], heard.text
    assert not heard.fell_back and not has_unk(heard.transcript.text)


def test_grammar_unk_falls_back_to_the_open_model(vosk_recognizer, grammars, speech_wavs):
    heard = decode(vosk_recognizer, load_pcm16k(speech_wavs["request"]), grammars.yes_no())
    assert heard.fell_back
    assert {"red", "green", "around"} <= set(heard.text.split())
