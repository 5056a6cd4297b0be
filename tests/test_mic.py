"""`showme listen` through a real PortAudio capture device: an ALSA `file` PCM whose input is a FIFO.

There is no sound card here (no /proc/asound, no snd-aloop). alsa-lib's `file` plugin with
`infile` gives PortAudio a capture device whose samples are read from a file: the samples
come through alsa-lib -> PortAudio -> sounddevice -> `showme listen` exactly as a
microphone's would, but they are ours, not a physical microphone's. Its slave is the `null`
PCM, which has no clock: fed from a regular file it delivers the file at CPU speed, and after
the end keeps giving PortAudio's last buffer again (measured, docs/speech.md). So the test
feeds a FIFO at real time (100 ms every 100 ms): speech, then silence until listen exits, like
a microphone in a quiet room. The device is opened at the rate and channels PortAudio reports
for it (44.1 kHz, stereo), and listen resamples with soxr to the bus's 16 kHz mono.
"""

import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from alsamic import DEVICE, SPEAKER, device_pcm

SHOWME = str(Path(sys.executable).with_name("showme"))
REQUEST = "can you move the red block around the green block"
def test_mic_lists_the_file_device_and_refuses_a_wrong_one(alsa_mic):
    env, _, _ = alsa_mic
    done = subprocess.run([SHOWME, "listen", "--list-devices"], capture_output=True, text=True, env=env, timeout=60)
    assert done.returncode == 0, done.stderr
    found = [ln for ln in done.stdout.splitlines() if DEVICE in ln]
    assert len(found) == 1, (f"PortAudio does not list the ALSA file device {DEVICE} (is alsa-lib's alsa.conf "
                             f"loading $XDG_CONFIG_HOME/alsa/asoundrc?): {done.stdout}{done.stderr}")
    (line,) = found
    m = re.search(rf"^[ *]\s+(\d+)  {DEVICE}  \(\d+ in, 44100 Hz\)$", line)
    assert m, line
    index = m[1]
    done = subprocess.run([SHOWME, "listen", "--device", "nosuchmic", "--seconds", "1"], capture_output=True,
                          text=True, env=env, timeout=60)
    assert done.returncode == 2
    assert done.stderr.startswith("showme listen: no audio capture device 'nosuchmic'")
    assert f"input devices: {index} '{DEVICE}'" in done.stderr  # says which ones there are
    done = subprocess.run([SHOWME, "listen", "--device", "999", "--seconds", "1"], capture_output=True, text=True,
                          env=env, timeout=60)
    assert done.returncode == 2 and done.stderr.startswith("showme listen: no audio capture device 999")


def run_listen(feeder, wav, env, *args, timeout=120):
    """`showme listen --device showme_mic ARGS` fed `wav` once it has opened the device: (rc, stdout, stderr, s)."""
    proc = subprocess.Popen([SHOWME, "listen", "--device", DEVICE, *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    err_lines, t0 = [], time.monotonic()
    try:
        for line in proc.stderr:  # the device is open: feed it in the format listen opened it with
            err_lines.append(line)
            m = re.match(rf"listening on {DEVICE} \((\d+) Hz, (\d) channels?, resampled to 16000 Hz mono", line)
            if m:
                feeder.rate, feeder.channels = int(m[1]), int(m[2])
                feeder.speech = device_pcm(wav, feeder.rate, feeder.channels)
                t0 = time.monotonic()
                feeder.go.set()
                break
        out, err = proc.communicate(timeout=timeout)
    finally:
        proc.kill()
    return proc.returncode, out, "".join(err_lines) + err, time.monotonic() - t0


def test_mic_listen_hears_a_request_through_the_alsa_file_device(alsa_mic, utterance_wav, tmp_path, vosk_recognizer):
    env, feeder, captured = alsa_mic
    rc, out, err, _ = run_listen(feeder, utterance_wav(REQUEST), env, "--turns", "1", "--seconds", "90",
                                 "--store", str(tmp_path / "c.db"), "--output-device", SPEAKER)
    assert feeder.go.is_set(), err
    assert (feeder.rate, feeder.channels) == (44100, 2), err  # the device's rate (PortAudio's default), stereo
    assert rc == 0, err
    lines = out.splitlines()
    assert lines.pop(0).startswith("listen: On the table: a red, a green, a blue"), out  # which blocks there are
    assert lines[0].startswith(f"you: {REQUEST} (confidence "), out
    assert lines[1] == "agent: Can you show me what around means?", out
    # what the device delivered (the file plugin writes it out as read) is what was fed, 44.1 kHz stereo
    got = captured.read_bytes()
    assert len(got) >= len(feeder.speech) and got[:len(feeder.speech)] == feeder.speech
    # and the reply was spoken on the speaker device (44.1 kHz mono s16 as played): Vosk hears it
    from nlg.playback import resample

    played = (tmp_path / "played.raw").read_bytes()
    assert len(played) > 44100 * 2, err  # more than a second of speech
    heard = vosk_recognizer.transcribe(resample(played, 44100, 16000).tobytes()).text
    assert {"show", "around", "means"} <= set(heard.split()), heard


def test_mic_listen_ends_at_the_end_of_input(alsa_mic, utterance_wav, tmp_path):
    """The FIFO closed 0.3 s after the speech: the plugin gives PortAudio its last buffer again and again,
    faster than real time; listen takes that as the end of input, still hears the words, and exits 0."""
    env, feeder, _ = alsa_mic
    feeder.eof_after_s = 0.3  # less than the end-of-utterance silence: the stop ends the utterance
    rc, out, err, elapsed = run_listen(feeder, utterance_wav(REQUEST), env, "--seconds", "90",
                                       "--store", str(tmp_path / "c.db"), "--no-speak")
    assert rc == 0, err
    assert re.search(rf"showme listen: end of input: {DEVICE} gave [\d.]+ s of audio in [\d.]+ s", err), err
    lines = out.splitlines()[1:]  # after the scene line
    assert lines[0].startswith(f"you: {REQUEST} (confidence "), out
    assert lines[1:] == ["agent: Can you show me what around means?"], out
    assert elapsed < len(feeder.speech) / 4 / 44100 + 0.3 + 10  # not the 90 s of --seconds


def test_mic_downmixer_resamples_device_audio_to_16k_mono(speech_wavs, vosk_recognizer, tmp_path):
    """The conversion listen applies to each captured block: 48 kHz stereo s16 in uneven blocks -> 16 kHz mono."""
    from agent.commands.listen import Downmixer

    raw = device_pcm(speech_wavs["request"], 48000, 2)
    down = Downmixer(48000, 2)
    step = 4801 * 2  # not a whole number of frames: a frame split between blocks is kept for the next
    out = b"".join(down.feed(raw[i:i + step]) for i in range(0, len(raw), step)) + down.feed(b"", last=True)
    expected = len(raw) // 4 * 16000 // 48000
    assert abs(len(out) // 2 - expected) <= 16  # every sample, at 16 kHz (within 1 ms)
    t = vosk_recognizer.transcribe(out)
    assert [w for w in t.text.split() if w != "the"] == ["move", "red", "block", "around", "green", "block"]


def test_mic_without_devices_lists_none():
    done = subprocess.run([SHOWME, "listen", "--list-devices"], capture_output=True, text=True, timeout=60)
    assert (done.returncode, done.stdout, done.stderr) == (2, "", "showme listen: PortAudio lists no input device\n")


@pytest.mark.parametrize("info, fmt", [
    ({"default_samplerate": 44100.0, "max_input_channels": 128}, (44100, 2)),  # the ALSA file PCM
    ({"default_samplerate": 48000.0, "max_input_channels": 2}, (48000, 2)),
    ({"default_samplerate": 16000.0, "max_input_channels": 1}, (16000, 1)),
    ({"default_samplerate": 22050.0, "max_input_channels": 4}, (22050, 2)),
])
def test_mic_capture_format_is_the_devices(info, fmt):
    from agent.commands.listen import capture_format

    assert capture_format(info) == fmt


@pytest.mark.parametrize("text, device", [(None, None), ("3", 3), ("showme_mic", "showme_mic"), ("USB Mic 2", "USB Mic 2")])
def test_mic_device_is_an_index_or_a_name(text, device):
    from agent.commands.listen import parse_device

    assert parse_device(text) == device


def test_mic_clock_check():
    from agent.commands.listen import too_fast

    assert too_fast(0.0) == 1.0 and 3600 < too_fast(3600.0) < 3600 * 1.01 + 1  # start-up slack, 0.5% drift
