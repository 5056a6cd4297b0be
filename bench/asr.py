"""Benchmark of speech recognition on the agent's domain (synthesized speech).

Synthesizes requests ("move the red block around the green block", ...) and answers
("yes", "nope", "I don't know", ...) with several voices, speeds and with/without pink
noise, then decodes each one as the dialogue would: streamed in 100 ms chunks, requests
with the open model, answers with the yes/no grammar. Prints word error rates (requests
and answers apart, per voice too), the real-time factor, the time from the end of the
audio to the transcript (finish() after the last chunk), and peak RSS of the parent and
the Vosk child. Requests are also decoded with a domain word grammar built from the
request vocabulary, to show what that would buy.

    .venv/bin/python bench/asr.py [--out DIR] [--quick]
"""

from __future__ import annotations

import argparse
import itertools
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

import speechgen  # noqa: E402  (tests/speechgen.py, the test-only synthesizer)

from nlu.asr import UNK, YES_NO_GRAMMAR, Recognizer  # noqa: E402
from nlu.audio import load_pcm16k  # noqa: E402

REQUESTS = [
    "move the red block around the green block",
    "slide the blue block toward the yellow block",
    "push the green block away from the red one",
    "move the yellow block next to the blue block",
    "slide the red block around the blue one",
    "push the blue block toward the green block",
]
ANSWERS = ["yes", "no", "yeah", "nope", "i don't know", "that's enough questions"]
VOICES = [
    speechgen.Voice("piper", 0.85), speechgen.Voice("piper", 1.0), speechgen.Voice("piper", 1.25),
    speechgen.Voice("espeak:en-us", 1.0), speechgen.Voice("espeak:en-us", 1.3),
    speechgen.Voice("espeak:en-gb", 1.0), speechgen.Voice("espeak:en-us+f3", 1.0),
]
NOISE_LEVELS = [None, 0.05]
CHUNK = 3200  # 100 ms of 16 kHz s16, as on the bus


def word_errors(ref: str, hyp: str) -> tuple[int, int]:
    """(Levenshtein distance over words, number of reference words)."""
    r, h = ref.lower().split(), hyp.lower().split()
    prev = list(range(len(h) + 1))
    for i, rw in enumerate(r, 1):
        cur = [i] + [0] * len(h)
        for j, hw in enumerate(h, 1):
            cur[j] = min(prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (rw != hw))
        prev = cur
    return prev[-1], len(r)


def wer(rows) -> float:
    errs = sum(e for e, _ in rows)
    n = sum(n for _, n in rows)
    return errs / n if n else 0.0


def child_peak_rss_kib(pid: int | None) -> int:
    if pid is None:
        return 0
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def stream(rec: Recognizer, pcm: bytes, grammar) -> tuple[str, float, float]:
    """Decode as the dialogue would; returns (text, processing s, end-of-audio-to-transcript s)."""
    t0 = time.perf_counter()
    rec.start(grammar)
    for i in range(0, len(pcm), CHUNK):
        rec.feed(pcm[i:i + CHUNK])
    t1 = time.perf_counter()
    text = rec.finish().text
    t2 = time.perf_counter()
    return text, t2 - t0, t2 - t1


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, help="keep the synthesized WAVs here (default: a temp dir)")
    ap.add_argument("--quick", action="store_true", help="2 voices, no noise: a smoke run")
    args = ap.parse_args(argv)
    voices = VOICES[:2] if args.quick else VOICES
    noises = [None] if args.quick else NOISE_LEVELS
    out = args.out or Path(tempfile.mkdtemp(prefix="showme-bench-asr-"))
    out.mkdir(parents=True, exist_ok=True)

    t0 = time.perf_counter()
    items = []
    for (vi, voice), noise in itertools.product(enumerate(voices), noises):
        for kind, texts in (("request", REQUESTS), ("answer", ANSWERS)):
            for ti, text in enumerate(texts):
                path = out / f"{kind}{ti}-{voice.label}-n{noise or 0}.wav"
                if not path.exists():
                    speechgen.utterance(text, path, voice, noise=noise)
                items.append((kind, text, voice, noise, path))
    print(f"synthesized {len(items)} utterances in {time.perf_counter() - t0:.1f} s into {out}")

    domain_grammar = sorted({w for t in REQUESTS for w in t.split()}) + [UNK]
    rows = []
    with Recognizer() as rec:
        print(f"model {rec.model_dir} loaded in {rec.load_s:.2f} s (child pid {rec.child_pid})")
        for kind, text, voice, noise, path in items:
            pcm = load_pcm16k(path)
            audio_s = len(pcm) / 2 / 16000
            grammar = YES_NO_GRAMMAR if kind == "answer" else None
            hyp, proc_s, latency_s = stream(rec, pcm, grammar)
            row = dict(kind=kind, text=text, voice=voice.label, engine=voice.name.split(":")[0],
                       noise=bool(noise), hyp=hyp, err=word_errors(text, hyp), audio_s=audio_s,
                       proc_s=proc_s, latency_s=latency_s)
            if kind == "request":
                t1 = time.perf_counter()
                dom = rec.transcribe(pcm, domain_grammar).text
                row["dom_err"] = word_errors(text, dom)
                row["dom_proc_s"] = time.perf_counter() - t1
                # Two-pass policy: the domain grammar first; the open model only when it heard [unk].
                row["fallback"] = UNK in dom.split()
                row["hyb_err"] = row["err"] if row["fallback"] else row["dom_err"]
                row["hyb_proc_s"] = row["dom_proc_s"] + (proc_s if row["fallback"] else 0.0)
            rows.append(row)
        child_kib = child_peak_rss_kib(rec.child_pid)
    self_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    children_kib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss

    req = [r for r in rows if r["kind"] == "request"]
    ans = [r for r in rows if r["kind"] == "answer"]
    print(f"\n{len(rows)} utterances ({len(req)} requests, {len(ans)} answers), "
          f"{len(voices)} voices x {len(noises)} noise levels, {sum(r['audio_s'] for r in rows):.0f} s of audio")
    print("\nWER                       all    piper  espeak  clean  noisy")
    for name, sub, key in (("requests, open model", req, "err"), ("requests, domain grammar", req, "dom_err"),
                           ("requests, domain+fallback", req, "hyb_err"),
                           ("answers, yes/no grammar", ans, "err")):
        cells = [wer([r[key] for r in sub])]
        cells += [wer([r[key] for r in sub if r["engine"] == e]) for e in ("piper", "espeak")]
        cells += [wer([r[key] for r in sub if r["noise"] == n]) for n in (False, True)]
        print(f"{name:25} " + "  ".join(f"{100 * c:5.1f}%" for c in cells))
    print("\nper voice (requests open / requests domain / answers):")
    for v in dict.fromkeys(r["voice"] for r in rows):
        rr = [r for r in req if r["voice"] == v]
        aa = [r for r in ans if r["voice"] == v]
        print(f"  {v:22} {100 * wer([r['err'] for r in rr]):5.1f}%  {100 * wer([r['dom_err'] for r in rr]):5.1f}%"
              f"  {100 * wer([r['err'] for r in aa]):5.1f}%")
    rtf_stream = sum(r["proc_s"] for r in rows) / sum(r["audio_s"] for r in rows)
    rtf_req = sum(r["proc_s"] for r in req) / sum(r["audio_s"] for r in req)
    rtf_ans = sum(r["proc_s"] for r in ans) / sum(r["audio_s"] for r in ans)
    rtf_dom = sum(r["dom_proc_s"] for r in req) / sum(r["audio_s"] for r in req)
    rtf_hyb = sum(r["hyb_proc_s"] for r in req) / sum(r["audio_s"] for r in req)
    n_fb = sum(r["fallback"] for r in req)
    lat = sorted(r["latency_s"] for r in rows)
    print(f"\nreal-time factor (streamed, 100 ms chunks): all {rtf_stream:.3f}, requests {rtf_req:.3f}, "
          f"answers {rtf_ans:.3f}; requests with domain grammar (whole) {rtf_dom:.3f}, "
          f"domain+fallback {rtf_hyb:.3f} ({n_fb}/{len(req)} fell back to the open model)")
    print(f"end of audio -> transcript: median {1000 * statistics.median(lat):.0f} ms, "
          f"p90 {1000 * lat[int(0.9 * (len(lat) - 1))]:.0f} ms, max {1000 * lat[-1]:.0f} ms")
    print(f"peak RSS: parent {self_kib / 1024:.0f} MiB, Vosk child {child_kib / 1024:.0f} MiB, "
          f"largest waited child {children_kib / 1024:.0f} MiB; parent + Vosk child {(self_kib + child_kib) / 1024:.0f} MiB")
    bad = [r for r in rows if r["err"][0]]
    print(f"\n{len(bad)} utterances with errors (open/yes-no mode), first 15:")
    for r in bad[:15]:
        print(f"  {r['voice']:22} noise={int(r['noise'])} {r['text']!r} -> {r['hyp']!r}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
