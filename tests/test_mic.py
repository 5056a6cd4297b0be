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

import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest


SHOWME = str(Path(sys.executable).with_name("showme"))
REQUEST = "can you move the red block around the green block"
DEVICE = "showme_mic"

ASOUNDRC = """\
pcm.{name} {{
    type file
    slave.pcm "null"
    infile "{fifo}"
    file "{captured}"
    format "raw"
}}
"""


def alsa_env(tmp_path, fifo, captured):
    """The environment of a child whose ALSA config adds the file device (XDG_CONFIG_HOME/alsa/asoundrc,
    which alsa.conf loads after ~/.asoundrc; HOME and the models stay as they are)."""
    conf = tmp_path / "xdg" / "alsa"
    conf.mkdir(parents=True)
    (conf / "asoundrc").write_text(ASOUNDRC.format(name=DEVICE, fifo=fifo, captured=captured))
    return {**os.environ, "XDG_CONFIG_HOME": str(tmp_path / "xdg")}


class Feeder(threading.Thread):
    """Writes s16le audio into the FIFO in real time: `speech` once `start` is set, then silence until stopped.

    The FIFO is opened read-write and non-blocking: PortAudio opens the device (and so the FIFO)
    several times while probing, which never blocks nor breaks the pipe, and a write into a full
    pipe that nobody reads any more does not hang the test."""

    def __init__(self, fifo: Path) -> None:
        super().__init__(daemon=True)
        self.fd = os.open(fifo, os.O_RDWR | os.O_NONBLOCK)
        self.go, self.stop = threading.Event(), threading.Event()
        self.rate = self.channels = 0
        self.speech = b""
        self.written = 0

    def run(self) -> None:
        self.go.wait()
        step = 2 * self.channels * (self.rate // 10)
        t0 = time.monotonic()
        i = 0
        while not self.stop.is_set():
            chunk = self.speech[i * step:(i + 1) * step]
            chunk += bytes(step - len(chunk))
            view = memoryview(chunk)
            while view and not self.stop.is_set():
                try:
                    view = view[os.write(self.fd, view):]
                except BlockingIOError:
                    time.sleep(0.01)
            self.written += step
            i += 1
            time.sleep(max(0.0, t0 + i * 0.1 - time.monotonic()))

    def close(self) -> None:
        self.stop.set()
        self.join(5)
        os.close(self.fd)


def device_pcm(wav: Path, rate: int, channels: int) -> bytes:
    """The utterance as the device's raw s16le (sox: its rate and channels), 0.5 s of silence before."""
    import speechgen

    out = wav.with_name(f"{wav.stem}.{rate}x{channels}.raw")
    speechgen.sox(str(wav), "-r", str(rate), "-c", str(channels), "-b", "16", "-e", "signed-integer", "-t", "raw",
                  str(out), "pad", "0.5", "0")
    return out.read_bytes()


@pytest.fixture
def mic(tmp_path):
    """(env, feeder, captured path): the ALSA file device fed from a FIFO, for a child process."""
    fifo, captured = tmp_path / "mic.fifo", tmp_path / "captured.raw"
    os.mkfifo(fifo)
    feeder = Feeder(fifo)
    feeder.start()
    yield alsa_env(tmp_path, fifo, captured), feeder, captured
    feeder.close()


def test_mic_lists_the_file_device_and_refuses_a_wrong_one(mic):
    env, _, _ = mic
    done = subprocess.run([SHOWME, "listen", "--list-devices"], capture_output=True, text=True, env=env, timeout=60)
    assert done.returncode == 0, done.stderr
    (line,) = [ln for ln in done.stdout.splitlines() if DEVICE in ln]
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


def test_mic_listen_hears_a_request_through_the_alsa_file_device(mic, utterance_wav, tmp_path):
    env, feeder, captured = mic
    wav = utterance_wav(REQUEST)
    proc = subprocess.Popen([SHOWME, "listen", "--device", DEVICE, "--turns", "1", "--seconds", "90",
                             "--store", str(tmp_path / "c.db")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    err_lines = []
    try:
        for line in proc.stderr:  # the device is opened: feed it at the format listen opened it with
            err_lines.append(line)
            m = re.match(rf"listening on {DEVICE} \((\d+) Hz, (\d) channels?, resampled to 16000 Hz mono", line)
            if m:
                feeder.rate, feeder.channels = int(m[1]), int(m[2])
                feeder.speech = device_pcm(wav, feeder.rate, feeder.channels)
                feeder.go.set()
                break
        out, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    err = "".join(err_lines) + err
    assert feeder.go.is_set(), err
    assert (feeder.rate, feeder.channels) == (44100, 2), err  # the device's rate (PortAudio's default), stereo
    assert proc.returncode == 0, err
    lines = out.splitlines()
    assert lines[0].startswith(f"you: {REQUEST} (confidence "), out
    assert lines[1] == "agent: Can you show me what around means?", out
    # what the device delivered (the file plugin writes it out as read) is what was fed, 44.1 kHz stereo
    got = captured.read_bytes()
    assert len(got) >= len(feeder.speech) and got[:len(feeder.speech)] == feeder.speech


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
