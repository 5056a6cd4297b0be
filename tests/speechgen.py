"""Test helper (not shipped): synthesize a user's utterance as a WAV file.

Voices: piper's joe (``"piper"``, speed via length_scale) and espeak-ng voices
(``"espeak:en-us"``, ``"espeak:en-gb"``, ``"espeak:en-us+f3"`` ...). Optional pink noise
is mixed in with sox, and sox converts to other formats (8 kHz, 44.1 kHz stereo,
24-bit, float) so the decoder sees what a user's files look like.
"""

from __future__ import annotations

import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

from nlg.tts import Engine, Speaker, espeak_to_wav

_SPEAKERS: dict[float, Speaker] = {}


@dataclass(frozen=True, slots=True)
class Voice:
    """A synthetic speaker."""

    name: str
    """"piper", or "espeak:<espeak-ng voice>"."""
    speed: float = 1.0
    """Relative speed: 1 normal, > 1 faster (piper length_scale = 1/speed; espeak wpm * speed)."""

    @property
    def label(self) -> str:
        """A short id for file names and reports."""
        return f"{self.name.replace(':', '-').replace('+', '_')}@{self.speed:g}"


def _piper(speed: float) -> Speaker:
    key = round(1.0 / speed, 3)
    if key not in _SPEAKERS:
        # No sampling noise: the same text gives the same audio, so tests are repeatable.
        _SPEAKERS[key] = Speaker(Engine.PIPER, length_scale=key, noise_scale=0.0,
                                 noise_w_scale=0.0).__enter__()
    return _SPEAKERS[key]


def sox(*args: str) -> None:
    """Run sox; raise with its message on failure."""
    exe = shutil.which("sox")
    if exe is None:
        raise RuntimeError("sox is not installed (apt-get install sox)")
    done = subprocess.run([exe, *args], capture_output=True, text=True, timeout=60)
    if done.returncode != 0:
        raise RuntimeError(f"sox {' '.join(args)} failed: {done.stderr.strip()}")


def speak(text: str, path: Path, voice: Voice = Voice("piper")) -> Path:
    """Synthesize ``text`` into a mono 16-bit WAV at ``path`` (the voice's own rate)."""
    path = Path(path)
    if voice.name == "piper":
        return _piper(voice.speed).to_wav(text, path)
    if voice.name.startswith("espeak:"):
        return espeak_to_wav(text, path, voice=voice.name.split(":", 1)[1], speed=int(160 * voice.speed))
    raise ValueError(f"unknown voice {voice.name!r}: use 'piper' or 'espeak:<voice>'")


def duration_s(path: Path) -> float:
    """Length of an audio file in seconds."""
    import soundfile as sf

    info = sf.info(str(path))
    return info.frames / info.samplerate


def add_noise(src: Path, dst: Path, vol: float = 0.05, kind: str = "pinknoise") -> Path:
    """Mix ``kind`` noise (sox synth) at ``vol`` into ``src``, written to ``dst``."""
    import soundfile as sf

    info = sf.info(str(src))
    noise = Path(dst).with_suffix(".noise.wav")
    sox("-n", "-r", str(info.samplerate), "-c", str(info.channels), "-b", "16", str(noise),
        "synth", f"{info.frames / info.samplerate:.3f}", kind, "vol", str(vol))
    sox("-m", str(src), str(noise), str(dst))
    noise.unlink()
    return Path(dst)


def convert(src: Path, dst: Path, *, rate: int | None = None, channels: int | None = None,
            bits: int | None = None, encoding: str | None = None) -> Path:
    """Convert with sox: rate (Hz), channels, bits (8/16/24/32), encoding (signed-integer, floating-point)."""
    out_opts: list[str] = []
    if rate:
        out_opts += ["-r", str(rate)]
    if channels:
        out_opts += ["-c", str(channels)]
    if bits:
        out_opts += ["-b", str(bits)]
    if encoding:
        out_opts += ["-e", encoding]
    sox(str(src), *out_opts, str(dst))
    return Path(dst)


def utterance(text: str, dst: Path, voice: Voice = Voice("piper"), *, noise: float | None = None,
              pad_s: float = 0.3) -> Path:
    """A user's utterance: speech with ``pad_s`` of silence around it, optional noise."""
    dst = Path(dst)
    raw = dst.with_suffix(".raw.wav")
    speak(text, raw, voice)
    padded = dst.with_suffix(".pad.wav") if noise else dst
    sox(str(raw), str(padded), "pad", str(pad_s), str(pad_s))
    raw.unlink()
    if noise:
        add_noise(padded, dst, vol=noise)
        padded.unlink()
    return dst
