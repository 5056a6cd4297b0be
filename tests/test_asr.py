"""nlu.asr: Vosk in a supervised child process, grammars, streaming, crashes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from nlu.asr import (
    YES_NO_GRAMMAR, AsrCrashed, AsrError, GrammarError, Recognizer, Transcript, normalize_grammar,
)
from nlu.audio import load_pcm16k
from nlu.models import ModelError


def _wait_until(cond, timeout_s=10.0, what="condition"):
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.01)


@pytest.mark.parametrize("key", ["request", "request@noisy", "request@8k", "request@44k_stereo"])
def test_asr_request_key_words_recognized(vosk_recognizer, speech_wavs, key):
    t = vosk_recognizer.transcribe(load_pcm16k(speech_wavs[key]))
    words = t.text.split()
    for w in ("move", "red", "block", "green"):
        assert w in words, t.text
    assert len(t.words) == len(words)
    assert all(0.0 <= w.conf <= 1.0 and w.start <= w.end for w in t.words)
    assert 0.0 < t.confidence <= 1.0


@pytest.mark.parametrize("key, expected", [("yes", "yes"), ("no", "no"), ("yes@espeak", "yes")])
@pytest.mark.parametrize("grammar", [None, YES_NO_GRAMMAR], ids=["open", "yes_no"])
def test_asr_yes_no_recognized(vosk_recognizer, speech_wavs, key, expected, grammar):
    t = vosk_recognizer.transcribe(load_pcm16k(speech_wavs[key]), grammar=grammar)
    assert t.text == expected


def test_asr_grammar_restricts_output(vosk_recognizer, speech_wavs):
    t = vosk_recognizer.transcribe(load_pcm16k(speech_wavs["request"]), grammar=["yes", "no", "[unk]"])
    assert set(t.text.split()) <= {"yes", "no", "[unk]"}


@pytest.mark.parametrize("grammar", [["yes", "no", "blorptastic"], ["move the zzqx block"]])
def test_asr_out_of_vocabulary_grammar_rejected_before_recognition(vosk_recognizer, grammar):
    pid = vosk_recognizer.child_pid
    with pytest.raises(GrammarError) as info:
        vosk_recognizer.start(grammar)
    bad = [w for p in grammar for w in p.split() if w in ("blorptastic", "zzqx")]
    assert info.value.missing == tuple(bad)
    assert "not in the Vosk model's vocabulary" in str(info.value) and repr(bad[0]) in str(info.value)
    # No utterance was opened, and the child is untouched.
    with pytest.raises(AsrError, match="without start"):
        vosk_recognizer.finish()
    assert vosk_recognizer.child_pid == pid


@pytest.mark.parametrize("grammar, message", [
    ([], "grammar is empty"), ("yes,no", "single string"), (["yes", "  "], "empty phrase"),
    (["yes!"], "characters outside"),
])
def test_asr_malformed_grammar_rejected(grammar, message):
    with pytest.raises(GrammarError, match=message):
        normalize_grammar(grammar)


def test_asr_grammar_normalised_once_each_phrase_in_first_seen_order(vosk_recognizer):
    assert normalize_grammar(["Yes  please", "no", "yes please", "NO", "maybe"]) == ("yes please", "no", "maybe")
    big = tuple(f"move the red block {n} times" for n in ("one", "two", "three")) * 2000
    assert vosk_recognizer.check_grammar(big) == big[:3]
    assert vosk_recognizer.check_grammar(big) is vosk_recognizer.check_grammar(big)  # checked once
    with pytest.raises(GrammarError):  # a bad grammar is refused every time, never remembered
        vosk_recognizer.check_grammar(("yes", "blorptastic"))
    with pytest.raises(GrammarError):
        vosk_recognizer.check_grammar(("yes", "blorptastic"))


def test_asr_streaming_gives_partials_and_final(vosk_recognizer, speech_wavs):
    pcm = load_pcm16k(speech_wavs["request"])
    vosk_recognizer.start(None)
    partials = [vosk_recognizer.feed(pcm[i:i + 3200]) for i in range(0, len(pcm), 3200)]
    t = vosk_recognizer.finish()
    assert any(p and "red" in p for p in partials)
    assert isinstance(t, Transcript) and "green" in t.text.split()


def test_asr_same_audio_same_transcript_whatever_was_decoded_before(vosk_recognizer, speech_wavs, utterance_wav):
    """Kaldi's dither drew from one generator for the whole child, so a short, unclear word
    decoded differently depending on the utterances before it (espeak en-gb "none" came out
    "one", "the none" or "none" on five decodes in a row; a test that passed alone failed in
    the whole suite). The child dithers each utterance from a fresh seed."""
    pcm = load_pcm16k(utterance_wav("none", "espeak:en-gb", 1.0))
    grammar = ["none", "one", "the one", "the none", "the last", "last", "all of them", "[unk]"]

    def words(t):
        return [(w.word, round(w.conf, 6), w.start, w.end) for w in t.words]

    first = vosk_recognizer.transcribe(pcm, grammar, alternatives=5)
    runs = [first]
    for other in ("request", "yes", "request@noisy"):
        vosk_recognizer.transcribe(load_pcm16k(speech_wavs[other]))  # anything decoded between
        runs.append(vosk_recognizer.transcribe(pcm, grammar, alternatives=5))
    vosk_recognizer.start(grammar, alternatives=5)  # streamed in chunks: the same as at once
    for i in range(0, len(pcm), 3200):
        vosk_recognizer.feed(pcm[i:i + 3200])
    runs.append(vosk_recognizer.finish())
    assert all(t.text == first.text and words(t) == words(first) for t in runs), [(t.text, words(t)) for t in runs]
    assert [a.text for a in runs[-1].alternatives] == [a.text for a in first.alternatives]


def test_asr_grammar_fixed_during_utterance(vosk_recognizer, speech_wavs):
    vosk_recognizer.start(YES_NO_GRAMMAR)
    with pytest.raises(AsrError, match="already open"):
        vosk_recognizer.start(None)
    with pytest.raises(AsrError, match="finish"):
        vosk_recognizer.transcribe(b"\x00\x00" * 160)
    vosk_recognizer.feed(load_pcm16k(speech_wavs["yes"]))
    assert vosk_recognizer.finish().text == "yes"


def test_asr_odd_pcm_rejected(vosk_recognizer):
    with pytest.raises(AsrError, match="even number of bytes"):
        vosk_recognizer.transcribe(b"\x00\x00\x00")


def test_asr_killed_child_idle_is_restarted_on_next_call(vosk_recognizer, speech_wavs):
    pid = vosk_recognizer.child_pid
    starts = vosk_recognizer.n_starts
    os.kill(pid, signal.SIGKILL)
    _wait_until(lambda: not vosk_recognizer.is_alive(), what="the child to die")
    t = vosk_recognizer.transcribe(load_pcm16k(speech_wavs["yes"]), grammar=YES_NO_GRAMMAR)
    assert t.text == "yes"
    assert vosk_recognizer.child_pid != pid and vosk_recognizer.n_starts == starts + 1


def test_asr_killed_child_mid_utterance_raises_crashed_then_recovers(vosk_recognizer, speech_wavs):
    pcm = load_pcm16k(speech_wavs["request"])
    vosk_recognizer.start(None)
    vosk_recognizer.feed(pcm[:16000])
    pid = vosk_recognizer.child_pid
    os.kill(pid, signal.SIGKILL)
    with pytest.raises(AsrCrashed, match="signal 9"):
        vosk_recognizer.feed(pcm[16000:32000])
    t = vosk_recognizer.transcribe(pcm)
    assert "green" in t.text.split()
    assert vosk_recognizer.child_pid != pid


def test_asr_missing_model_dir_raises_model_error_with_instructions(tmp_path):
    with pytest.raises(ModelError) as info:
        Recognizer(tmp_path / "no-such-model")
    assert "showme models fetch" in str(info.value) and "setup.sh" in str(info.value)


def test_asr_broken_model_dir_raises_model_error(tmp_path):
    (tmp_path / "am").mkdir()
    (tmp_path / "am" / "final.mdl").write_bytes(b"junk")
    (tmp_path / "conf").mkdir()
    (tmp_path / "conf" / "model.conf").write_text("")
    (tmp_path / "graph").mkdir()
    with pytest.raises(ModelError, match="cannot load Vosk model"):
        with Recognizer(tmp_path):
            pass


def test_asr_env_var_selects_model(monkeypatch, tmp_path, vosk_model_dir):
    from nlu.models import find_vosk_model

    monkeypatch.setenv("SHOWME_VOSK_MODEL", str(tmp_path / "missing"))
    with pytest.raises(ModelError, match="SHOWME_VOSK_MODEL"):
        find_vosk_model()
    monkeypatch.setenv("SHOWME_VOSK_MODEL", str(vosk_model_dir))
    assert find_vosk_model() == vosk_model_dir


def test_asr_fetch_returns_existing_model_dir(vosk_model_dir):
    from nlu.models import fetch_vosk_model

    assert fetch_vosk_model(vosk_model_dir) == vosk_model_dir


def test_asr_transcribe_command_prints_json(speech_wavs, vosk_model_dir, capsys):
    import io
    import json

    from agent.commands.transcribe import parse_grammar, transcribe

    out = io.StringIO()
    transcribe([str(speech_wavs["yes"]), str(speech_wavs["no"])], as_json=True,
               vosk_model=str(vosk_model_dir), grammar=parse_grammar("yes,no,[unk]"), out=out)
    rows = [json.loads(line) for line in out.getvalue().splitlines()]
    assert [r["text"] for r in rows] == ["yes", "no"]
    assert all(0 <= w["conf"] <= 1 for r in rows for w in r["words"])


@pytest.mark.parametrize("args, message", [
    (["--grammar", "yes,blorptastic"], "blorptastic"),
    (["--vosk-model", "/nonexistent/model"], "showme models fetch"),
])
def test_asr_transcribe_command_bad_input_is_usage_error(speech_wavs, args, message):
    from agent.cli import UsageError
    from agent.commands.transcribe import parse_grammar, transcribe

    opts = dict(zip(args[::2], args[1::2]))
    with pytest.raises(UsageError, match=message):
        transcribe([str(speech_wavs["yes"])], vosk_model=opts.get("--vosk-model"),
                   grammar=parse_grammar(opts.get("--grammar")))


def test_asr_transcribe_command_reports_a_bad_file_and_goes_on(tmp_path, speech_wavs):
    import io

    from agent.commands.transcribe import transcribe

    bad = tmp_path / "x.wav"
    bad.write_text("hello")
    cut = tmp_path / "cut.wav"
    whole = speech_wavs["no"].read_bytes()
    cut.write_bytes(whole[: len(whole) // 2])  # the header still declares every sample
    out, err = io.StringIO(), io.StringIO()
    rc = transcribe([str(bad), str(speech_wavs["yes"]), str(cut)], as_="answer", out=out, err=err)
    assert rc == 1
    assert out.getvalue() == f"{speech_wavs['yes']}: yes\n"
    errors = err.getvalue().splitlines()
    assert errors[0].startswith(f"showme transcribe: {bad}: not a readable audio file")
    assert errors[1].startswith(f"showme transcribe: {cut}: WAV data chunk is cut short")


@pytest.mark.parametrize("grammar", ["", " , ", ","])
def test_asr_transcribe_command_empty_grammar_is_a_usage_error(speech_wavs, grammar, capsys):
    from agent.cli import main

    assert main(["transcribe", str(speech_wavs["yes"]), "--grammar", grammar]) == 2
    assert "--grammar needs at least one phrase" in capsys.readouterr().err


def test_asr_transcribe_command_missing_files_fail_before_any_model_is_loaded(tmp_path):
    import io

    from agent.commands.transcribe import transcribe

    # A model directory that does not exist would be a usage error once the recognizer opens: the
    # missing files are reported (and the status is 1) before it is opened at all.
    out, err = io.StringIO(), io.StringIO()
    rc = transcribe([str(tmp_path / "gone.wav"), str(tmp_path / "also.wav")], vosk_model=str(tmp_path / "nomodel"),
                    out=out, err=err)
    assert rc == 1 and out.getvalue() == ""
    assert [line.split(": ")[-1] for line in err.getvalue().splitlines()] == ["no such file", "no such file"]


def test_asr_transcribe_command_decodes_as_the_agent(utterance_wav):
    import io
    import json

    from agent.commands.transcribe import transcribe

    out = io.StringIO()
    files = [str(utterance_wav("make a stack of four blocks")), str(utterance_wav("no it goes the other way")),
             str(utterance_wav("now to its east"))]
    for name, as_ in zip(files, ("auto", "answer", "move")):
        assert transcribe([name], as_=as_, as_json=True, out=out) == 0
    request, answer, move = (json.loads(line) for line in out.getvalue().splitlines())
    assert request["as"] == "auto" and request["text"] == "make a stack of four blocks"
    assert request["meaning"]["kind"] == "request" and request["meaning"]["goal"]["count"] == 4
    assert answer["meaning"] == {"kind": "answer", "answer": "no", "correction": "it goes the other way"}
    assert move["meaning"]["kind"] == "move" and move["meaning"]["relation"] == "east_of"
    for doc in (request, answer, move):
        assert 0 < doc["confidence"] <= 1 and isinstance(doc["confirm"], bool) and doc["alternatives"]
        assert doc["alternatives"][0]["text"] == doc["text"] and doc["words"]


def test_asr_alternatives_from_vosk(vosk_recognizer, speech_wavs):
    from nlu.grammar import Grammars

    plan = Grammars(vosk_recognizer.missing_words).domain()
    t = vosk_recognizer.transcribe(load_pcm16k(speech_wavs["request"]), plan.grammar, alternatives=5)
    assert 1 <= len(t.alternatives) <= 5 and t.text == t.alternatives[0].text
    assert abs(sum(a.posterior for a in t.alternatives) - 1) < 1e-6
    assert [a.score for a in t.alternatives] == sorted((a.score for a in t.alternatives), reverse=True)
    assert all(0 <= w.conf <= 1 for a in t.alternatives for w in a.words)
    assert t.to_json()["alternatives"][0]["text"] == t.text
    # streamed, the same
    pcm = load_pcm16k(speech_wavs["request"])
    vosk_recognizer.start(plan.grammar, alternatives=5)
    for i in range(0, len(pcm), 3200):
        vosk_recognizer.feed(pcm[i:i + 3200])
    streamed = vosk_recognizer.finish()
    assert streamed.alternatives and streamed.text.split()[-2:] == ["green", "block"]


def test_asr_models_module_path_subprocess(vosk_model_dir):
    done = subprocess.run([sys.executable, "-m", "nlu.models", "path"], capture_output=True, text=True,
                          env={**os.environ, "SHOWME_VOSK_MODEL": str(vosk_model_dir)})
    assert done.returncode == 0 and done.stdout.strip() == str(vosk_model_dir)
