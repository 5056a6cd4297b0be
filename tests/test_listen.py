"""nlu.listen: the streaming front end (VAD -> Vosk with the dialogue's grammar) and the confirmation gate."""

import pytest

from agent.bus.messages import Modality
from nlu.asr import Transcript, Word
from nlu.audio import load_pcm16k
from nlu.grammar import Grammars
from nlu.lexicon import VERB_FORMS
from nlu.listen import (
    NOT_CAUGHT, SAY_AGAIN, ConfidencePolicy, ConfirmGate, Heard, Listener, Partial, assess, is_key_word,
)

CHUNK = 3200  # 100 ms of 16 kHz s16, as on the bus


def stream(listener, pcm, chunk=CHUNK):
    events = []
    for i in range(0, len(pcm), chunk):
        events += listener.push(pcm[i:i + chunk])
    return events + listener.flush()


def heard_of(events):
    return [e for e in events if isinstance(e, Heard)]


def silence(seconds):
    return bytes(2 * int(16000 * seconds))


def content(text):
    """The words but 'the' (Vosk drops or adds a short 'the' depending on chunking)."""
    return [w for w in text.split() if w != "the"]


def transcript(*pairs):
    words = tuple(Word(w, c, i * 0.3, i * 0.3 + 0.25) for i, (w, c) in enumerate(pairs))
    conf = sum(c for _, c in pairs) / len(pairs) if pairs else 0.0
    return Transcript(text=" ".join(w for w, _ in pairs), words=words, confidence=conf)


@pytest.fixture
def listener(vosk_recognizer):
    return Listener(vosk_recognizer, Grammars(vosk_recognizer.missing_words))


@pytest.mark.parametrize("expects, key, text, plan", [
    ("utterance", "request", "move the red block around the green block", "domain"),
    ("yes_no", "yes", "yes", "yes_no"),
    ("yes_no", "no", "no", "yes_no"),
])
def test_listen_streams_an_utterance_with_the_grammar_of_expects(listener, speech_wavs, expects, key, text, plan):
    listener.expect(expects)
    events = stream(listener, load_pcm16k(speech_wavs[key]))
    (h,) = heard_of(events)
    assert (content(h.text), h.plan, h.fell_back) == (content(text), plan, False)
    assert 0 <= h.start_sample < h.end_sample  # the 0.5 s preroll reaches back before the 0.3 s of silence
    d = h.to_input()
    assert d.modality is Modality.SPEECH and d.text == h.text and 0 < d.confidence <= 1
    if key == "request":
        assert any(isinstance(e, Partial) and e.text for e in events)


def test_listen_two_utterances_in_one_stream(listener, speech_wavs):
    pcm = silence(0.5) + load_pcm16k(speech_wavs["yes"]) + silence(1.0) + load_pcm16k(speech_wavs["no"]) + silence(1.0)
    listener.expect("yes_no")
    hs = heard_of(stream(listener, pcm))
    assert [h.text for h in hs] == ["yes", "no"]
    assert hs[0].end_sample <= hs[1].start_sample


@pytest.mark.parametrize("chunk", [640, 3200, 16000])
def test_listen_chunk_size_does_not_change_the_result(listener, speech_wavs, chunk):
    listener.expect("utterance")
    (h,) = heard_of(stream(listener, load_pcm16k(speech_wavs["request"]), chunk))
    assert content(h.text) == ["move", "red", "block", "around", "green", "block"]


def test_listen_grammar_fixed_when_the_utterance_starts(listener, speech_wavs):
    pcm = load_pcm16k(speech_wavs["yes"])
    listener.expect("yes_no")
    events = []
    half = len(pcm) // 2 - (len(pcm) // 2) % 2
    events += listener.push(pcm[:half])
    listener.expect("utterance")  # mid-utterance: applies to the next one
    events += listener.push(pcm[half:]) + listener.flush()
    (h,) = heard_of(events)
    assert h.plan == "yes_no" and listener.plan().name == "domain"


def test_listen_new_word_falls_back_to_the_open_model(listener, speech_wavs):
    listener.expect("yes_no")  # a request while a yes/no is expected: "[unk]", then the open model
    (h,) = heard_of(stream(listener, load_pcm16k(speech_wavs["request"])))
    assert h.fell_back and {"red", "green", "around"} <= set(h.text.split())


def test_listen_silence_hears_nothing(listener):
    assert stream(listener, silence(2.0)) == []


def test_listen_odd_chunk_is_an_error(listener):
    from nlu.asr import AsrError

    with pytest.raises(AsrError, match="even number of bytes"):
        listener.push(b"\x00\x01\x02")


# --- the confirmation policy ------------------------------------------------------------------

@pytest.mark.parametrize("pairs, confident, reason", [
    ([("move", 0.9), ("the", 0.4), ("red", 0.95), ("block", 0.9)], True, "ok"),
    ([("move", 0.45), ("the", 0.5), ("red", 0.9), ("block", 0.9)], True, "ok"),       # verbs are not key words
    ([("move", 0.9), ("the", 0.9), ("red", 0.45), ("block", 0.9)], False, "low_word"),  # a colour is
    ([("around", 0.3), ("the", 0.95), ("green", 0.95), ("block", 0.95)], False, "low_word"),
    ([("zigzag", 0.4), ("the", 0.9), ("red", 0.9), ("block", 0.9)], False, "low_word"),  # a new word
    ([("yes", 0.55)], False, "low_mean"),
    ([("move", 0.5), ("red", 0.6), ("block", 0.55)], False, "low_mean"),
    ([("[unk]", 0.9)], False, "empty"),
    ([], False, "empty"),
])
def test_listen_policy_on_crafted_transcripts(pairs, confident, reason):
    verdict = assess(transcript(*pairs))
    assert (verdict.is_confident, verdict.reason) == (confident, reason)


def test_listen_policy_thresholds_are_checked():
    with pytest.raises(ValueError, match="min_mean must be in"):
        ConfidencePolicy(min_mean=1.5)
    with pytest.raises(ValueError, match="min_move must be in"):
        ConfidencePolicy(min_move=-0.1)


def test_listen_policy_a_move_has_its_own_threshold():
    """A demonstration move is confirmed below CONFIRM_MOVE_BELOW (chosen on the tuning moves: right moves
    confirmed at most 10% of the time), an answer below CONFIRM_ANSWER_BELOW, anything else below CONFIRM_BELOW."""
    from nlu.meaning import CONFIRM_ANSWER_BELOW, CONFIRM_BELOW, CONFIRM_MOVE_BELOW

    policy = ConfidencePolicy()
    assert CONFIRM_MOVE_BELOW < CONFIRM_BELOW
    assert policy.least_meaning(("move", None, "east_of", None, None, None, False)) == CONFIRM_MOVE_BELOW
    assert policy.least_meaning(("answer", "yes", False)) == CONFIRM_ANSWER_BELOW
    assert policy.least_meaning(("request",)) == policy.least_meaning(None) == CONFIRM_BELOW


@pytest.mark.parametrize("word, key", [("red", True), ("clockwise", True), ("yes", True), ("the", False),
                                        ("move", False), ("block", False), ("zigzag", True)])
def test_listen_key_words(word, key):
    assert is_key_word(word) is key


def test_listen_gate_forwards_a_confident_utterance():
    gate = ConfirmGate()
    r = gate.hear(Heard(transcript(("yes", 0.98))))
    assert r.forward.text == "yes" and r.forward.confidence == 0.98 and r.say is None and gate.expects is None


def test_listen_gate_asks_then_yes_forwards():
    gate = ConfirmGate()
    doubtful = Heard(transcript(("move", 0.9), ("the", 0.9), ("red", 0.3), ("block", 0.9)))
    r = gate.hear(doubtful)
    assert r.forward is None and r.say == "Did you say: move the red block?" and r.expects == "yes_no"
    assert gate.expects == "yes_no"
    r = gate.hear(Heard(transcript(("yes", 1.0))))
    assert r.forward.text == "move the red block" and r.forward.confidence == 1.0 and gate.expects is None


def test_listen_gate_asks_then_no_asks_again():
    gate = ConfirmGate()
    gate.hear(Heard(transcript(("yeah", 0.4))))
    r = gate.hear(Heard(transcript(("no", 1.0))))
    assert r.forward is None and r.say == SAY_AGAIN and gate.expects is None


def test_listen_gate_something_else_is_a_new_utterance():
    gate = ConfirmGate()
    gate.hear(Heard(transcript(("around", 0.2))))
    r = gate.hear(Heard(transcript(("move", 0.9), ("the", 0.9), ("blue", 0.95), ("block", 0.9))))
    assert r.forward.text == "move the blue block"


def test_listen_gate_does_not_ask_the_same_confirmation_again():
    """ "no" heard as "you know" twice: the second time the agent asks for other words instead of
    asking "Did you say: you know?" again (a loop a person cannot get out of)."""
    from nlu.listen import say_otherwise

    gate = ConfirmGate()
    misheard = Heard(transcript(("you", 0.3), ("know", 0.3)))
    assert gate.hear(misheard).say == "Did you say: you know?"
    r = gate.hear(misheard)  # the "no" to it, heard as the same words: a new doubtful utterance
    assert r.say == say_otherwise("you know") == 'Sorry, I keep hearing "you know". Please say it again in other words.'
    assert r.forward is None and gate.expects is None
    r = gate.hear(Heard(transcript(("no", 0.95))))  # in other words, heard: it goes through
    assert r.forward.text == "no"
    assert gate.hear(misheard).say == "Did you say: you know?"  # settled: a later doubt is asked about again


def test_listen_gate_nothing_heard():
    assert ConfirmGate().hear(Heard(Transcript(text=""))).say == NOT_CAUGHT


@pytest.mark.parametrize("text, noise, expects", [
    ("yes", 0.6, "yes_no"),
    ("no", 0.8, "yes_no"),
    ("move the red block around the green block", 0.8, "utterance"),
    ("move the red block around the green block", 1.2, "utterance"),
])
def test_listen_heavy_noise_asks_instead_of_acting_wrongly(meaning_listener, parser, utterance_wav, text, noise,
                                                            expects):
    """In loud pink noise an utterance is either understood (its meaning, not only its words) or
    confirmed first; a wrong meaning never reaches the dialogue unasked."""
    from nlu.meaning import meaning

    meaning_listener.expect(expects)
    heard = heard_of(stream(meaning_listener, load_pcm16k(utterance_wav(text, noise=noise))))
    gate = ConfirmGate()
    for h in heard:
        r = gate.hear(h)
        if r.forward is None:
            assert r.say in (f"Did you say: {h.text}?", NOT_CAUGHT) and r.expects in ("yes_no", None)
            break
        assert meaning(parser.parse(r.forward.text, expects)) == meaning(parser.parse(text, expects)), r.forward


# --- decoding for meaning ---------------------------------------------------------------------


@pytest.fixture
def meaning_listener(vosk_recognizer, parser):
    from agent.voice import scene_context
    from nlu.meaning import MeaningChooser

    return Listener(vosk_recognizer, Grammars(vosk_recognizer.missing_words), chooser=MeaningChooser(parser.parse),
                    context=scene_context)


@pytest.mark.parametrize("text, expects, voice", [
    ("make a stack of four blocks", "utterance", "piper"),
    ("move the red block around the green block", "utterance", "espeak:en-gb"),
    ("no it goes the other way", "yes_no", "piper"),
    ("yes it does", "yes_no", "espeak:en-us+f3"),
    ("now two blocks up", "demonstration", "piper"),
])
def test_listen_decodes_for_meaning(meaning_listener, parser, utterance_wav, text, expects, voice):
    from nlu.meaning import meaning

    meaning_listener.expect(expects)
    (h,) = heard_of(stream(meaning_listener, load_pcm16k(utterance_wav(text, voice=voice))))
    assert h.choice is not None and h.choice.best.text == h.text
    assert meaning(parser.parse(h.text, expects)) == meaning(parser.parse(text, expects)), h.text
    assert len(h.transcript.alternatives) >= 1 and 0 < h.confidence <= 1
    assert h.to_input().confidence == round(h.choice.p_correct, 4)


def test_listen_new_word_is_decoded_again_only_where_it_was_said(meaning_listener, utterance_wav):
    # "[unk]" for "wiggle": the open model hears that stretch only, not the whole utterance again
    pcm = load_pcm16k(utterance_wav("wiggle the red block next to the green block"))
    meaning_listener.expect("utterance")
    (h,) = heard_of(stream(meaning_listener, pcm))
    # the open model hears the stretch without the sentence around it: "wiggle" in a whole decode,
    # "we will" in one run here; the rest stays the grammar's
    tail = " the red block next to the green block"
    assert h.fell_back and h.text.endswith(tail), h.text
    head = h.text[: -len(tail)]
    assert head and head not in VERB_FORMS  # not a lexicon verb: what the open model heard there
    decoder = meaning_listener.decoder
    assert decoder.n_fallbacks >= 1 and decoder.fallback_s < 0.5 * len(pcm) / 32000


def _choice_heard(parser, *hyps, expects="utterance"):
    from nlu.asr import with_nbest
    from nlu.meaning import Context, MeaningChooser

    made = [(score, [Word(w, 1.0, 0.3 * i, 0.3 * i + 0.25) for i, w in enumerate(t.split())]) for t, score in hyps]
    alts = with_nbest(made)
    t = Transcript(text=alts[0].text, words=alts[0].words, alternatives=alts)
    return Heard(t, choice=MeaningChooser(parser.parse).choose(t, Context(expects)))


def test_listen_gate_on_meaning_confidence(parser):
    gate = ConfirmGate()
    clear = _choice_heard(parser, ("move the red block around the green block", 300.0),
                          ("move the red block around the green one", 299.0))
    r = gate.hear(clear)
    assert r.forward is not None and r.assessment.reason == "ok"
    doubtful = _choice_heard(parser, ("move the red block around the green block", 300.0),
                             ("move the red block past the green block", 299.9))
    r = gate.hear(doubtful)
    assert r.forward is None and r.assessment.reason == "low_meaning"
    assert r.say == "Did you say: move the red block around the green block?"
    # no: the other meaning is offered once, then a yes forwards it
    r = gate.hear(Heard(transcript(("no", 1.0))))
    assert r.say == "Did you say: move the red block past the green block?" and r.expects == "yes_no"
    r = gate.hear(Heard(transcript(("yes", 1.0))))
    assert r.forward.text == "move the red block past the green block" and r.forward.confidence == 1.0


def test_listen_gate_cancel_turns_the_last_meaning_down_and_it_is_read_again_without_it(parser):
    """ "around" heard as "along", the agent asks to be shown "along", the person says "cancel" and the
    request again, heard "along" again: that meaning is turned down, so the decoder prefers the next
    likely reading of the new utterance, and the turned-down meaning itself is never acted on unasked."""
    from nlu.asr import with_nbest
    from nlu.meaning import Context, MeaningChooser, meaning

    gate = ConfirmGate()
    along = ("move the red block along the green block", 300.0)
    around = ("move the red block around the green block", 299.0)
    first = _choice_heard(parser, along, around)
    assert gate.hear(first).forward.text == along[0] and gate.rejected == ()
    cancel = _choice_heard(parser, ("cancel", 100.0))
    assert gate.hear(cancel).forward.text == "cancel"
    assert gate.rejected == (first.choice.best.meaning,)
    turned_down = gate.rejected
    made = [(s, [Word(w, 1.0, 0.3 * i, 0.3 * i + 0.25) for i, w in enumerate(t.split())]) for t, s in (along, around)]
    alts = with_nbest(made)
    t = Transcript(text=alts[0].text, words=alts[0].words, alternatives=alts)
    chooser = MeaningChooser(parser.parse)
    again = chooser.choose(t, Context("utterance", rejected=turned_down))
    assert again.text == around[0]  # the other reading now
    assert chooser.choose(t, Context("utterance")).text == along[0]  # without the rejection: as before
    r = gate.hear(Heard(t, choice=again))
    assert r.forward is not None or r.say == f"Did you say: {around[0]}?"
    only_along = Transcript(text=along[0], alternatives=with_nbest(made[:1]))
    r = ConfirmGate(rejected=turned_down).hear(Heard(only_along, choice=chooser.choose(
        only_along, Context("utterance", rejected=turned_down))))
    assert r.forward is None and r.say == f"Did you say: {along[0]}?"  # turned down: asked, not acted on
    # a request that goes through ends the rejection; "no" to "Did you say ...?" turns its meaning down too
    gate.hear(_choice_heard(parser, ("move the blue block past the green block", 300.0)))
    assert gate.rejected == ()
    asked = gate.hear(_choice_heard(parser, (around[0], 300.0), ("move the red block past the green block", 299.9)))
    assert asked.say == f"Did you say: {around[0]}?", asked
    gate.hear(Heard(transcript(("no", 1.0))))
    assert gate.rejected == (meaning(parser.parse(around[0], "utterance")),)


def test_listen_gate_a_reply_that_is_no_answer_is_asked_again_as_a_plain_yes_or_no(parser):
    """After "Did you say: X?" a reply that is neither yes nor no nor anything the dialogue can act on (a
    "no" in babble noise heard as "you know", nothing heard at all) is never asked about itself ("Did you
    say: you know?", a loop a person cannot get out of): X is asked once more, to be answered yes or no,
    and after a second such reply the person is asked to say it again."""
    from nlu.listen import yes_or_no_please

    doubtful = _choice_heard(parser, ("move the red block around the green block", 300.0),
                             ("move the red block past the green block", 299.9))
    for unreadable in (_choice_heard(parser, ("you know", 100.0), expects="yes_no"), Heard(Transcript(text=""))):
        gate = ConfirmGate()
        assert gate.hear(doubtful).say == "Did you say: move the red block around the green block?"
        r = gate.hear(unreadable)
        assert r.forward is None and r.expects == "yes_no" and gate.expects == "yes_no"
        assert r.say == yes_or_no_please("move the red block around the green block") == \
            "Did you say: move the red block around the green block? Please just say yes or no."
        r = gate.hear(_choice_heard(parser, ("yes", 100.0), expects="yes_no"))  # heard now: it goes through
        assert r.forward.text == "move the red block around the green block" and r.forward.confidence == 1.0
        gate.hear(doubtful)
        gate.hear(unreadable)
        r = gate.hear(unreadable)  # twice: say it again (nothing heard: "did not catch that")
        assert r.forward is None and gate.expects is None
        assert r.say == (NOT_CAUGHT if not unreadable.text else SAY_AGAIN)
        r = gate.hear(doubtful)  # a new confirmation starts afresh
        assert r.say == "Did you say: move the red block around the green block?" or r.say.startswith("Sorry")


def test_listen_gate_a_request_said_again_after_did_you_say_is_a_new_utterance(parser):
    gate = ConfirmGate()
    gate.hear(_choice_heard(parser, ("move the red block along the green block", 300.0),
                            ("move the red block past the green block", 299.9)))
    again = _choice_heard(parser, ("move the red block around the green block", 300.0))
    r = gate.hear(again)
    assert r.forward is not None and r.forward.text == "move the red block around the green block"


def test_listen_gate_never_offers_a_meaning_already_turned_down(parser):
    """ "no" to "Did you say: X?" offers the next likely other meaning, but never one the person has just
    turned down (heard "along", no; "below", no; said again, heard "along"... "below" is not offered again)."""
    from nlu.meaning import meaning

    below = "move the red block below the green block"
    gate = ConfirmGate(rejected=(meaning(parser.parse(below, "utterance")),))
    doubtful = _choice_heard(parser, ("move the red block along the green block", 300.0), (below, 299.9))
    assert gate.hear(doubtful).say == "Did you say: move the red block along the green block?"
    r = gate.hear(Heard(transcript(("no", 1.0))))
    assert r.say == SAY_AGAIN and gate.expects is None


def test_listen_homophones_are_resolved_in_every_yes_no_hypothesis():
    """In noise a "no" is heard as "know" (the word of "i don't know"): every hypothesis of the yes/no plan
    reads it as "no", not only the best string; "i don't know" and "you know" stay."""
    from nlu.asr import with_nbest
    from nlu.grammar import Plan, repair_alternatives

    made = [(s, [Word(w, 1.0, 0.3 * i, 0.3 * i + 0.25) for i, w in enumerate(t.split())])
            for t, s in (("you know", 10.0), ("know", 9.0), ("i don't know", 8.0))]
    alts = with_nbest(made)
    fixed = repair_alternatives(alts, Plan(grammar=("no",), fallback_open=True, name="yes_no"))
    assert [a.text for a in fixed] == ["you know", "no", "i don't know"]  # "you know": as often a "yes it does"
    assert [a.score for a in fixed] == [a.score for a in alts] and [w.word for w in fixed[1].words] == ["no"]
    # the request grammar holds the plain answers (a yes or no said when nothing was asked): read the same way
    domain = repair_alternatives(alts, Plan(grammar=("no",), fallback_open=True, name="domain"))
    assert [a.text for a in domain] == ["you know", "no", "i don't know"]
    assert repair_alternatives(alts, Plan(grammar=("no",), fallback_open=True, name="demonstration")) == alts


def test_listen_homophones_leave_a_phrase_of_the_grammar_alone():
    """A hypothesis that is one of the yes/no grammar's phrases as it stands was said as such: "what do
    you know" is the command, not "what do you no"; a "know" outside any phrase is still the no it is."""
    from nlu.asr import Transcript, with_nbest
    from nlu.grammar import Plan, repair, repair_alternatives

    plan = Plan(grammar=("no", "what do you know", "show me what you know", "i don't know"), fallback_open=True,
                name="yes_no")
    made = [(s, [Word(w, 1.0, 0.3 * i, 0.3 * i + 0.25) for i, w in enumerate(t.split())])
            for t, s in (("what do you know", 10.0), ("show me what you know", 9.5), ("you know", 9.0), ("know", 8.0))]
    fixed = repair_alternatives(with_nbest(made), plan)
    assert [a.text for a in fixed] == ["what do you know", "show me what you know", "you know", "no"]
    words = tuple(Word(w, 0.9, 0.3 * i, 0.3 * i + 0.25) for i, w in enumerate("what do you know".split()))
    assert repair(Transcript(text="what do you know", words=words), plan).text == "what do you know"


def test_listen_reads_a_reply_to_did_you_say_again_as_the_dialogue_expects(vosk_recognizer, utterance_wav, parser):
    """While the adapter waits for the yes or no to its own "Did you say ...?", a request said again is read
    as a request (with the domain grammar), not as a garbled answer; a "no" stays the answer it is."""
    from nlu.meaning import MeaningChooser

    grammars = Grammars(vosk_recognizer.missing_words)
    request = load_pcm16k(utterance_wav("move the red block around the green block"))
    no = load_pcm16k(utterance_wav("no"))
    # without `also` the answer grammar hears it (its "[unk]" by the open model: "moves the right block ...")
    for pcm, also, plan, kind in ((request, "utterance", "domain", "request"), (no, "utterance", "yes_no", "answer"),
                                  (request, None, "yes_no", None)):
        listener = Listener(vosk_recognizer, grammars, chooser=MeaningChooser(parser.parse))
        listener.expect("yes_no", also=also)
        [heard] = heard_of(stream(listener, silence(0.3) + pcm + silence(1.0)))
        assert heard.plan == plan, heard
        if kind is not None:
            assert heard.choice.best.meaning[0] == kind, heard.text
        if plan == "domain":
            assert heard.text == "move the red block around the green block"


@pytest.mark.parametrize("text, expects, voice", [
    ("push the green block toward the orange block", "utterance", "espeak:en-gb-x-rp+whisper"),
    ("yes it is", "yes_no", "espeak:en-us+whisperf"),
])
def test_listen_a_whisper_is_answered_never_met_with_silence(meaning_listener, utterance_wav, text, expects, voice):
    """Whispered speech (espeak-ng's whisper variants: no voicing at all) is mostly nothing to Vosk's
    acoustic model, at any level or filtering and with the open model too (docs/speech.md); the voice
    activity detector still hears it, so the person is told "did not catch that" (or asked "Did you
    say ...?"), never left in silence."""
    meaning_listener.expect(expects)
    heard = heard_of(stream(meaning_listener, load_pcm16k(utterance_wav(text, voice=voice))))
    assert len(heard) == 1
    said = ConfirmGate().hear(heard[0])
    assert said.say == NOT_CAUGHT or (said.say or "").startswith("Did you say") or said.forward is not None, said
