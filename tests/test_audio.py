"""nlu.audio: decoding every common format to 16 kHz mono s16le, and clear errors."""

from __future__ import annotations

import struct

import numpy as np
import pytest
import soundfile as sf

from nlu.audio import TARGET_RATE, AudioError, decode, from_s16le, load_pcm16k, resample, to_s16le

VARIANTS = ["8k", "44k_stereo", "48k_24bit", "float32", "22k_8bit", "flac", "ogg"]


@pytest.mark.parametrize("variant", VARIANTS)
def test_audio_every_format_decodes_and_resamples_to_16k(speech_wavs, variant):
    src = speech_wavs[f"request@{variant}"]
    ref = np.frombuffer(load_pcm16k(speech_wavs["request"]), dtype="<i2")
    pcm = load_pcm16k(src)
    x = np.frombuffer(pcm, dtype="<i2")
    # Same duration within 10 ms, and not silence.
    assert abs(x.shape[0] - ref.shape[0]) <= TARGET_RATE // 100
    assert np.sqrt(np.mean((x / 32768.0) ** 2)) > 0.02
    info = sf.info(str(src))
    assert decode(src).source_rate == info.samplerate
    assert decode(src).source_channels == info.channels


@pytest.mark.parametrize("rate", [8000, 22050, 44100, 48000])
def test_audio_resample_keeps_a_tone_frequency(rate):
    t = np.arange(rate) / rate
    tone = (0.5 * np.sin(2 * np.pi * 440.0 * t)).astype(np.float32)
    out = resample(tone, rate, TARGET_RATE)
    assert abs(out.shape[0] - TARGET_RATE) <= 1
    spectrum = np.abs(np.fft.rfft(out))
    peak_hz = np.argmax(spectrum) * TARGET_RATE / out.shape[0]
    assert abs(peak_hz - 440.0) < 2.0


def test_audio_stereo_is_mixed_to_mono(tmp_path):
    rate = 16000
    left = np.full(rate, 0.5, dtype=np.float32)
    right = np.full(rate, -0.25, dtype=np.float32)
    path = tmp_path / "st.wav"
    sf.write(str(path), np.stack([left, right], axis=1), rate, subtype="FLOAT")
    a = decode(path)
    assert a.source_channels == 2
    assert np.allclose(a.samples, 0.125)


def test_audio_bytes_input_decodes(speech_wavs):
    data = speech_wavs["yes"].read_bytes()
    assert load_pcm16k(data, name="yes.wav") == load_pcm16k(speech_wavs["yes"])


def test_audio_s16le_round_trip():
    x = np.array([-1.0, -0.5, 0.0, 0.5, 0.99], dtype=np.float32)
    assert np.allclose(from_s16le(to_s16le(x)), x, atol=1e-4)


def _bad_files(tmp_path, speech_wavs):
    text = tmp_path / "notes.wav"
    text.write_text("this is a text file, not audio\n" * 20)
    truncated = tmp_path / "truncated.wav"
    truncated.write_bytes(speech_wavs["yes"].read_bytes()[:30])
    empty = tmp_path / "empty.wav"
    empty.write_bytes(b"")
    no_samples = tmp_path / "nosamples.wav"
    sf.write(str(no_samples), np.zeros(0, dtype=np.int16), 16000, subtype="PCM_16")
    absurd = tmp_path / "absurd.wav"
    header = bytearray(speech_wavs["yes"].read_bytes()[:44])
    struct.pack_into("<I", header, 24, 1)  # sample rate 1 Hz
    absurd.write_bytes(bytes(header) + b"\x00\x01" * 100)
    cut = tmp_path / "cut.wav"
    whole = speech_wavs["request"].read_bytes()
    cut.write_bytes(whole[: len(whole) * 2 // 3])  # a copy that stopped early: the header declares every sample
    return {
        "data_cut_short": (cut, "WAV data chunk is cut short"),
        "text": (text, "not a readable audio file"),
        "truncated": (truncated, "not a readable audio file"),
        "empty": (empty, "empty (0 bytes)"),
        "no_samples": (no_samples, "0 samples"),
        "absurd_rate": (absurd, "sample rate 1 Hz"),
        "missing": (tmp_path / "nope.wav", "no such file"),
    }


@pytest.mark.parametrize("kind", ["text", "truncated", "empty", "no_samples", "absurd_rate", "missing",
                                  "data_cut_short"])
def test_audio_bad_file_raises_audio_error_naming_file(tmp_path, speech_wavs, kind):
    path, expected = _bad_files(tmp_path, speech_wavs)[kind]
    with pytest.raises(AudioError) as info:
        load_pcm16k(path)
    assert str(path) in str(info.value)
    assert expected in str(info.value)


def test_audio_streamed_wav_with_unknown_length_is_read(tmp_path, speech_wavs):
    """A WAV written to a pipe leaves its sizes at 0xFFFFFFFF ('to the end'): that is not truncation."""
    data = bytearray(speech_wavs["yes"].read_bytes())
    pos = data.index(b"data")
    struct.pack_into("<I", data, pos + 4, 0xFFFFFFFF)
    struct.pack_into("<I", data, 4, 0xFFFFFFFF)
    path = tmp_path / "streamed.wav"
    path.write_bytes(bytes(data))
    assert load_pcm16k(path) == load_pcm16k(speech_wavs["yes"])
    with pytest.raises(AudioError, match="cut short"):
        load_pcm16k(bytes(speech_wavs["yes"].read_bytes()[:-100]), name="the query's audio")


def test_audio_too_long_is_rejected(tmp_path):
    path = tmp_path / "long.wav"
    sf.write(str(path), np.zeros(16000 * 3, dtype=np.int16), 16000, subtype="PCM_16")
    with pytest.raises(AudioError, match="more than the 2 s accepted"):
        decode(path, max_duration_s=2)


def test_audio_odd_pcm_bytes_rejected():
    with pytest.raises(AudioError, match="even number of bytes"):
        from_s16le(b"\x00\x01\x02")
