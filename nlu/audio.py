"""Decoding and resampling audio to what the recognizer takes: 16 kHz mono s16le PCM.

Reads anything libsndfile reads (WAV, FLAC, OGG/Vorbis, ...) at any common rate
(8 to 48 kHz and up), mono or multi-channel, 8/16/24/32-bit int or float; mixes down
to mono; resamples with soxr (high quality) to 16 kHz. Vosk aborts the process on
audio below the model's rate, so everything is resampled to ``TARGET_RATE`` first.
Files that are not audio, truncated, empty or absurd raise ``AudioError`` naming the
file and what is wrong.
"""

from __future__ import annotations

import io
import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

_LOGGER = logging.getLogger(__name__)

TARGET_RATE = 16000
"""Sample rate of every PCM stream on the bus and into Vosk (Hz)."""

MIN_RATE = 4000
"""Lowest accepted source sample rate (Hz); below this a file is taken as broken."""

MAX_RATE = 384000
"""Highest accepted source sample rate (Hz)."""

MAX_CHANNELS = 16
"""Most channels accepted in a source file."""

MAX_DURATION_S = 600.0
"""Longest accepted audio (seconds): an utterance, not a recording session."""


class AudioError(ValueError):
    """Audio that cannot be used, with the file name and what is wrong."""


@dataclass(frozen=True, slots=True, eq=False)
class Audio:
    """Decoded mono audio."""

    samples: np.ndarray
    """Float32 samples in [-1, 1], shape (n_samples,), read-only."""
    sample_rate: int
    """Rate of ``samples`` in Hz."""
    source_rate: int
    """Sample rate of the file as read (Hz), before any resampling."""
    source_channels: int
    """Number of channels in the file as read (mixed down to mono here)."""
    source_format: str
    """libsndfile's container/subtype, e.g. 'WAV/PCM_24', or 'raw s16le'."""
    name: str
    """Where it came from (file name, or a label for bytes), for messages."""

    @property
    def duration_s(self) -> float:
        """Length in seconds."""
        return self.samples.shape[0] / self.sample_rate


def _name_of(source: str | os.PathLike[str] | bytes, name: str | None) -> str:
    if name:
        return name
    if isinstance(source, (bytes, bytearray, memoryview)):
        return "<audio bytes>"
    return str(source)


_UNKNOWN_SIZES = (0, 0xFFFFFFFF)
"""Chunk sizes a streaming writer leaves when it cannot seek back (the length is 'to the end')."""


def check_riff(head: bytes, total: int, label: str) -> None:
    """AudioError when a RIFF/WAVE file's data chunk is cut short: its header declares more
    bytes of samples than the file holds (a download or copy that stopped early). `head` is
    the start of the file (at least its header chunks), `total` the file's size in bytes.
    Files written as a stream (size fields 0 or 0xFFFFFFFF) and other formats pass."""
    import struct

    if len(head) < 12 or head[:4] != b"RIFF" or head[8:12] != b"WAVE":
        return
    pos = 12
    while pos + 8 <= len(head):
        cid, size = head[pos:pos + 4], struct.unpack("<I", head[pos + 4:pos + 8])[0]
        if cid == b"data":
            if size in _UNKNOWN_SIZES:
                return
            have = total - (pos + 8)
            if have < size:
                raise AudioError(
                    f"{label}: WAV data chunk is cut short: its header declares {size} bytes of samples, "
                    f"the file holds {max(0, have)} (truncated file)")
            return
        pos += 8 + size + (size & 1)
    # no data chunk within the head: libsndfile says what is wrong


def decode(
    source: str | os.PathLike[str] | bytes,
    *,
    name: str | None = None,
    max_duration_s: float = MAX_DURATION_S,
) -> Audio:
    """Decode a file (path) or a file's bytes to float mono at its own rate.

    Raises AudioError for a missing, empty, non-audio, truncated, sample-free or absurd
    (rate, channels, duration, non-finite samples) input.
    """
    import soundfile as sf

    label = _name_of(source, name)
    if isinstance(source, (bytes, bytearray, memoryview)):
        data = bytes(source)
        if not data:
            raise AudioError(f"{label}: empty (0 bytes), not an audio file")
        head, total = data[:1 << 16], len(data)
        stream: object = io.BytesIO(data)
    else:
        path = Path(source)
        if not path.exists():
            raise AudioError(f"{label}: no such file")
        if path.is_dir():
            raise AudioError(f"{label}: is a directory, not an audio file")
        size = path.stat().st_size
        if size == 0:
            raise AudioError(f"{label}: empty (0 bytes), not an audio file")
        with open(path, "rb") as fh:
            head, total = fh.read(1 << 16), size
        stream = str(path)
    try:
        with sf.SoundFile(stream) as f:
            rate, channels, frames = f.samplerate, f.channels, f.frames
            fmt = f"{f.format}/{f.subtype}"
            if not MIN_RATE <= rate <= MAX_RATE:
                raise AudioError(
                    f"{label}: sample rate {rate} Hz is absurd (accepted {MIN_RATE}..{MAX_RATE} Hz)"
                )
            if not 1 <= channels <= MAX_CHANNELS:
                raise AudioError(f"{label}: {channels} channels (accepted 1..{MAX_CHANNELS})")
            if frames > max_duration_s * rate:
                raise AudioError(
                    f"{label}: {frames / rate:.1f} s long, more than the {max_duration_s:.0f} s accepted"
                )
            check_riff(head, total, label)
            data2d = f.read(dtype="float32", always_2d=True)
    except AudioError:
        raise
    except (sf.LibsndfileError, RuntimeError, TypeError, ValueError) as err:
        raise AudioError(f"{label}: not a readable audio file (or truncated): {err}") from err
    if data2d.shape[0] == 0:
        raise AudioError(f"{label}: contains 0 samples ({fmt}, {rate} Hz)")
    if not np.all(np.isfinite(data2d)):
        raise AudioError(f"{label}: contains non-finite samples (NaN or infinity)")
    mono = data2d.mean(axis=1, dtype=np.float32) if channels > 1 else data2d[:, 0]
    # Float files may exceed full scale; clip rather than wrap when converting to s16.
    mono = np.clip(mono, -1.0, 1.0).astype(np.float32, copy=False)
    mono.setflags(write=False)
    return Audio(
        samples=mono,
        sample_rate=rate,
        source_rate=rate,
        source_channels=channels,
        source_format=fmt,
        name=label,
    )


def resample(samples: np.ndarray, from_rate: int, to_rate: int = TARGET_RATE) -> np.ndarray:
    """Float mono samples at ``from_rate`` -> float32 at ``to_rate`` (soxr, high quality)."""
    x = np.asarray(samples, dtype=np.float32)
    if from_rate == to_rate:
        return x
    import soxr

    return soxr.resample(x, from_rate, to_rate, quality="HQ").astype(np.float32, copy=False)


def to_s16le(samples: np.ndarray) -> bytes:
    """Float samples in [-1, 1] -> signed 16-bit little-endian PCM bytes (clipped)."""
    x = np.clip(np.asarray(samples, dtype=np.float32), -1.0, 1.0)
    return (np.round(x * 32767.0)).astype("<i2").tobytes()


def from_s16le(pcm: bytes, *, name: str = "<pcm>") -> np.ndarray:
    """s16le PCM bytes -> float32 samples in [-1, 1]; AudioError on an odd byte count."""
    if len(pcm) % 2:
        raise AudioError(f"{name}: s16le PCM must have an even number of bytes, got {len(pcm)}")
    return np.frombuffer(pcm, dtype="<i2").astype(np.float32) / 32768.0


def devices(kind: str) -> list[dict]:
    """PortAudio's devices with `kind` ('input' or 'output') channels (sounddevice.query_devices entries)."""
    import sounddevice as sd

    try:
        return [dict(d) for d in sd.query_devices() if d.get(f"max_{kind}_channels", 0) > 0]
    except sd.PortAudioError:
        return []


def parse_device(text: str | None) -> str | int | None:
    """A `--device` option as given: an index (digits) or a name (a substring of the device's name)."""
    if text is None:
        return None
    return int(text) if text.strip().isdigit() else text


def find_device(device: str | int | None, kind: str) -> tuple[dict | None, str]:
    """The PortAudio device `device` (None: the default `kind` device; an index; or a name, which
    PortAudio matches as a substring) with `kind` channels: (its info, "") or (None, why not)."""
    import sounddevice as sd

    try:
        info = sd.query_devices(device, kind=kind) if device is None else sd.query_devices(device)
    except (sd.PortAudioError, ValueError) as err:
        return None, str(err)
    if not info or info.get(f"max_{kind}_channels", 0) < 1:
        return None, f"it has no {kind} channels"
    return dict(info), ""


def to_target(audio: Audio, rate: int = TARGET_RATE) -> Audio:
    """The same audio resampled to ``rate`` (16 kHz by default)."""
    if audio.sample_rate == rate:
        return audio
    out = resample(audio.samples, audio.sample_rate, rate)
    out.setflags(write=False)
    return Audio(
        samples=out,
        sample_rate=rate,
        source_rate=audio.source_rate,
        source_channels=audio.source_channels,
        source_format=audio.source_format,
        name=audio.name,
    )


def load_pcm16k(
    source: str | os.PathLike[str] | bytes,
    *,
    name: str | None = None,
    max_duration_s: float = MAX_DURATION_S,
) -> bytes:
    """Any readable audio file (path or bytes) -> 16 kHz mono s16le PCM for the recognizer."""
    audio = to_target(decode(source, name=name, max_duration_s=max_duration_s))
    _LOGGER.debug(
        "%s: %s, %d Hz, %d ch -> %d samples at %d Hz",
        audio.name, audio.source_format, audio.source_rate, audio.source_channels,
        audio.samples.shape[0], audio.sample_rate,
    )
    return to_s16le(audio.samples)


QUIET_PEAK = 0.1
"""Speech peaking below this (-20 dBFS) is quiet: `boost_quiet` raises it."""

BOOST_TO = 0.3
"""The peak quiet speech is raised to (about -10 dBFS, room left for louder syllables later)."""

MAX_BOOST = 40.0
"""The most quiet speech is amplified (32 dB)."""


def quiet_gain(pcm_s16: bytes) -> float:
    """The gain for s16le speech whose loudest sample is in `pcm_s16`: 1 for speech at a normal
    level, up to MAX_BOOST for quiet speech (a microphone far away or turned down). The small
    Vosk model hears speech peaking at -36 dBFS much worse than the same speech at -6 dBFS
    (bench/asr.py's "quiet" condition, measured on its tuning part: 20 of 45 utterances
    understood as they are, 35 of 45 raised)."""
    if len(pcm_s16) < 2:
        return 1.0
    peak = float(np.abs(np.frombuffer(pcm_s16[: len(pcm_s16) // 2 * 2], dtype="<i2").astype(np.int32)).max()) / 32768.0
    if peak <= 0.0 or peak >= QUIET_PEAK:
        return 1.0
    return min(MAX_BOOST, BOOST_TO / peak)


def apply_gain(pcm_s16: bytes, gain: float) -> bytes:
    """s16le PCM amplified by `gain` (clipped at full scale); the same bytes for gain 1."""
    if gain == 1.0 or not pcm_s16:
        return pcm_s16
    x = np.frombuffer(pcm_s16, dtype="<i2").astype(np.float32) * gain
    return np.clip(np.round(x), -32768, 32767).astype("<i2").tobytes()


def write_wav(path: str | os.PathLike[str], pcm_s16: bytes, sample_rate: int = TARGET_RATE) -> Path:
    """Write mono s16le PCM as a 16-bit WAV file."""
    import soundfile as sf

    samples = np.frombuffer(pcm_s16, dtype="<i2")
    sf.write(str(path), samples, sample_rate, subtype="PCM_16")
    return Path(path)
