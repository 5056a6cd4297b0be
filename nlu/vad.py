"""Energy-based voice activity detection over 16 kHz mono s16 PCM (pure: numpy only).

A frame is speech when its level is ``margin_db`` above the tracked noise floor and above
an absolute floor. An utterance starts after ``min_speech_ms`` of speech and ends after
``end_silence_ms`` (about 600 ms) of silence following speech. ``segment`` works on a
whole buffer; ``Endpointer`` is the same detector fed chunk by chunk (the microphone
path), returning events with sample offsets.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

SAMPLE_RATE = 16000
"""Rate of the PCM the detector takes (Hz)."""


class VadEventKind(str, Enum):
    """What an Endpointer reports."""

    SPEECH_START = "speech_start"
    SPEECH_END = "speech_end"


@dataclass(frozen=True, slots=True)
class VadConfig:
    """Parameters of the detector."""

    frame_ms: int = 20
    """Analysis frame length (ms)."""
    end_silence_ms: int = 600
    """Silence after speech that ends an utterance (ms)."""
    min_speech_ms: int = 100
    """Speech needed before an utterance is taken to have started (ms)."""
    margin_db: float = 9.0
    """How far above the noise floor a speech frame must be (dB)."""
    abs_floor_dbfs: float = -66.0
    """A frame quieter than this is never speech (dB relative to full scale). Low enough for a
    quiet microphone (speech peaking at -36 dBFS has syllables near -60 dBFS); the margin over
    the tracked noise floor is what tells speech from a quiet room."""
    floor_rise_db_per_s: float = 3.0
    """How fast the noise-floor estimate may rise while no frame is quieter (dB/s)."""

    def __post_init__(self) -> None:
        if self.frame_ms <= 0 or self.end_silence_ms <= 0 or self.min_speech_ms < 0:
            raise ValueError(
                f"VadConfig needs frame_ms > 0, end_silence_ms > 0, min_speech_ms >= 0; got "
                f"{self.frame_ms}, {self.end_silence_ms}, {self.min_speech_ms}"
            )

    @property
    def frame_samples(self) -> int:
        """Samples per analysis frame at 16 kHz."""
        return SAMPLE_RATE * self.frame_ms // 1000


@dataclass(frozen=True, slots=True)
class VadEvent:
    """An utterance boundary."""

    kind: VadEventKind
    """Start or end of speech."""
    sample: int
    """Offset in samples from the first sample fed (16 kHz)."""


def frame_levels_dbfs(pcm: bytes | np.ndarray, frame_samples: int) -> np.ndarray:
    """RMS level of each whole frame in dBFS, shape (n_frames,); a trailing part frame is dropped."""
    x = np.frombuffer(pcm, dtype="<i2") if isinstance(pcm, (bytes, bytearray, memoryview)) else np.asarray(pcm)
    n = x.shape[0] // frame_samples
    if n == 0:
        return np.zeros(0)
    frames = x[: n * frame_samples].astype(np.float64).reshape(n, frame_samples) / 32768.0
    rms = np.sqrt(np.mean(frames * frames, axis=1))
    return 20.0 * np.log10(np.maximum(rms, 1e-6))


class Endpointer:
    """Streaming detector: ``push(chunk)`` returns the events that chunk completes.

    Pure state machine over frames (no clock, no I/O): time is the count of samples fed.
    """

    def __init__(self, config: VadConfig = VadConfig()) -> None:
        self.config = config
        """The detector's parameters."""
        self._rest = np.zeros(0, dtype=np.int16)
        self._n_frames = 0
        self._floor: float | None = None
        self._in_speech = False
        self._speech_run = 0
        self._silence_run = 0
        self._start_frame = 0

    @property
    def in_speech(self) -> bool:
        """Whether an utterance is open."""
        return self._in_speech

    @property
    def noise_floor_dbfs(self) -> float | None:
        """The current noise-floor estimate (None before the first frame)."""
        return self._floor

    def push(self, chunk: bytes) -> list[VadEvent]:
        """Feed s16le PCM (any length; an odd last byte is a ValueError)."""
        if len(chunk) % 2:
            raise ValueError(f"s16le PCM needs an even number of bytes, got {len(chunk)}")
        cfg = self.config
        fs = cfg.frame_samples
        x = np.concatenate([self._rest, np.frombuffer(chunk, dtype="<i2")])
        n = x.shape[0] // fs
        self._rest = x[n * fs:].copy()
        levels = frame_levels_dbfs(x[: n * fs], fs)
        events: list[VadEvent] = []
        rise = cfg.floor_rise_db_per_s * cfg.frame_ms / 1000.0
        need_speech = max(1, -(-cfg.min_speech_ms // cfg.frame_ms))
        need_silence = max(1, -(-cfg.end_silence_ms // cfg.frame_ms))
        for level in levels:
            # Fast fall, slow rise: the floor follows the quietest recent frames.
            self._floor = level if self._floor is None else min(level, self._floor + rise)
            is_speech = level > cfg.abs_floor_dbfs and level > self._floor + cfg.margin_db
            if is_speech:
                self._speech_run += 1
                self._silence_run = 0
            else:
                self._speech_run = 0
                self._silence_run += 1
            if not self._in_speech and self._speech_run >= need_speech:
                self._in_speech = True
                self._start_frame = self._n_frames - self._speech_run + 1
                events.append(VadEvent(VadEventKind.SPEECH_START, self._start_frame * fs))
            elif self._in_speech and self._silence_run >= need_silence:
                self._in_speech = False
                end_frame = self._n_frames - self._silence_run + 1
                events.append(VadEvent(VadEventKind.SPEECH_END, end_frame * fs))
            self._n_frames += 1
        return events


def segment(pcm: bytes, config: VadConfig = VadConfig()) -> list[tuple[int, int]]:
    """Utterances in a whole buffer as (start, end) sample offsets; an open one ends at the end."""
    ep = Endpointer(config)
    out: list[tuple[int, int]] = []
    start = None
    for ev in ep.push(pcm):
        if ev.kind is VadEventKind.SPEECH_START:
            start = ev.sample
        elif start is not None:
            out.append((start, ev.sample))
            start = None
    if start is not None:
        out.append((start, len(pcm) // 2))
    return out
