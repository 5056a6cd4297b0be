"""nlu.grammar: grammar plans by dialogue state, vocabulary checks, learned words (real Vosk model)."""

import pytest

from nlu.asr import UNK
from nlu.audio import load_pcm16k
from nlu import lexicon
from nlu.grammar import (
    Grammars, GrammarPolicyError, answer_sentences, concept_words, contracted, control_sentences, has_unk,
    idle_answers, joined_spellings, move_sentences, request_sentences, scene_colours, spoken_spelling,
)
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


@pytest.mark.parametrize("expects, name", [("utterance", "domain"), ("demonstration", "demonstration"),
                                           ("none", "domain")])
def test_grammar_domain_while_a_request_may_come(grammars, expects, name):
    plan = grammars.for_expects(expects)
    assert plan.name == name and plan.fallback_open and plan.grammar[-1] == UNK
    phrases = set(plan.grammar)
    singles = {p for p in phrases if " " not in p}
    joined = joined_spellings(all_words())
    if name == "demonstration":
        assert {"move", "red", "block", "around", "clockwise", "done"} <= singles
        # every lexicon word is in alone (any sequence stays possible), except those the model lacks
        assert singles | set(grammars.dropped) == set(all_words()) | {UNK}
        assert {"away from", "to the left of", "that is enough questions"} <= phrases
    else:
        # whole sentences only: a word alone is there only as a sentence of its own (a command, "done",
        # a plain answer: a yes said when nothing was asked is heard as one)
        assert not {"move", "red", "block", "around", "clockwise"} & singles
        assert singles <= set(control_sentences()) | set(move_sentences()) | set(idle_answers()) | {UNK}
        assert {"yes", "no", "yeah", "sure", "not really", "yes it does", "no it doesn't"} <= phrases
    # the generated request sentences give the domain's word orders
    assert {spoken_spelling(s, joined) for s in request_sentences()} - phrases <= {
        spoken_spelling(s, joined) for s in request_sentences() if set(s.split()) & set(grammars.dropped)}
    # words the lexicon also writes apart only in their one-word spelling
    assert not any(" clock wise" in p or "north east" in p for p in phrases)
    assert any(" clockwise" in p for p in phrases)


def test_grammar_request_sentences_name_the_blocks_on_the_table(grammars):
    """With the scene's colours the request grammar names those blocks; each other colour of the
    lexicon comes once (a block that is not there can still be named), and the plan is kept per scene."""
    scene = ("red", "green", "blue")
    plan = grammars.for_expects("utterance", colours=scene)
    assert plan is grammars.for_expects("utterance", colours=("blue", "green", "red")) is grammars.domain(scene)
    everywhere = grammars.domain()
    assert plan is not everywhere
    colours = [p for e in lexicon.COLOURS for p in e.phrases]

    def naming(phrases, colour):
        return sum(f" {colour} " in f" {p} " for p in phrases)

    there = min(naming(plan.grammar, c) for c in scene)
    for c in colours:
        assert naming(everywhere.grammar, c) >= 20, c
        if c not in scene:  # in one request sentence (and the commands and steps that name any block)
            assert 1 <= naming(plan.grammar, c) <= there / 5, (c, naming(plan.grammar, c), there)
            assert naming(request_sentences(colours=scene_colours(scene)), c) == 1, c
    assert any(" one around the " in p and p.endswith(" one") for p in plan.grammar)  # "the red one"
    assert scene_colours(("grey",)) == ("grey", "gray") and scene_colours(()) == tuple(colours)
    demo = grammars.for_expects("demonstration", colours=scene)
    assert demo is grammars.demonstration(("green", "red", "blue")) and demo is not grammars.demonstration()
    assert naming(demo.grammar, "yellow") < min(naming(demo.grammar, c) for c in scene) / 5
    assert {"yellow", "red", "block", "around"} <= set(demo.grammar)  # the lexicon's words alone, as before


def test_grammar_request_sentences_cover_the_lexicon():
    sentences = request_sentences()
    assert len(sentences) == len(set(sentences)) and sentences == request_sentences()  # deterministic
    text = " \n ".join(f" {s} " for s in sentences)
    for table in (lexicon.PATHS, lexicon.COLOURS, lexicon.MANNERS, lexicon.SHAPES):
        for entry in table:
            for phrase in entry.phrases:
                assert f" {phrase.replace('-', ' ')} " in text, phrase
    for verb in lexicon.VERBS:
        for form in verb.forms:
            assert any(s.startswith(form + " ") for s in sentences), form
    # a learned word is used as a path
    assert "move the red block zigzag the green block" not in sentences
    assert any(" zigzag the " in s for s in request_sentences(["zigzag"]))
    # and "[unk]" where a new word may come
    assert any(s.startswith("[unk] the ") for s in sentences) and any(" block [unk] the " in s for s in sentences)


def test_grammar_goals_have_counts():
    sentences = set(request_sentences())
    for n in ("two", "three", "four", "five", "six", "seven", "eight", "nine", "ten"):
        for shape in ("stack", "row", "tower", "line"):
            assert any(f"a {shape} of {n} blocks" in s for s in sentences), (shape, n)
        assert f"stack {n} blocks" in sentences and f"line up {n} blocks" in sentences
    assert any(s.startswith("stack the ") and " and " in s for s in sentences)


def test_grammar_answers_as_people_say_them():
    said = set(answer_sentences())
    for phrase in ("yes", "yeah", "sure", "nope", "not really", "i think so", "sometimes", "it depends", "skip",
                   "i don't know", "i'm not sure", "that's right", "yes it does", "no it doesn't", "no that's wrong",
                   "no it goes the other way", "no it moves closer", "yes but slowly", "that's enough",
                   "that's enough questions", "show me again", "stop"):
        assert phrase in said, phrase
    assert contracted("i do not know") == "i don't know" and contracted("yes it is") == "yes it is"


def test_grammar_controls_and_moves():
    controls = set(control_sentences(["wiggle"]))
    for phrase in ("stop", "show me again", "what do you know", "forget around", "forget wiggle",
                   "what does around mean", "that's enough", "help"):
        assert phrase in controls, phrase
    moves = set(move_sentences())
    for phrase in ("now to its east", "then to its north", "move it to the west of the green block",
                   "now two blocks up", "move it three blocks to the left", "done"):
        assert phrase in moves, phrase


def test_grammar_plans_hold_their_sentences(grammars):
    joined = joined_spellings(all_words())
    domain, demo, yes_no = (set(grammars.for_expects(e).grammar) for e in ("utterance", "demonstration", "yes_no"))
    assert {"make a stack of four blocks", "forget around", "what do you know", "show me again"} <= domain
    assert {"now to its east", "now two blocks up", "done", "forget around"} <= demo
    assert {"no that's wrong", "no it goes the other way", "skip", "that's enough"} <= yes_no
    assert spoken_spelling("now north east", joined) == "now northeast" and "now northeast" in demo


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
    assert after is not before
    assert any(" zigzag the " in p for p in after.grammar)  # and in the request sentences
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


@pytest.mark.parametrize("text, voice", [
    ("could you slide the red one around the blue block clockwise", "espeak:en-us"),
    ("push the orange cube away from the purple one", "espeak:en-gb"),
    ("please move it past the red block", "piper"),
])
def test_grammar_domain_decodes_requests_worded_unlike_its_sentences(vosk_recognizer, grammars, utterance_wav,
                                                                     parser, text, voice):
    """What counts is the meaning: a filler heard as another ("could you" as "can you", which
    the grammar's other sentences make likelier) is not an error; a content word lost is."""
    from nlu.meaning import meaning

    assert text not in request_sentences()
    heard = decode(vosk_recognizer, load_pcm16k(utterance_wav(text, voice=voice)), grammars.domain())
    assert not heard.fell_back
    said, got = text.split(), heard.text.split()
    assert len(got) == len(said) and sum(a != b for a, b in zip(said, got)) <= 1, heard.text
    assert meaning(parser.parse(heard.text, "utterance")) == meaning(parser.parse(text, "utterance")), heard.text


def test_grammar_domain_falls_back_on_a_new_word(vosk_recognizer, grammars, utterance_wav):
    # "wiggle" is in the model's vocabulary but not in the lexicon: [unk], then the open model
    assert not lexicon.is_known_word("wiggle")
    heard = decode(vosk_recognizer, load_pcm16k(utterance_wav("wiggle the red block next to the green block")),
                   grammars.domain())
    assert heard.fell_back and heard.text == "wiggle the red block next to the green block"


def test_grammar_between_two_blocks_is_heard_with_both(vosk_model_dir, utterance_wav, parser):
    """A spoken "between the blue block and the red block" kept one block: no request sentence had
    "block and the ...", so "and" was heard "in" (piper) or "on" (espeak-ng's en-gb), and the
    request named one block ("between the blue block in the red block"). Decoded as the agent does
    (`showme transcribe --as request`: the scene's colours, n-best read for meaning), both are heard."""
    import io
    import json

    from agent.commands.transcribe import transcribe

    said = {"slide the green block between the blue block and the red block": "piper",
            "push the blue one between the red one and the green one": "espeak:en-gb"}
    files = [str(utterance_wav(text, voice=voice)) for text, voice in said.items()]
    out = io.StringIO()
    assert transcribe(files, as_="request", as_json=True, vosk_model=str(vosk_model_dir), out=out) == 0
    for row, text in zip((json.loads(line) for line in out.getvalue().splitlines()), said):
        roles = [a["role"] for a in row["meaning"]["args"]]
        assert roles == ["theme", "landmark", "landmark2"], row["text"]
        assert parser.parse(row["text"]).predicate.landmarks == parser.parse(text).predicate.landmarks, row["text"]
    from nlu.meaning import ground_readings

    assert ground_readings("move it between the red block on the green block") == \
        ["move it between the red block and the green block"]
    assert ground_readings("move it onto the red block on the green block") == []
