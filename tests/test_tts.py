"""nlg.tts: piper with the joe voice, espeak-ng fallback, resampling for the bus."""

from __future__ import annotations

import numpy as np
import pytest
import soundfile as sf

from nlg.tts import Engine, Speaker, TtsError, duration_s, rms
from nlu.audio import load_pcm16k


@pytest.fixture(scope="module")
def speakers():
    with Speaker(Engine.PIPER) as piper, Speaker(Engine.ESPEAK) as espeak:
        yield {"piper": piper, "espeak": espeak}


@pytest.mark.parametrize("engine", ["piper", "espeak"])
def test_tts_synthesize_gives_speech(speakers, engine):
    pcm, rate = speakers[engine].synthesize("Is the green block always static?")
    assert rate == 22050
    assert 1.0 < duration_s(pcm, rate) < 5.0
    assert rms(pcm) > 0.02


# piper samples its durations (noise_w) unless both noises are 0: the same text then gives the same
# audio, so the resampled duration can be compared exactly (to a sample of the resampler); espeak-ng is exact.
@pytest.mark.parametrize("engine", ["piper", "espeak"])
def test_tts_resamples_to_16k_for_the_bus(engine):
    opts = {"noise_scale": 0.0, "noise_w_scale": 0.0} if engine == "piper" else {}
    with Speaker(Engine(engine), **opts) as speaker:
        native, native_rate = speaker.synthesize("Okay.")
        pcm, rate = speaker.synthesize("Okay.", rate=16000)
    assert rate == 16000
    assert abs(duration_s(pcm, rate) - duration_s(native, native_rate)) < 0.002


def test_tts_to_wav_is_understood_by_asr(speakers, vosk_recognizer, tmp_path):
    path = speakers["piper"].to_wav("move the red block around the green block", tmp_path / "say.wav")
    assert sf.info(str(path)).samplerate == 22050
    t = vosk_recognizer.transcribe(load_pcm16k(path))
    assert {"red", "green", "block"} <= set(t.text.split())


@pytest.mark.parametrize("text", ["", "   ", 42])
def test_tts_empty_or_bad_text_rejected(speakers, text):
    with pytest.raises(TtsError):
        speakers["piper"].synthesize(text)


def test_tts_auto_prefers_piper():
    with Speaker() as s:
        assert s.engine is Engine.PIPER


def test_tts_outside_with_block_rejected():
    with pytest.raises(TtsError, match="outside its `with` block"):
        Speaker().synthesize("hello")


def test_tts_text_starting_with_dash_is_spoken_by_espeak(speakers):
    pcm, rate = speakers["espeak"].synthesize("-v is not an option")
    assert duration_s(pcm, rate) > 0.5 and np.frombuffer(pcm, dtype="<i2").any()
