"""Spoken replies to the speakers (nlg/playback.py): `showme chat --voice` and the Player, through a real
PortAudio output device, an ALSA `file` PCM that writes what is played to a file (tests/alsamic.py), and
what the commands say when there is no output device (this machine has no sound card)."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import alsamic
from nlu.audio import decode

SHOWME = str(Path(sys.executable).with_name("showme"))
REQUEST = "move the red block around the green block"


@pytest.fixture
def speaker_env(tmp_path):
    """(env, played): a child's environment with the ALSA speaker device; what it plays lands in `played`."""
    infile = tmp_path / "mic.raw"  # a regular file: PortAudio's probing of the microphone device never blocks
    infile.write_bytes(b"")
    played = tmp_path / "played.raw"
    return alsamic.alsa_env(tmp_path, infile, tmp_path / "captured.raw", played=played), played


def _chat(tmp_path, env, *args, lines=(REQUEST,)):
    script = tmp_path / "chat.txt"
    script.write_text("\n".join(lines) + "\n")
    return subprocess.run([SHOWME, "chat", "--script", str(script), "--store", str(tmp_path / "c.db"), *args],
                          capture_output=True, text=True, env=env, timeout=180)


def test_playback_chat_voice_speaks_the_replies_on_the_output_device(speaker_env, tmp_path, vosk_recognizer):
    from nlg.playback import resample

    env, played = speaker_env
    done = _chat(tmp_path, env, "--voice", "--output-device", alsamic.SPEAKER, "--wav-dir", str(tmp_path / "wavs"))
    assert done.returncode == 0, done.stderr
    assert "agent: Can you show me what around means?" in done.stdout.splitlines()
    pcm = played.read_bytes()  # 44.1 kHz (the device's default rate) mono s16, as played
    assert len(pcm) > 44100 * 2, done.stderr
    heard = vosk_recognizer.transcribe(resample(pcm, 44100, 16000).tobytes()).text
    assert {"show", "around", "means"} <= set(heard.split()), heard
    (wav,) = sorted((tmp_path / "wavs").glob("reply-*.wav"))
    audio = decode(wav)
    assert audio.sample_rate == 16000 and audio.duration_s > 1.0


def test_playback_chat_voice_without_an_output_device(tmp_path):
    env = {**os.environ, "XDG_CONFIG_HOME": str(tmp_path / "empty")}  # no sound card, no file device
    done = _chat(tmp_path, env, "--voice")
    assert done.returncode == 2
    assert "no audio output device" in done.stderr and "--wav-dir" in done.stderr, done.stderr
    done = _chat(tmp_path, env, "--voice", "--wav-dir", str(tmp_path / "wavs"))
    assert done.returncode == 0, done.stderr
    assert f"the replies go to {tmp_path / 'wavs'} only" in done.stderr
    assert len(list((tmp_path / "wavs").glob("reply-*.wav"))) == 1


def test_playback_chat_voice_refuses_a_wrong_device(speaker_env, tmp_path):
    env, _ = speaker_env
    done = _chat(tmp_path, env, "--voice", "--output-device", "nosuchspeaker")
    assert done.returncode == 2 and "no output device named 'nosuchspeaker'" in done.stderr, done.stderr
    assert alsamic.SPEAKER in done.stderr  # says which ones there are
    done = _chat(tmp_path, env, "--wav-dir", str(tmp_path / "w"))
    assert done.returncode == 2 and "go with --voice" in done.stderr


def test_playback_resample_keeps_the_signal():
    from nlg.playback import resample

    t = np.arange(22050) / 22050
    tone = (8000 * np.sin(2 * np.pi * 440 * t)).astype(np.int16)
    out = resample(tone.tobytes(), 22050, 44100)
    assert out.dtype == np.int16 and abs(out.size - 44100) <= 2
    spectrum = np.abs(np.fft.rfft(out.astype(float)))
    assert abs(np.argmax(spectrum) * 44100 / out.size - 440) < 2  # still a 440 Hz tone
    assert np.array_equal(resample(tone.tobytes(), 22050, 22050), tone)
