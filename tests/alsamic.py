"""Test helper (not shipped): a virtual microphone, an ALSA `file` PCM whose input is a FIFO fed in real time.

No sound card is needed: alsa-lib's own `file` plugin (slave `null`, `infile` a FIFO) is a
capture device that PortAudio lists like any other; a child process sees it through
``$XDG_CONFIG_HOME/alsa/asoundrc`` (loaded by alsa.conf after ``~/.asoundrc``). The `null`
slave has no clock, so the writer paces the audio: 100 ms every 100 ms (docs/speech.md).
"""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

DEVICE = "showme_mic"
"""The PCM's name, as PortAudio lists it."""

SPEAKER = "showme_speaker"
"""A playback PCM (the `file` plugin, slave `null`) that writes what is played to a raw file."""

ASOUNDRC = """\
pcm.{name} {{
    type file
    slave.pcm "null"
    infile "{fifo}"
    file "{captured}"
    format "raw"
}}
pcm.{speaker} {{
    type file
    slave.pcm "null"
    file "{played}"
    format "raw"
}}
"""


def alsa_env(tmp_path: Path, fifo: Path, captured: Path, name: str = DEVICE, played: Path | None = None) -> dict[str, str]:
    """The environment of a child whose ALSA config adds the file devices (XDG_CONFIG_HOME/alsa/asoundrc,
    which alsa.conf loads after ~/.asoundrc; HOME and the models stay as they are): the microphone
    `name` and the speaker SPEAKER, which writes what is played to `played` (raw, as opened)."""
    conf = tmp_path / "xdg" / "alsa"
    conf.mkdir(parents=True)
    played = played or tmp_path / "played.raw"
    (conf / "asoundrc").write_text(ASOUNDRC.format(name=name, fifo=fifo, captured=captured, speaker=SPEAKER,
                                                   played=played))
    return {**os.environ, "XDG_CONFIG_HOME": str(tmp_path / "xdg")}


class Feeder(threading.Thread):
    """Writes s16le audio into the FIFO in real time: `speech` once `go` is set, then silence until
    stopped, or, with `eof_after_s`, that much silence and then the end of input (the FIFO closed).

    The FIFO is opened read-write and non-blocking: PortAudio opens the device (and so the FIFO)
    several times while probing, which neither blocks nor breaks the pipe, and a write into a full
    pipe that nobody reads any more does not hang the test."""

    def __init__(self, fifo: Path) -> None:
        super().__init__(daemon=True)
        self.fd = os.open(fifo, os.O_RDWR | os.O_NONBLOCK)
        self.go, self.stop = threading.Event(), threading.Event()
        self.rate = self.channels = 0
        self.speech = b""
        self.eof_after_s: float | None = None
        self.written = 0
        self.lock = threading.Lock()

    def run(self) -> None:
        self.go.wait()
        step = 2 * self.channels * (self.rate // 10)
        end = None if self.eof_after_s is None else len(self.speech) + 2 * self.channels * int(self.rate * self.eof_after_s)
        t0 = time.monotonic()
        i = 0
        while not self.stop.is_set() and (end is None or self.written < end):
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
        if end is not None:
            self._close_fd()  # no writer left: the plugin's read() gets end of file

    def _close_fd(self) -> None:
        with self.lock:
            if self.fd >= 0:
                os.close(self.fd)
                self.fd = -1

    def close(self) -> None:
        self.stop.set()
        self.join(5)
        self._close_fd()


def device_pcm(wav: Path, rate: int, channels: int) -> bytes:
    """The utterance as the device's raw s16le (sox: its rate and channels), 0.5 s of silence before."""
    import speechgen

    out = wav.with_name(f"{wav.stem}.{rate}x{channels}.raw")
    speechgen.sox(str(wav), "-r", str(rate), "-c", str(channels), "-b", "16", "-e", "signed-integer", "-t", "raw",
                  str(out), "pad", "0.5", "0")
    return out.read_bytes()
