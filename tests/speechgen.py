"""Test audio (not shipped): a user's utterances spoken by many synthetic voices in many rooms.

Two uses:

- **One utterance** (the tests): ``utterance(text, path, Voice("espeak:en-gb-scotland+f3", 1.2))``,
  with optional pink noise; ``convert`` makes other formats (8 kHz, 44.1 kHz stereo, 24-bit,
  float) so the decoder sees what a user's files look like.
- **The wide corpus** (bench/asr.py and the slow lesson test): ``python tests/speechgen.py
  --out DIR [--part tuning|heldout|all] [--quick]`` writes WAVs and ``manifest.jsonl`` (one
  line per utterance: file, text, kind, expects, part, family, voice, condition).

  * **Voices.** Every English espeak-ng voice installed (``espeak-ng --voices=en``, the
    ``gmw/`` ones: en-gb, en-us, en-gb-scotland, en-gb-x-rp, en-gb-x-gbclan, en-gb-x-gbcwmd,
    en-029, en-us-nyc; the ``mb/`` MBROLA voices need the mbrola program, which Debian
    does not ship) with every variant (``espeak-ng --voices=variant``: m1..m8, f1..f5, klatt,
    croak, whisper, ...) at several speeds (words per minute) and pitches; piper's joe at
    several length, noise and noise-w scales. A *family* is the espeak-ng voice (the accent)
    or "piper"; the variant, speed and pitch change within it.
  * **Conditions.** clean; pink, brown, white and babble noise at 10-20 dB SNR (SNR over the
    speech's active samples); telephone band (300-3400 Hz, 8 kHz, mu-law); 8 kHz; two
    reverberant rooms (sox reverb); quiet (-36 dB); clipped (+15 dB into full scale);
    compressed (sox compand); long silences (3 s of a low noise floor around the speech).
  * **Texts.** Requests (verbs, paths, manners, fillers, goals with counts, pronouns, new
    words), answers (the forms people use, restatements, corrections, asides such as
    "that's enough") and demonstration moves ("now to its east", "now two blocks up").
  * **Parts.** ``tuning`` may be used to fit anything (bench/asr.py --fit); ``heldout`` never
    is. The two share no request or move text, no espeak-ng variant, no speed/pitch pair and no
    piper setting; held-out speeds and pitches reach further out (130-230 wpm, pitch 20-85)
    and some request and move templates occur only there.

Everything is deterministic (seeded) except piper's own sampling noise at noise_scale > 0.
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import random
import re
import shutil
import subprocess
import sys
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from nlg.tts import Engine, Speaker, espeak_to_wav  # noqa: E402

_SPEAKERS: dict[tuple, Speaker] = {}

SCENE_COLOURS = ("red", "green", "blue", "yellow", "orange", "purple")
"""The colours of the blocks on the table the utterances talk about (agent.voice.TALK_SCENE)."""

ABSENT_COLOURS = ("pink", "white", "black", "brown")
"""Colours a few held-out requests name although no such block is there."""


@dataclass(frozen=True, slots=True)
class Voice:
    """A synthetic speaker."""

    name: str
    """"piper", or "espeak:<voice>[+<variant>]" ("espeak:en-gb-scotland+f3")."""
    speed: float = 1.0
    """Relative speed: 1 normal, > 1 faster (piper length_scale = 1/speed; espeak 160 wpm * speed)."""
    pitch: int | None = None
    """espeak-ng pitch 0..99 (None: the voice's, 50)."""
    noise_scale: float | None = None
    """piper's generator noise (None: 0, deterministic)."""
    noise_w: float | None = None
    """piper's phoneme-width noise (None: 0, deterministic)."""

    @property
    def engine(self) -> str:
        return "piper" if self.name == "piper" else "espeak"

    @property
    def family(self) -> str:
        """The accent: "piper", or the espeak-ng voice without its variant ("en-gb-scotland")."""
        if self.engine == "piper":
            return "piper"
        return self.name.split(":", 1)[1].split("+", 1)[0]

    @property
    def label(self) -> str:
        """A short id for file names and reports."""
        base = f"{self.name.replace(':', '-').replace('+', '_')}@{self.speed:g}"
        if self.pitch is not None:
            base += f"p{self.pitch}"
        if self.noise_scale is not None or self.noise_w is not None:
            base += f"n{self.noise_scale or 0:g}w{self.noise_w or 0:g}"
        return base


def _piper(voice: Voice) -> Speaker:
    key = (round(1.0 / voice.speed, 3), voice.noise_scale or 0.0, voice.noise_w or 0.0)
    if key not in _SPEAKERS:
        # noise 0 (the default here): the same text gives the same audio, so tests are repeatable.
        _SPEAKERS[key] = Speaker(Engine.PIPER, length_scale=key[0], noise_scale=key[1],
                                 noise_w_scale=key[2]).__enter__()
    return _SPEAKERS[key]


def sox(*args: str) -> None:
    """Run sox repeatably (-R: the same dither and noise every time, so the same call gives the same
    audio and a test heard it the same way in every run); raise with its message on failure."""
    exe = shutil.which("sox")
    if exe is None:
        raise RuntimeError("sox is not installed (apt-get install sox)")
    done = subprocess.run([exe, *(() if "-R" in args else ("-R",)), *args], capture_output=True, text=True, timeout=60)
    if done.returncode != 0:
        raise RuntimeError(f"sox {' '.join(args)} failed: {done.stderr.strip()}")


def speak(text: str, path: Path, voice: Voice = Voice("piper")) -> Path:
    """Synthesize ``text`` into a mono 16-bit WAV at ``path`` (the voice's own rate)."""
    path = Path(path)
    if voice.name == "piper":
        return _piper(voice).to_wav(text, path)
    if voice.name.startswith("espeak:"):
        return espeak_to_wav(text, path, voice=espeak_voice_arg(voice.name.split(":", 1)[1]),
                             speed=int(160 * voice.speed), pitch=voice.pitch)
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


# ------------------------------------------------------------------------------------------
# Voices of the wide corpus.


def espeak_english_voices() -> tuple[str, ...]:
    """The English espeak-ng voices installed that espeak-ng speaks itself (not MBROLA's)."""
    out = subprocess.run(["espeak-ng", "--voices=en"], capture_output=True, text=True, check=True).stdout
    names = []
    for line in out.splitlines()[1:]:
        cols = line.split()
        if len(cols) >= 5 and cols[1].startswith("en") and not cols[4].startswith("mb/"):
            names.append(cols[1])
    return tuple(sorted(dict.fromkeys(names)))


_VOICE_FILES: dict[str, str] | None = None


def espeak_voice_files() -> dict[str, str]:
    """The English espeak-ng voices installed (language name -> voice file, "en-gb" -> "gmw/en")."""
    global _VOICE_FILES
    if _VOICE_FILES is None:
        out = subprocess.run(["espeak-ng", "--voices=en"], capture_output=True, text=True, check=True).stdout
        files: dict[str, str] = {}
        for line in out.splitlines()[1:]:
            cols = line.split()
            if len(cols) >= 5 and cols[1].startswith("en") and not cols[4].startswith("mb/"):
                files.setdefault(cols[1], cols[4])
        _VOICE_FILES = files
    return _VOICE_FILES


def espeak_voice_arg(name: str) -> str:
    """What to pass espeak-ng's -v for a voice[+variant]: the voice by its file ("gmw/en+Demonic").
    espeak-ng 1.51 ignores a variant after some language names: "en-gb+Demonic" is byte for byte
    plain en-gb (its language name resolves to gmw/en without the variant), while "gmw/en+Demonic"
    applies it; for the other English voices both spellings give the same audio."""
    voice, plus, variant = name.partition("+")
    if not plus:
        return name
    return f"{espeak_voice_files().get(voice, voice)}+{variant}"


def espeak_variants() -> tuple[str, ...]:
    """Every espeak-ng voice variant installed (the names after '+')."""
    out = subprocess.run(["espeak-ng", "--voices=variant"], capture_output=True, text=True, check=True).stdout
    names = []
    for line in out.splitlines()[1:]:
        cols = line.split()
        if len(cols) >= 5 and cols[4].startswith("!v/"):
            names.append(cols[4][3:])
    return tuple(sorted(dict.fromkeys(names)))


def _stable(text: str) -> int:
    return int(hashlib.sha1(text.encode()).hexdigest()[:8], 16)


def in_heldout(name: str) -> bool:
    """Whether a variant (or any name) belongs to the held-out part: 3 in 5, by a stable hash."""
    return _stable(name) % 5 < 3


TUNING_SPEEDS = (0.95, 1.1, 1.25)
"""espeak-ng speed factors of the tuning part (x 160 wpm)."""
HELDOUT_SPEEDS = (0.8, 1.0, 1.15, 1.3, 1.45)
TUNING_PITCHES = (40, 55, 65)
HELDOUT_PITCHES = (20, 35, 50, 70, 85)
TUNING_PIPER = ((1.0, 0.0, 0.0), (0.9, 0.667, 0.8), (1.1, 0.667, 0.8))
"""(speed, noise_scale, noise_w) of piper in the tuning part."""
HELDOUT_PIPER = ((0.8, 0.5, 0.5), (0.95, 0.9, 1.0), (1.2, 0.3, 0.6), (1.35, 0.667, 0.8), (1.05, 1.0, 1.2))


def voices(part: str, family: str) -> list[Voice]:
    """The voice settings of one family in one part, in a fixed order to cycle through."""
    held = part == "heldout"
    if family == "piper":
        return [Voice("piper", s, noise_scale=n, noise_w=w) for s, n, w in (HELDOUT_PIPER if held else TUNING_PIPER)]
    variants = [v for v in espeak_variants() if in_heldout(v) == held]
    speeds, pitches = (HELDOUT_SPEEDS, HELDOUT_PITCHES) if held else (TUNING_SPEEDS, TUNING_PITCHES)
    pairs = list(itertools.product(speeds, pitches))
    rng = random.Random(f"{part}:{family}")
    rng.shuffle(variants)
    rng.shuffle(pairs)
    return [Voice(f"espeak:{family}+{var}", pairs[i % len(pairs)][0], pitch=pairs[i % len(pairs)][1])
            for i, var in enumerate(variants)]


def families() -> tuple[str, ...]:
    """piper and every English espeak-ng voice."""
    return ("piper",) + espeak_english_voices()


# ------------------------------------------------------------------------------------------
# Rooms, noise and channels.


CONDITIONS = ("clean", "pink20", "pink10", "brown15", "white20", "babble15", "phone", "8k", "room", "hall",
              "quiet", "clipped", "compressed", "silences", "hall+pink15")
"""Every condition; each utterance gets one, cycling."""


def _read(path: Path) -> tuple[np.ndarray, int]:
    import soundfile as sf

    x, rate = sf.read(str(path), dtype="float32", always_2d=False)
    return (x if x.ndim == 1 else x.mean(axis=1)).astype(np.float32), rate


def _write(path: Path, x: np.ndarray, rate: int, subtype: str = "PCM_16") -> Path:
    import soundfile as sf

    sf.write(str(path), np.clip(x, -1.0, 1.0), rate, subtype=subtype)
    return Path(path)


def coloured_noise(n: int, kind: str, rng: np.random.Generator) -> np.ndarray:
    """n samples of white, pink (1/f power) or brown (1/f^2) noise, unit RMS."""
    white = rng.standard_normal(n)
    if kind != "white":
        spec = np.fft.rfft(white)
        f = np.arange(spec.size, dtype=float)
        f[0] = 1.0
        spec /= np.sqrt(f) if kind == "pink" else f
        white = np.fft.irfft(spec, n)
    return (white / (np.sqrt(np.mean(white ** 2)) + 1e-12)).astype(np.float32)


def speech_rms(x: np.ndarray, rate: int) -> float:
    """RMS over the active part of speech (20 ms frames within 30 dB of the loudest)."""
    frame = max(1, rate // 50)
    n = x.size // frame
    if n == 0:
        return float(np.sqrt(np.mean(x ** 2)) + 1e-12)
    power = (x[: n * frame].reshape(n, frame) ** 2).mean(axis=1)
    active = power[power > power.max() * 1e-3]
    return float(np.sqrt(active.mean()) + 1e-12)


def _babble(n: int, rate: int, rng: np.random.Generator, tmp: Path) -> np.ndarray:
    """Four espeak-ng talkers at once saying unrelated sentences (a room of people), unit RMS."""
    lines = ("the meeting starts after lunch on tuesday", "could you pass me the salt please",
             "i think the train was late again this morning", "we should paint the kitchen a lighter colour",
             "have you seen the new film at the cinema", "my sister moved to a flat near the river")
    voices_ = ("en-us+m3", "en-gb+f2", "en-us+f4", "en-gb-x-rp+m5")
    out = np.zeros(n, np.float32)
    for i, v in enumerate(voices_):
        wav = tmp.with_suffix(f".babble{i}.wav")
        espeak_to_wav(". ".join(rng.permutation(lines)), wav, voice=v, speed=170)
        b, r = _read(wav)
        wav.unlink()
        if r != rate:
            from nlu.audio import resample

            b = resample(b, r, rate)
        b = np.tile(b, int(np.ceil(n / max(1, b.size))) + 1)
        start = int(rng.integers(0, max(1, b.size - n)))
        out += b[start:start + n] / (np.sqrt(np.mean(b ** 2)) + 1e-12)
    return out / (np.sqrt(np.mean(out ** 2)) + 1e-12)


def apply_condition(src: Path, dst: Path, condition: str, seed: int) -> Path:
    """Write `src` (mono speech) to `dst` as heard in `condition` (see CONDITIONS)."""
    rng = np.random.default_rng(seed)
    x, rate = _read(src)
    pad = np.zeros(int(0.3 * rate), np.float32)
    if condition == "silences":
        pad = np.zeros(int(3.0 * rate), np.float32)
    x = np.concatenate([pad, x, pad])
    for part in condition.split("+"):
        m = re.fullmatch(r"(pink|brown|white|babble)(\d+)", part)
        if m:
            kind, snr = m.group(1), float(m.group(2))
            level = speech_rms(x, rate) / 10 ** (snr / 20)
            noise = _babble(x.size, rate, rng, dst) if kind == "babble" else coloured_noise(x.size, kind, rng)
            x = x + level * noise
        elif part in ("room", "hall"):
            tmp_in, tmp_out = dst.with_suffix(".rin.wav"), dst.with_suffix(".rout.wav")
            _write(tmp_in, np.concatenate([x, np.zeros(int(0.8 * rate), np.float32)]), rate)
            args = ("40", "50", "40", "100", "5") if part == "room" else ("85", "30", "100", "100", "20", "0")
            sox(str(tmp_in), str(tmp_out), "reverb", *args, "channels", "1")
            x, _ = _read(tmp_out)
            tmp_in.unlink()
            tmp_out.unlink()
        elif part in ("phone", "8k"):
            tmp_in = dst.with_suffix(".cin.wav")
            _write(tmp_in, x, rate)
            if part == "phone":
                sox(str(tmp_in), "-r", "8000", "-e", "u-law", str(dst), "sinc", "300-3400")
            else:
                sox(str(tmp_in), "-r", "8000", "-b", "16", str(dst))
            tmp_in.unlink()
            return Path(dst)
        elif part == "quiet":
            x = x * 10 ** (-36 / 20) / (np.abs(x).max() + 1e-12) * 0.9
            x = x + 10 ** (-75 / 20) * rng.standard_normal(x.size).astype(np.float32)  # a microphone's hiss
        elif part == "clipped":
            x = np.clip(x / (np.abs(x).max() + 1e-12) * 10 ** (15 / 20), -1.0, 1.0)
        elif part == "compressed":
            tmp_in = dst.with_suffix(".cin.wav")
            _write(tmp_in, x, rate)
            sox(str(tmp_in), str(dst), "compand", "0.01,0.15", "6:-70,-60,-40,-8,-20,-6,0,-3", "-3", "-90", "0.05")
            tmp_in.unlink()
            return Path(dst)
        elif part == "silences":
            x = x + 10 ** (-60 / 20) * coloured_noise(x.size, "pink", rng)
        elif part != "clean":
            raise ValueError(f"unknown condition {condition!r}; one of {', '.join(CONDITIONS)}")
    peak = np.abs(x).max()
    if condition not in ("quiet", "clipped") and peak > 0.99:
        x = x * 0.99 / peak  # noise added to loud speech must not clip unless asked for
    return _write(dst, x, rate)


# ------------------------------------------------------------------------------------------
# What people say.


@dataclass(frozen=True, slots=True)
class Text:
    """One sentence of the corpus."""

    kind: str
    """'request', 'answer' or 'move' (what the bench reports on)."""
    text: str
    """What is said."""
    expects: str
    """What the dialogue expects when it is said: utterance, yes_no, demonstration or which."""
    parts: tuple[str, ...] = ()
    """Of a 'which' answer: the parts of the question it answers ("Which part is wrong? 1: ...");
    of a 'slot' answer: the words offered ("Did you say around, along or past?")."""


VERBS = ("move", "slide", "push", "put", "shove", "nudge", "drag", "bring", "take", "pull")
PATHS = ("around", "toward", "towards", "away from", "next to", "past", "behind", "in front of",
         "to the left of", "to the right of", "closer to", "around", "past", "next to")
MANNERS = ("clockwise", "counterclockwise", "slowly", "quickly", "anticlockwise")
FILLERS = ("can you", "please", "could you", "now", "i want you to", "would you", "okay")
NUMBER_WORDS = ("two", "three", "four", "five")
NEW_VERBS = ("wiggle", "circle", "bump", "roll")
SIDES = ("east", "west", "north", "south", "left", "right")
DIRS = ("up", "down", "to the left", "to the right", "north", "south", "east", "west")
REL = ("next to", "behind", "in front of", "to the left of", "to the right of", "to the north of",
       "to the south of", "to the east of", "to the west of")


def _request_templates(rng: random.Random, colours: Sequence[str], heldout: bool) -> list:
    def c2():
        a, b = rng.sample(list(colours), 2)
        return a, b

    def t_basic():
        a, b = c2()
        return f"{rng.choice(VERBS)} the {a} block {rng.choice(PATHS)} the {b} block"

    def t_one():
        a, b = c2()
        return f"{rng.choice(VERBS)} the {a} block {rng.choice(PATHS)} the {b} one"

    def t_filler():
        a, b = c2()
        return f"{rng.choice(FILLERS)} {rng.choice(VERBS)} the {a} block {rng.choice(PATHS)} the {b} block"

    def t_manner():
        a, b = c2()
        return f"{rng.choice(VERBS)} the {a} block around the {b} block {rng.choice(MANNERS)}"

    def t_cube():
        a, b = c2()
        return f"{rng.choice(VERBS)} the {a} cube {rng.choice(PATHS)} the {b} cube"

    def t_goal():
        verb, shape = rng.choice((("make", "stack"), ("build", "row"), ("make", "row"), ("build", "tower"),
                                  ("make", "line")))
        return f"{verb} a {shape} of {rng.choice(NUMBER_WORDS)} blocks"

    def t_stack_n():
        return f"{rng.choice(('stack', 'line up'))} {rng.choice(NUMBER_WORDS)} blocks"

    def t_it():
        return f"{rng.choice(VERBS)} it {rng.choice(PATHS)} the {rng.choice(colours)} block"

    def t_new():
        a, b = c2()
        return f"{rng.choice(NEW_VERBS)} the {a} block {rng.choice(('next to', 'around', 'past'))} the {b} block"

    # held-out only shapes
    def t_polite():
        a, b = c2()
        return (f"{rng.choice(('could you please', 'can you please', 'would you please'))} {rng.choice(VERBS)} "
                f"the {a} one {rng.choice(PATHS)} the {b} block {rng.choice(MANNERS)}")

    def t_set():
        cs = rng.sample(list(colours), 3)
        return rng.choice((f"stack the {cs[0]} {cs[1]} and {cs[2]} blocks", f"line up the {cs[0]} and {cs[1]} blocks"))

    def t_for_me():
        a, b = c2()
        return f"{rng.choice(VERBS)} the {a} block {rng.choice(PATHS)} the {b} block for me"

    base = [t_basic, t_basic, t_one, t_filler, t_manner, t_cube, t_goal, t_goal, t_stack_n, t_it, t_new]
    return base + [t_polite, t_set, t_for_me] if heldout else base


def _move_templates(rng: random.Random, colours: Sequence[str], heldout: bool) -> list:
    def m_its():
        return f"{rng.choice(('now', 'then', 'and now'))} to its {rng.choice(SIDES)}"

    def m_rel():
        return f"move it {rng.choice(REL)} the {rng.choice(colours)} block"

    def m_full():
        a, b = rng.sample(list(colours), 2)
        return f"{rng.choice(('move', 'put', 'slide'))} the {a} block {rng.choice(REL)} the {b} block"

    def m_steps():
        return f"move it {rng.choice(NUMBER_WORDS)} blocks {rng.choice(DIRS)}"

    def m_now_steps():
        return f"now {rng.choice(NUMBER_WORDS)} blocks {rng.choice(DIRS)}"

    def m_done():
        return rng.choice(("done", "i'm done", "that's it", "finished"))

    # held-out only
    def m_then_put():
        return f"then put it {rng.choice(REL)} the {rng.choice(colours)} one"

    def m_side_of():
        return f"now move it to the {rng.choice(SIDES)} of the {rng.choice(colours)} block"

    base = [m_its, m_its, m_rel, m_full, m_steps, m_now_steps, m_done]
    return base + [m_then_put, m_side_of] if heldout else base


ANSWERS_COMMON = ("yes", "no", "yeah", "nope", "i don't know", "that's enough questions", "yes it does", "no it doesn't",
                  "not really", "sure")
ANSWERS_TUNING = ("yep", "correct", "that's right", "i think so", "of course", "no it isn't", "never", "not always",
                  "i'm not sure", "maybe", "no it moves closer", "no it goes the other way", "yes it is", "no that's wrong",
                  "skip", "it depends", "show me again", "stop", "that's enough", "sometimes", "absolutely",
                  "i don't think so", "no it stays where it is", "yes always")
ANSWERS_HELDOUT = ("yes it is", "yeah it does", "no it does not", "definitely", "right", "that's correct", "i guess so",
                   "nah", "no not at all", "no that's not right", "not at all", "sometimes", "it depends", "skip",
                   "skip this one", "no idea", "i'm not sure", "no it goes the other way", "no it moves away",
                   "no it should go around", "no it moves the other way round", "that's enough", "no more questions",
                   "show me again", "what do you know", "stop", "no that's wrong", "yes of course", "i think so",
                   "not sure", "probably", "no it goes clockwise", "yes but slowly", "hmm no", "well yes")


WHICH_PARTS = (
    ("the green block is always stationary", "the red block is always moving",
     "the red block is always about the same distance from the green block",
     "the red block always moves in the same direction relative to the green block"),
    ("the green block is always stationary", "the red block is always about the same distance from the green block",
     "the red block always moves in the same direction relative to the green block",
     "the red block is always within 3 blocks of the green block"),
    ("the green block is always stationary", "the red block is always moving",
     "the red block stays on the same side of the green block the whole time",
     "the red block never gets closer to the green block"),
    ("the red block always moves in one direction", "the green block is stationary at the end",
     "the red block ends up on a different side of the green block than it started"),
)
"""Lists of parts as the agent says them after a grouped question answered no (its statements for
real demonstrations of around, away and past, the first the paper's four)."""
WHICH_COMMON = ("the second", "the first", "all of them", "none", "i don't know", "three")
WHICH_TUNING = ("two and three", "the first one", "number three", "the third one", "one", "the first and the second",
                "none of them", "the last one", "the second and the fourth", "the distance one", "number four",
                "the fourth", "everything", "no idea", "the third is wrong")
WHICH_HELDOUT = ("the second one", "number two", "one and three", "the first and the third", "two", "the last one",
                 "the third", "none of them", "the one about the direction", "the fourth one", "three and four",
                 "the stationary one", "part two", "the second and the third", "all of them are wrong")
"""What a person says to "Which part is wrong? 1: ..., 2: ...": by number, order or words."""


SLOT_PATHS = ("around", "past", "along", "toward", "behind", "across", "through", "over", "under", "below", "beside",
              "between")
SLOT_COLOURS = ("red", "green", "blue", "yellow", "orange", "purple")


def slot_texts(part: str) -> list[Text]:
    """One-word answers to "Sorry, I keep mishearing one word: ... Did you say around, along or past?"
    (nlu.slot): each path word and block colour, with 2-4 words offered: the word, those the
    recognizer is known to hear for it or it for (nlu.heard_as), the rest of its class drawn
    (seeded per part)."""
    from nlu.heard_as import HEARD_AS

    rng = random.Random(f"slot:{part}")
    out = []
    for word in SLOT_PATHS + SLOT_COLOURS:
        pool = SLOT_PATHS if word in SLOT_PATHS else SLOT_COLOURS
        near = [h[0] for h, said in HEARD_AS.items() if len(h) == 1 and h[0] in pool and (word,) in said]
        near += [x[0] for x in HEARD_AS.get((word,), ()) if len(x) == 1 and x[0] in pool]
        n = rng.choice((2, 3, 4))
        others = [w for w in pool if w != word and w not in near]
        words = ([word] + list(dict.fromkeys(near)) + rng.sample(others, n))[:n]
        rng.shuffle(words)
        out.append(Text("slot", word, "slot", tuple(words)))
    return out


def which_texts(part: str) -> list[Text]:
    """The which-part answers of one part, each with a list of parts it names something in."""
    from nlu.meaning import meaning, read_parts

    out = []
    for k, text in enumerate(WHICH_COMMON + (WHICH_HELDOUT if part == "heldout" else WHICH_TUNING)):
        for j in range(len(WHICH_PARTS)):
            parts = WHICH_PARTS[(k + j) % len(WHICH_PARTS)]
            if meaning(read_parts(text, parts)) != ("unknown",) or text in ("i don't know", "no idea"):
                out.append(Text("which", text, "which", parts))
                break
    return out


HELDOUT_POOL = (300, 200)
"""How many request and move texts the held-out part draws from (its texts are the first ones)."""


def corpus(part: str, *, n_requests: int, n_moves: int, seed: int = 0) -> list[Text]:
    """The sentences of one part. Requests and moves of the two parts never share a text: the
    held-out part takes its own sentences first, the tuning part leaves out every one of them."""
    held_pool = _generate("heldout", random.Random(f"corpus:heldout:{seed}"), HELDOUT_POOL[0], HELDOUT_POOL[1])
    if part == "heldout":
        pool = held_pool
    else:
        taken = {t.text for t in held_pool}
        pool = [t for t in _generate("tuning", random.Random(f"corpus:tuning:{seed}"), 4 * n_requests, 4 * n_moves)
                if t.text not in taken]
    requests = [t for t in pool if t.kind == "request"][:n_requests]
    moves = [t for t in pool if t.kind == "move"][:n_moves]
    held = part == "heldout"
    answers = [Text("answer", a, "yes_no") for a in ANSWERS_COMMON + (ANSWERS_HELDOUT if held else ANSWERS_TUNING)]
    return requests + answers + moves


def _generate(part: str, rng: random.Random, n_requests: int, n_moves: int) -> list[Text]:
    held = part == "heldout"
    seen: dict[str, Text] = {}
    req_t = _request_templates(rng, SCENE_COLOURS, held)
    absent_t = _request_templates(rng, SCENE_COLOURS[:3] + ABSENT_COLOURS, held)[:2]
    mov_t = _move_templates(rng, SCENE_COLOURS, held)
    tries = 0
    while sum(t.kind == "request" for t in seen.values()) < n_requests and tries < 50 * n_requests:
        tries += 1
        make = rng.choice(absent_t) if held and rng.random() < 0.06 else rng.choice(req_t)
        text = make()
        seen.setdefault(text, Text("request", text, "utterance"))
    tries = 0
    while sum(t.kind == "move" for t in seen.values()) < n_moves and tries < 50 * n_moves:
        tries += 1
        text = rng.choice(mov_t)()
        seen.setdefault(text, Text("move", text, "demonstration"))
    return list(seen.values())


# ------------------------------------------------------------------------------------------
# The manifest.


@dataclass(frozen=True, slots=True)
class Item:
    """One utterance of the wide corpus."""

    file: str
    """WAV file name, relative to the manifest's folder."""
    text: str
    kind: str
    expects: str
    part: str
    family: str
    voice: str
    """Voice.label."""
    condition: str
    parts: tuple[str, ...] = ()
    """Of a 'which' answer: the parts of the question (Text.parts)."""

    def to_json(self) -> dict:
        doc = asdict(self)
        if not self.parts:
            del doc["parts"]
        return doc


def plan(parts: Iterable[str] = ("tuning", "heldout"), *, quick: bool = False,
         family_names: Sequence[str] | None = None) -> list[tuple[Item, Voice]]:
    """Every utterance to make: each text of a part by each family, voice settings and conditions cycling."""
    fams = tuple(family_names) if family_names else families()
    items: list[tuple[Item, Voice]] = []
    for part in parts:
        n_req, n_mov = (40, 27) if part == "heldout" else (24, 16)
        texts = corpus(part, n_requests=n_req, n_moves=n_mov)
        if quick:
            texts = ([t for t in texts if t.kind == "request"][:12] + [t for t in texts if t.kind == "answer"][:8]
                     + [t for t in texts if t.kind == "move"][:6])
        conds = list(CONDITIONS)
        for fi, fam in enumerate(fams):
            vs = voices(part, fam)
            rng = random.Random(f"assign:{part}:{fam}")
            order = list(range(len(texts)))
            rng.shuffle(order)
            which = which_texts(part)[:4 if quick else None]  # assigned apart: the other texts keep their voices
            rng_which = random.Random(f"assign-which:{part}:{fam}")
            which_order = list(range(len(which)))
            rng_which.shuffle(which_order)
            slots = slot_texts(part)[:4 if quick else None]  # likewise, after them
            slot_order = list(range(len(slots)))
            random.Random(f"assign-slot:{part}:{fam}").shuffle(slot_order)
            for k, (ti, t) in enumerate([(ti, texts[ti]) for ti in order] + [(wi, which[wi]) for wi in which_order]
                                        + [(si, slots[si]) for si in slot_order]):
                v = vs[k % len(vs)]
                cond = conds[(k + 3 * fi) % len(conds)]
                slug = re.sub(r"[^a-z0-9]+", "_", t.text)[:40].strip("_")
                name = f"{part}/{fam}/{t.kind}-{ti:03d}-{slug}-{cond.replace('+', '_')}.wav"
                items.append((Item(name, t.text, t.kind, t.expects, part, fam, v.label, cond, tuple(t.parts)), v))
    return items


def make(out: Path, items: Sequence[tuple[Item, Voice]], *, log: bool = True) -> Path:
    """Write the missing WAVs and the manifest (out/manifest.jsonl); returns the manifest's path."""
    out = Path(out)
    for n, (item, voice) in enumerate(items):
        dst = out / item.file
        if dst.exists():
            continue
        dst.parent.mkdir(parents=True, exist_ok=True)
        raw = dst.with_suffix(".speech.wav")
        speak(item.text, raw, voice)
        apply_condition(raw, dst, item.condition, seed=_stable(item.file))
        raw.unlink()
        if log and n % 100 == 0:
            print(f"speechgen: {n}/{len(items)} {item.file}", file=sys.stderr, flush=True)
    manifest = out / "manifest.jsonl"
    manifest.write_text("".join(json.dumps(i.to_json()) + "\n" for i, _ in items), encoding="utf-8")
    return manifest


def read_manifest(path: Path) -> list[Item]:
    """The items of a manifest written by `make`."""
    docs = [json.loads(line) for line in Path(path).read_text(encoding="utf-8").splitlines() if line.strip()]
    return [Item(**{**doc, "parts": tuple(doc.get("parts", ()))}) for doc in docs]


# ------------------------------------------------------------------------------------------
# Whole spoken lessons (bench/asr.py, tests/test_spoken_lessons.py).


LESSON_REQUEST = "move the red block around the green block"
LESSON_WORD = "around"
"""The action the spoken lessons teach (LESSON_REQUEST's path word)."""
LESSON_REQUESTS_AGAIN = ("can you move the red block around the green block", "move the red one around the green one")
"""How the person says the request again when asked to (the same words again would be the same audio)."""
YES_FORMS = ("yes", "yeah", "yes it does", "yep", "sure", "correct")
NO_FORMS = ("no", "nope", "no it doesn't", "not really", "no it isn't", "never")
LESSON_NOISE = ("pink15", "babble15", "brown15", "white20", "hall+pink15", "pink10")


def lesson_voices(n: int) -> list[tuple[Voice, str]]:
    """n held-out voice settings, each with a noise condition: one per family first, then more variants."""
    fams = families()
    out = []
    k = 0
    while len(out) < n:
        fam = fams[k % len(fams)]
        vs = voices("heldout", fam)
        out.append((vs[(k // len(fams)) % len(vs)], LESSON_NOISE[k % len(LESSON_NOISE)]))
        k += 1
    return out


def lesson_wavs(out: Path, voice: Voice, condition: str) -> dict[str, Path]:
    """The turns of a spoken lesson by one voice in one condition (made once, kept in `out`):
    "request", yes0.. / no0.. in the forms people use, "unknown" (i don't know) and "cancel"."""
    texts = {"request": LESSON_REQUEST, **{f"request{i + 2}": t for i, t in enumerate(LESSON_REQUESTS_AGAIN)},
             **{f"yes{i}": t for i, t in enumerate(YES_FORMS)},
             **{f"no{i}": t for i, t in enumerate(NO_FORMS)}, "unknown": "i don't know", "cancel": "cancel"}
    return {key: lesson_wav(out, voice, condition, text, key) for key, text in texts.items()}


def lesson_wav(out: Path, voice: Voice, condition: str, text: str, key: str | None = None) -> Path:
    """One turn of a spoken lesson by `voice` in `condition` (made once, kept in `out`)."""
    d = Path(out) / f"{voice.label}-{condition.replace('+', '_')}"
    d.mkdir(parents=True, exist_ok=True)
    dst = d / f"{key or re.sub('[^a-z0-9]+', '_', text.lower()).strip('_')}.wav"
    if not dst.exists():
        raw = dst.with_suffix(".speech.wav")
        speak(text, raw, voice)
        apply_condition(raw, dst, condition, seed=_stable(dst.name + voice.label))
        raw.unlink()
    return dst


_PARSER = None

CORRECTION_FORMS = ("no i said {}", "no {}", "i said {}")
"""How a person puts a misheard request right, in turn."""


def request_meaning(text: str) -> tuple:
    """What the agent would do with `text` said as a request (nlu.meaning.meaning of its parse; one
    spaCy parser for the whole run, opened on first use)."""
    global _PARSER
    from nlu.meaning import meaning
    from nlu.parse import Parser

    if _PARSER is None:
        _PARSER = Parser().__enter__()
    return meaning(_PARSER.parse(text, "utterance"))


def correction_of(heard: str, meant: str) -> str | None:
    """What a person restates when the agent heard `heard` for the request `meant`: the path with
    its landmark ("around the green block") when only those are wrong, the block moved ("the red
    block") when only it is; None when more is wrong (the person says no, and the request again)."""
    h, m = request_meaning(heard), request_meaning(meant)
    words = meant.split()
    path = next(i for i, w in enumerate(words) if w == LESSON_WORD)
    if h[0] != "request" or h[7] != m[7] or h[8] or h[6] != m[6]:
        return None
    wrong = {k for k in (2, 3, 4, 5) if h[k] != m[k]}  # concept, theme, landmark, path (nlu.meaning.meaning)
    if wrong and wrong <= {4, 5, 2}:
        return " ".join(words[path:])
    if wrong == {3}:
        return " ".join(words[1:path])
    return None


def slot_answer(question: str, frame: str | None, meant: str = LESSON_REQUEST) -> str:
    """What a person answers to "Sorry, I keep mishearing one word: move the red block ... the green
    block. Did you say along, below or around?" (or "Please say just one word: along, below or
    around."; `frame`: the "move the red block ... the green block" of the question before): the
    word offered that, put in the blank, says what they meant in that place; "none of those" when
    none does."""
    m = re.search(r"Did you say (.*?)\?$", question.strip()) or re.search(r"one word: (.*?)\.$", question.strip())
    if m is None or frame is None:
        return "none of those"
    words = [w.strip() for w in re.split(r", | or ", m.group(1)) if w.strip()]
    want = request_meaning(meant)
    fills = {w: request_meaning(frame.replace("...", w)) for w in words}
    # the place asked about: the part of the meaning (theme, landmark, path) the offered words change
    fields = [k for k in (3, 4, 5) if len({f[k] if f[0] == "request" else None for f in fills.values()}) > 1] or [5]
    for w, f in fills.items():
        if f[0] == "request" and all(f[k] == want[k] for k in fields):
            return w
    return "none of those"


def spoken_lesson(talk, performer, wavs: dict, demo, teacher, check, max_turns: int = 60, say=None) -> dict:
    """One whole lesson by voice through the running agent (agent.commands.talk.SpokenDialogue):
    the spoken request (its "Did you say ...?" answered by whether the words are the request's; said
    again in other words, up to three times in all, when the agent asks to say it again or did not
    understand it; "Which block do you mean, the red one or ...?" answered "the red one" when one
    block of the request is among those offered, else by saying the request again; asked to show
    another action than the request's, "cancel" and the request again),
    the demonstration, every question answered truthfully by `teacher` (agent.teacher.reply) with
    the voice's yes and no forms in turn, "Which part is wrong?" with the wrong parts by their
    order ("the second and the fourth", spoken by the same voice: `say(text)` -> its WAV), a "Did
    you say ...?" on an answer: yes when the heard words mean what was meant, until the agent
    performs; `check(execution)` judges the performance.
    A row: answers, which (of them which-part answers), which_block (which-block questions answered),
    confirms, repeats, performed, checked, why, reply_s (per spoken turn)."""
    from agent.bus.messages import Act, Expects
    from agent.commands.talk import TurnLog
    from nlu.answers import interpret_answer
    from nlu.audio import load_pcm16k
    from nlu.grammar import CARDINALS
    from nlu.meaning import meaning, read_parts

    row = dict(answers=0, which=0, which_block=0, confirms=0, repeats=0, corrections=0, slots=0, performed=False,
               checked=False, why="", reply_s=[])
    if performer is not None:
        performer.last = None

    def say_wav(path):
        log = TurnLog(str(path))
        talk.say_pcm(load_pcm16k(path), log)
        row["reply_s"].append(log.reply_s)
        return log.turns

    def kind_of(question) -> str:
        return getattr(question, "kind", None) or (question.get("kind", "pattern") if isinstance(question, dict)
                                                   else "pattern")

    said_yes_no = {"yes": 0, "no": 0}

    def confirm_wav(text: str, yes: bool) -> Path:
        """The answer to "Did you say: X?": yes or no in its plainest form; asked again ("Please
        just say yes or no"), a person says it again, and not always in the same words."""
        key = "yes" if yes else "no"
        forms = YES_FORMS if yes else NO_FORMS
        n = said_yes_no[key] if "just say yes or no" in text.lower() else 0
        said_yes_no[key] += 1
        return wavs[f"{key}{n % len(forms)}"]

    def asked_about(text: str) -> str:
        m = re.search(r"Did you say: (.*?)\?(?: |$)", text)
        return m.group(1) if m else text.split(":", 1)[-1].strip(" ?")

    def named_in(question: str) -> list[str]:
        """The colours of the request's blocks among those a "Which block do you mean ...?" offers."""
        meant = [w for w in LESSON_REQUEST.split() if w in SCENE_COLOURS]
        return [c for c in meant if re.search(rf"\bthe {c} one\b", question.lower())]

    def understood(turns) -> bool:
        return bool(turns) and f"what {LESSON_WORD} means" in turns[-1].text.lower()

    turns = say_wav(wavs["request"])
    tries, block = 1, None  # block: the colour said to "Which block do you mean?"
    frame = None  # the request with the blank of the agent's last "I keep mishearing one word: ..."
    while turns and not understood(turns) and row["confirms"] + tries < 8:
        last = turns[-1]
        m = re.search(r"mishearing one word: (.*?)\. Did you say", last.text)
        if m is not None:
            frame = m.group(1)
        if say is not None and row["slots"] < 6 and (m is not None or "say just one word" in last.text.lower()):
            # "Did you say along, below or around?": the one word, as a person answers it
            row["slots"] += 1
            turns = say_wav(say(slot_answer(last.text, frame)))
        elif "show me" in last.text.lower() and say is not None and row["corrections"] < 4:
            # asked to show another action ("Can you show me what along means?"): no, and what was said
            words = LESSON_REQUEST.split()
            fix = " ".join(words[words.index(LESSON_WORD):])
            turns = say_wav(say(CORRECTION_FORMS[row["corrections"] % len(CORRECTION_FORMS)].format(fix)))
            row["corrections"] += 1
        elif "show me" in last.text.lower():  # asked to show another action: "cancel", then the request again
            if tries >= 3:
                break
            turns = say_wav(wavs["cancel"])
            while turns and turns[-1].expects == Expects.YES_NO and not turns[-1].question \
                    and row["confirms"] < 12:  # "Did you say: cancel?"
                row["confirms"] += 1
                turns = say_wav(confirm_wav(turns[-1].text, "cancel" in asked_about(turns[-1].text)))
            tries += 1
            row["repeats"] += 1
            turns = say_wav(wavs[f"request{tries}"])
        elif last.expects == Expects.YES_NO and not last.question:  # "Did you say: ...?"
            heard = asked_about(last.text)
            row["confirms"] += 1
            # yes when the words mean what was meant, as a person answers ("the red block around the
            # green block" for "move the red block around the green block"), else no
            meant_it = request_meaning(heard) == request_meaning(LESSON_REQUEST) or (
                block is not None and [w for w in heard.split() if w in SCENE_COLOURS] == [block])
            fix = correction_of(heard, LESSON_REQUEST) if say is not None else None
            if meant_it or fix is None or "just say yes or no" in last.text.lower():
                turns = say_wav(confirm_wav(last.text, meant_it))
            else:  # no, and what was wrong, as a person puts it right: "no, I said around the green block"
                turns = say_wav(say(CORRECTION_FORMS[row["corrections"] % len(CORRECTION_FORMS)].format(fix)))
                row["corrections"] += 1
        elif last.text.lower().startswith("which") and say is not None and len(named_in(last.text)) == 1 \
                and row["repeats"] + row["which_block"] < 4:
            # "Which block do you mean, the red one, the blue one ...?": the block the person meant, by name
            row["which_block"] += 1
            block = named_in(last.text)[0]
            turns = say_wav(say(f"the {block} one"))
        elif tries < 3 and ("again" in last.text.lower() or "did not" in last.text.lower()
                            or last.text.lower().startswith("which")
                            or "don't" in last.text.lower()):
            tries += 1  # asked to say it again, or misunderstood: a person says the request again, in other words
            row["repeats"] += 1
            turns = say_wav(wavs[f"request{tries}"])
        else:
            break
    if not understood(turns):  # not understood, or understood as another action
        row["why"] = f"request: {[t.text for t in turns][-1:]}"
        return row
    log = TurnLog("demo")
    talk.show(demo, log)
    turns = log.turns
    meant, parts, n_yes, n_no = None, (), 0, 0
    while turns and (turns[-1].expects == Expects.YES_NO
                     or (turns[-1].question is not None and kind_of(turns[-1].question) == "which")
                     or (meant is not None and "again" in turns[-1].text.lower())):
        question = turns[-1].question
        if question is not None and kind_of(question) == "which" and say is not None:
            parts = tuple(question.parts if not isinstance(question, dict) else question["parts"])
            meant = ("parts", teacher.reply(question).lower().strip(" ."))  # "the second and the fourth"
            path = say(meant[1])
            row["answers"] += 1
            row["which"] += 1
        elif question is not None and kind_of(question) == "which":
            meant, path = ("answer", "unknown"), wavs["unknown"]  # "I don't know": the agent asks part by part
            row["answers"] += 1
        elif question is not None:
            if teacher.reply(question) == "Yes.":
                meant, key, n_yes = ("answer", "yes"), f"yes{n_yes % len(YES_FORMS)}", n_yes + 1
            else:
                meant, key, n_no = ("answer", "no"), f"no{n_no % len(NO_FORMS)}", n_no + 1
            path = wavs[key]
            row["answers"] += 1
        elif meant is not None and "again" in turns[-1].text.lower():  # not caught, or heard the same twice
            if meant[0] == "parts" and say is not None:  # the same parts, the other way: "number two and number four"
                wrong = sorted(read_parts(meant[1], parts).wrong or ())
                other = " and ".join(f"number {CARDINALS[k]}" for k in wrong) if wrong else meant[1]
                meant = ("parts", other if meant[1] != other else " and ".join(CARDINALS[k] for k in wrong))
                path = say(meant[1])
            elif meant[1] == "yes":
                path, n_yes = wavs[f"yes{n_yes % len(YES_FORMS)}"], n_yes + 1
            elif meant[1] == "no":
                path, n_no = wavs[f"no{n_no % len(NO_FORMS)}"], n_no + 1
            else:
                path = wavs["unknown"]
            row["repeats"] += 1
        elif meant is not None:  # "Did you say: nope?": yes when the words mean what was meant
            heard = asked_about(turns[-1].text)
            if meant[0] == "parts":
                same = meaning(read_parts(heard, parts)) == meaning(read_parts(meant[1], parts))
            else:
                same = interpret_answer(heard).kind == meant[1]
            path = confirm_wav(turns[-1].text, same)
            row["confirms"] += 1
        else:
            break
        turns = say_wav(path)
        if row["answers"] + row["confirms"] > max_turns:
            row["why"] = f"more than {max_turns} turns"
            break
    row["performed"] = any(t.act == Act.PERFORM_DONE for t in turns or [])
    result = getattr(performer, "last", None)
    if result is not None and result.execution is not None:
        row["checked"] = bool(check(result.execution))
    elif not row["why"]:
        row["why"] = f"no performance: {[t.text for t in turns or []][-1:]}"
    return row


def iter_parts(arg: str) -> Iterator[str]:
    yield from (("tuning", "heldout") if arg == "all" else (arg,))


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="write the wide test-speech corpus (WAVs + manifest.jsonl)")
    ap.add_argument("--out", type=Path, required=True, help="folder for the WAVs and manifest.jsonl")
    ap.add_argument("--part", choices=("tuning", "heldout", "all"), default="all")
    ap.add_argument("--quick", action="store_true", help="a few texts per family: a smoke run")
    ap.add_argument("--families", help="comma-separated families (default: piper and every English espeak-ng voice)")
    args = ap.parse_args(argv)
    fams = args.families.split(",") if args.families else None
    items = plan(iter_parts(args.part), quick=args.quick, family_names=fams)
    manifest = make(args.out, items)
    print(f"{len(items)} utterances; manifest {manifest}")
    return 0


if __name__ == "__main__":
    sys.exit(main())


def heard_in(listener, pcm: bytes):
    """The one nlu.listen.Heard a Listener gives for an utterance (16 kHz PCM) fed as a microphone
    would: 0.15 s of silence before, 0.5 s after, in 0.1 s chunks."""
    from nlu.listen import Heard

    events = []
    chunk = bytes(2 * 4800) + pcm + bytes(2 * 16000)
    for i in range(0, len(chunk), 3200):
        events += listener.push(chunk[i:i + 3200])
    events += listener.flush()
    [heard] = [e for e in events if isinstance(e, Heard)]
    return heard
