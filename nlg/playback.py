"""Spoken replies to the speakers: PortAudio output through sounddevice, on a thread of its own.

``Player`` takes texts (synthesized with ``nlg.tts.Speaker``: piper, espeak-ng as the fallback)
or PCM, queues them, and plays them one after another on an output device, at the device's
own default rate (resampled with soxr). While it plays, ``speaking`` is set: a listener that
shares the room with the speakers (``showme listen``) does not hear the agent's own voice as
the user's (half duplex). A device that fails is reported once (``Player.error``) and the
conversation goes on without sound; nothing raises into the caller's loop.

    with Player(device="default") as player:
        player.say("Can you show me what around means?")
        player.wait()
"""

from __future__ import annotations

import logging
import queue
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from nlu.audio import devices, find_device, from_s16le, to_s16le, write_wav
from nlu.audio import resample as resample_float

_LOGGER = logging.getLogger(__name__)


class NoOutputDevice(RuntimeError):
    """No PortAudio output device (or not the one asked for)."""


def output_devices() -> list[dict]:
    """PortAudio's output devices (sounddevice.query_devices entries with output channels)."""
    return devices("output")


def output_device(device: str | int | None = None) -> dict:
    """The output device's info: by index, by (part of) its name, or the default; NoOutputDevice,
    naming the output devices there are, when there is none or `device` is not one."""
    info, reason = find_device(device, "output")
    if info is not None:
        return info
    available = output_devices()
    if not available:
        raise NoOutputDevice("no audio output device: PortAudio lists none")
    if device is None:
        return available[0]  # no default output, but there are outputs: the first one
    what = f"no output device with index {device}" if isinstance(device, int) else f"no output device named {device!r}"
    listed = ", ".join(f"{d['index']}: {d['name']}" for d in available)
    raise NoOutputDevice(f"{what} ({reason}); output devices: {listed}")


def resample(pcm: bytes, rate: int, to_rate: int) -> np.ndarray:
    """s16le mono PCM at `rate` as int16 samples at `to_rate` (nlu.audio's soxr resampling)."""
    return np.frombuffer(to_s16le(resample_float(from_s16le(pcm), rate, to_rate)), dtype="<i2")


class Player:
    """Plays queued replies on one output device, one at a time, on its own thread."""

    def __init__(self, device: str | int | None = None, *, speaker: Any = None,
                 wav_dir: str | Path | None = None, play: bool = True,
                 on_error: Callable[[str], None] | None = None) -> None:
        self.device = device
        self.speaker = speaker
        """An nlg.tts.Speaker for texts (made on first use when None)."""
        self.wav_dir = Path(wav_dir) if wav_dir is not None else None
        """Each spoken reply is also written here as reply-NN.wav, when set."""
        self.play = play
        """Whether to play at all (False: only the WAV files)."""
        self.on_error = on_error
        self.info: dict | None = None
        """The output device's info (after __enter__, when playing)."""
        self.speaking = threading.Event()
        """Set while a reply is being synthesized or played."""
        self.error: str | None = None
        """Why sound stopped (the first failure), or None."""
        self.wavs: list[Path] = []
        """The WAV files written (with wav_dir)."""
        self._queue: queue.Queue[tuple[str | None, bytes | None, int]] = queue.Queue()
        self._idle = threading.Event()
        self._idle.set()
        self._thread: threading.Thread | None = None
        self._own_speaker = False

    def __enter__(self) -> "Player":
        if self.play:
            self.info = output_device(self.device)  # NoOutputDevice: the caller says so before anything starts
        if self.wav_dir is not None:
            self.wav_dir.mkdir(parents=True, exist_ok=True)
        self._thread = threading.Thread(target=self._run, name="showme-player", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._thread is not None:
            self._queue.put((None, None, -1))
            self._thread.join(timeout=30)
            self._thread = None
        if self._own_speaker and self.speaker is not None:
            self.speaker.__exit__(None, None, None)

    def say(self, text: str) -> None:
        """Queue a text to be spoken."""
        self._idle.clear()
        self._queue.put((text, None, 0))

    def say_pcm(self, pcm: bytes, rate: int) -> None:
        """Queue s16le mono PCM to be played."""
        self._idle.clear()
        self._queue.put((None, pcm, rate))

    def wait(self, timeout_s: float | None = None) -> bool:
        """Wait until everything queued has been played; False on timeout."""
        return self._idle.wait(timeout_s)

    def _speaker(self) -> Any:
        if self.speaker is None:
            from nlg.tts import Speaker

            self.speaker = Speaker().__enter__()
            self._own_speaker = True
        return self.speaker

    def _run(self) -> None:
        while True:
            text, pcm, rate = self._queue.get()
            if rate < 0:
                self._idle.set()
                return
            self.speaking.set()
            try:
                if text is not None:
                    pcm, rate = self._speaker().synthesize(text)
                if self.wav_dir is not None:
                    path = self.wav_dir / f"reply-{len(self.wavs) + 1:02d}.wav"
                    self.wavs.append(write_wav(path, resample(pcm, rate, 16000).tobytes()))
                if self.play and self.error is None:
                    self._play(pcm, rate)
            except Exception as exc:  # a broken device or voice: said once, the dialogue goes on
                self._fail(f"{type(exc).__name__}: {exc}")
            finally:
                self.speaking.clear()
                if self._queue.empty():
                    self._idle.set()

    def _play(self, pcm: bytes, rate: int) -> None:
        import sounddevice as sd

        out_rate = int(self.info["default_samplerate"]) if self.info else rate
        samples = resample(pcm, rate, out_rate)
        sd.play(samples, samplerate=out_rate, device=self.info["index"] if self.info else None, blocking=True)

    def _fail(self, message: str) -> None:
        if self.error is None:
            self.error = message
            _LOGGER.warning("speech output stopped: %s", message)
            if self.on_error is not None:
                self.on_error(message)


__all__ = ["NoOutputDevice", "Player", "output_device", "output_devices", "resample"]
