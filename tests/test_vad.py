"""nlu.vad: energy-based end-of-utterance detection."""

from __future__ import annotations

import numpy as np
import pytest

from nlu.audio import load_pcm16k
from nlu.vad import Endpointer, VadConfig, VadEventKind, segment

RATE = 16000


def _pcm(parts, rng):
    """Concatenate ('sil'|'tone', seconds) parts with low noise -> s16le bytes."""
    chunks = []
    for kind, seconds in parts:
        n = int(seconds * RATE)
        x = rng.normal(0.0, 0.002, n)
        if kind == "tone":
            x += 0.3 * np.sin(2 * np.pi * 300.0 * np.arange(n) / RATE)
        chunks.append(x)
    return (np.concatenate(chunks) * 32767).astype("<i2").tobytes()


@pytest.mark.parametrize("gap_s, n_expected", [(0.3, 1), (1.0, 2)])
def test_vad_short_pause_continues_long_pause_ends(gap_s, n_expected):
    rng = np.random.default_rng(0)
    pcm = _pcm([("sil", 0.5), ("tone", 0.6), ("sil", gap_s), ("tone", 0.6), ("sil", 1.0)], rng)
    segs = segment(pcm)
    assert len(segs) == n_expected
    assert abs(segs[0][0] - 0.5 * RATE) < 0.05 * RATE


def test_vad_end_comes_after_600ms_of_silence_in_chunks():
    rng = np.random.default_rng(1)
    pcm = _pcm([("sil", 0.5), ("tone", 1.0), ("sil", 1.5)], rng)
    ep = Endpointer(VadConfig(end_silence_ms=600))
    fed = 0
    end_at = None
    for i in range(0, len(pcm), 3200):  # 100 ms chunks, as on the bus
        fed += len(pcm[i:i + 3200]) // 2
        for ev in ep.push(pcm[i:i + 3200]):
            if ev.kind is VadEventKind.SPEECH_END:
                end_at, end_sample = fed, ev.sample
    assert end_at is not None
    # Reported end is the end of speech; detected 600 ms (plus one chunk) later.
    assert abs(end_sample - 1.5 * RATE) < 0.05 * RATE
    assert 0.6 * RATE <= end_at - end_sample <= 0.75 * RATE


def test_vad_silence_only_has_no_utterance():
    rng = np.random.default_rng(2)
    assert segment(_pcm([("sil", 2.0)], rng)) == []


def test_vad_finds_the_synthesized_utterance(speech_wavs):
    pcm = load_pcm16k(speech_wavs["request@noisy"])
    segs = segment(pcm)
    assert len(segs) == 1
    start, end = segs[0]
    assert 0.15 * RATE < start < 0.5 * RATE
    assert end - start > 1.5 * RATE


def test_vad_odd_chunk_rejected():
    with pytest.raises(ValueError, match="even number of bytes"):
        Endpointer().push(b"\x00")
