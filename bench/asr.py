"""Benchmark of speech recognition on the agent's domain (synthesized speech).

Synthesizes requests ("move the red block around the green block", ...) and answers
("yes", "nope", "I don't know", ...) with several voices, speeds and with/without pink
noise (in a child process, so piper's memory is not the agent's), then:

1. decodes each one as the agent does (``nlu.grammar.Grammars``: requests with the domain
   grammar, answers with the yes/no grammar, the open model when the result holds
   ``[unk]``), streamed in 100 ms chunks; requests with the open model alone too, for
   reference. Prints word error rates (per voice too), the real-time factor and the time
   from the end of the audio to the transcript.
2. holds spoken dialogues with the embedded agent over zenoh on loopback
   (``agent.app.open_agent(voice=True)``: Vosk child, piper speaking every turn): per voice
   and noise level, the request, a demonstration, and the answers; the time from the end of
   each utterance's audio stream to the agent's reply turn.
3. prints the peak memory of the agent's process (parent: spaCy, zenoh, piper) and of its
   Vosk child.
4. per voice and noise level, the paper's whole lesson by voice to a performance: the spoken
   request, the real recording SlideAround:Session1:0, every question answered truthfully
   with that voice's "yes"/"no" (agent.teacher), the performance in pybullet judged by
   bench/perform.py's independent "around" checker.

Four of the ten requests are worded unlike the grammar's generated sentences (fillers, "it",
a manner, "to the left of"), so the grammar is not only tested on its own sentences.

    .venv/bin/python bench/asr.py [--out DIR] [--quick]
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import logging
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

REQUESTS = [
    "move the red block around the green block",
    "slide the blue block toward the yellow block",
    "push the green block away from the red one",
    "move the yellow block next to the blue block",
    "slide the red block around the blue one",
    "push the blue block toward the green block",
    "could you slide the red one around the blue block clockwise",
    "put the green block to the left of the yellow block",
    "please move it past the red block",
    "push the orange cube away from the purple one",
]
ANSWERS = ["yes", "no", "yeah", "nope", "i don't know", "that's enough questions"]
VOICE_SPECS = [("piper", 0.85), ("piper", 1.0), ("piper", 1.25), ("espeak:en-us", 1.0), ("espeak:en-us", 1.3),
               ("espeak:en-gb", 1.0), ("espeak:en-us+f3", 1.0)]
NOISE_LEVELS = [None, 0.05]
CHUNK = 3200  # 100 ms of 16 kHz s16, as on the bus
TARGETS = {"wer": 0.05, "rtf": 0.2, "reply_s": 0.3, "memory_mib": 1024}


def p90(values) -> float:
    """The 90th percentile (linear interpolation) of a non-empty sequence."""
    v = sorted(values)
    k = 0.9 * (len(v) - 1)
    lo = int(k)
    return v[lo] + (v[min(lo + 1, len(v) - 1)] - v[lo]) * (k - lo)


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


def vm_hwm_kib(pid: int | None) -> int:
    """Peak resident memory of a live process (VmHWM), KiB; 0 when unknown."""
    if pid is None:
        return 0
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def items_for(voices, noises, out: Path):
    """(kind, index, text, voice label, engine, noise, path) of every utterance."""
    items = []
    for (name, speed), noise in itertools.product(voices, noises):
        label = f"{name.replace(':', '-').replace('+', '_')}@{speed:g}"
        for kind, texts in (("request", REQUESTS), ("answer", ANSWERS)):
            for ti, text in enumerate(texts):
                path = out / f"{kind}{ti}-{label}-n{noise or 0}.wav"
                items.append((kind, ti, text, label, name.split(":")[0], noise, path, (name, speed)))
    return items


def synthesize(items) -> None:
    """Make the missing WAVs (run in a child process: piper's memory stays out of the agent's)."""
    import speechgen

    for kind, ti, text, label, engine, noise, path, (name, speed) in items:
        if not path.exists():
            speechgen.utterance(text, path, speechgen.Voice(name, speed), noise=noise)


def wavs_by_voice(items) -> dict[tuple, dict]:
    """(voice label, noise) -> {(kind, index): WAV path}: one speaker's utterances, for a dialogue."""
    by_voice: dict[tuple, dict] = {}
    for kind, ti, text, label, engine, noise, path, _ in items:
        by_voice.setdefault((label, noise), {})[(kind, ti)] = path
    return by_voice


def stream(rec, pcm: bytes, plan) -> tuple[str, float, float, bool]:
    """Decode as nlu.listen does: streamed with the plan's grammar, the open model on [unk].
    (text, processing s, end-of-audio-to-transcript s, fell back)."""
    from nlu.grammar import has_unk, repair

    t0 = time.perf_counter()
    rec.start(plan.grammar)
    for i in range(0, len(pcm), CHUNK):
        rec.feed(pcm[i:i + CHUNK])
    t1 = time.perf_counter()
    text = repair(rec.finish(), plan).text
    fell_back = False
    if plan.fallback_open and has_unk(text):
        text, fell_back = rec.transcribe(pcm, None).text, True
    t2 = time.perf_counter()
    return text, t2 - t0, t2 - t1, fell_back


def recognition(items) -> tuple[list[dict], int]:
    from nlu.asr import Recognizer
    from nlu.audio import load_pcm16k
    from nlu.grammar import OPEN, Grammars

    rows = []
    with Recognizer() as rec:
        grammars = Grammars(rec.missing_words)
        t0 = time.perf_counter()
        plans = {"request": grammars.for_expects("utterance"), "answer": grammars.for_expects("yes_no")}
        print(f"model {rec.model_dir} loaded in {rec.load_s:.2f} s; grammars built in "
              f"{time.perf_counter() - t0:.2f} s (domain: {len(plans['request'].grammar)} phrases)")
        for kind, ti, text, label, engine, noise, path, _ in items:
            pcm = load_pcm16k(path)
            hyp, proc_s, latency_s, fell_back = stream(rec, pcm, plans[kind])
            row = dict(kind=kind, text=text, voice=label, engine=engine, noise=bool(noise), hyp=hyp,
                       err=word_errors(text, hyp), audio_s=len(pcm) / 2 / 16000, proc_s=proc_s,
                       latency_s=latency_s, fallback=fell_back, heldout=kind == "request" and ti >= 6)
            if kind == "request":
                open_hyp, open_s, _, _ = stream(rec, pcm, OPEN)
                row.update(open_err=word_errors(text, open_hyp), open_s=open_s)
            rows.append(row)
        return rows, vm_hwm_kib(rec.child_pid)


def dialogues(items) -> tuple[list[tuple[str, float]], int, int]:
    """Spoken lessons with the embedded agent; (kind, reply s) per utterance, parent and Vosk child peak KiB."""
    import zenoh

    from agent.app import open_agent
    from agent.bus.config import free_port, loopback_config
    from agent.commands.talk import SpokenDialogue, TurnLog
    from agent.core import synthetic
    from nlu.audio import load_pcm16k

    by_voice = wavs_by_voice(items)
    replies: list[tuple[str, float]] = []
    with tempfile.TemporaryDirectory() as tmp:
        ep = f"tcp/127.0.0.1:{free_port()}"
        with open_agent(loopback_config(listen=[ep]), store_path=Path(tmp) / "concepts.db", with_sim=False,
                        perform=False, instance="bench", voice=True) as app, \
                zenoh.open(loopback_config(connect=[ep])) as session:
            for n, ((label, noise), paths) in enumerate(by_voice.items()):
                with SpokenDialogue(session, app.keys, timeout_s=60, speak=False, stream_id=f"bench{n}") as talk:
                    log = TurnLog("request")
                    talk.say_pcm(load_pcm16k(paths[("request", 0)]), log, realtime=True)
                    replies.append(("request", log.reply_s))
                    if not any("show me" in t.lower() for t in log.agent):
                        print(f"  {label} noise={noise or 0}: request not understood: {log.agent}")
                        continue
                    talk.show(synthetic.around("red", "green", clockwise=True, wobble=0.25), TurnLog("demo"))
                    for key in (("answer", 0), ("answer", 2), ("answer", 0), ("answer", 5)):
                        log = TurnLog("answer")
                        talk.say_pcm(load_pcm16k(paths[key]), log, realtime=True)
                        replies.append(("answer", log.reply_s))
                    talk.client.say("forget around")  # the next voice teaches it anew
            child = app.voice.recognizer.child_pid if getattr(app, "voice", None) is not None else None
            child_kib = vm_hwm_kib(child)
    return replies, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, child_kib


def lessons_performed(items) -> list[dict]:
    """The paper's whole lesson by voice, per voice and noise level: the spoken request, the real
    recording SlideAround:Session1:0 as the demonstration, every question answered truthfully
    with that voice's "yes" or "no" WAV (agent.teacher, from the other recordings), then the
    agent performs in pybullet; bench/perform.py's independent checker judges the performance."""
    import importlib.util

    import zenoh

    from agent import realdata
    from agent.app import open_agent
    from agent.bus.config import free_port, loopback_config
    from agent.bus.messages import Act, Expects
    from agent.commands.talk import SpokenDialogue, TurnLog
    from agent.teacher import TruthfulTeacher
    from nlu.answers import interpret_answer
    from nlu.audio import load_pcm16k

    spec = importlib.util.spec_from_file_location("bench_perform", ROOT / "bench" / "perform.py")
    checks = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(checks)
    demos = realdata.load()
    (shown,) = realdata.select(demos, "SlideAround:Session1:0")
    teacher = TruthfulTeacher.from_demos([d.demo for d in demos if d.action == shown.action and d is not shown],
                                         ("theme", "landmark"))
    by_voice = wavs_by_voice(items)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        ep = f"tcp/127.0.0.1:{free_port()}"
        with open_agent(loopback_config(listen=[ep]), store_path=Path(tmp) / "concepts.db", with_sim=False,
                        perform=True, instance="bench", voice=True, speak=False) as app, \
                zenoh.open(loopback_config(connect=[ep])) as session:
            for n, ((label, noise), paths) in enumerate(by_voice.items()):
                row = dict(voice=label, noise=bool(noise), answers=0, performed=False, checked=False, why="")
                with SpokenDialogue(session, app.keys, timeout_s=120, speak=False, stream_id=f"lesson{n}") as talk:
                    log = TurnLog("request")
                    talk.say_pcm(load_pcm16k(paths[("request", 0)]), log)
                    turns = []
                    if log.agent and "show me" in log.agent[-1].lower():
                        log = TurnLog("demo")
                        talk.show(shown.demo, log)
                        turns = log.turns
                    if not turns:
                        row["why"] = f"request heard as {[h.text for h in log.heard]}: {log.agent}"
                    meant = None  # what the last answer said, for the adapter's "Did you say ...?"
                    while turns and (turns[-1].expects == Expects.YES_NO or turns[-1].act == Act.ASK_CONFIRM):
                        if turns[-1].question and turns[-1].question.kind == "which":
                            # "which part is wrong?": "I don't know", and the agent asks part by part
                            meant, wav = None, paths[("answer", ANSWERS.index("i don't know"))]
                        elif turns[-1].question:
                            meant = "yes" if teacher.reply(turns[-1].question) == "Yes." else "no"
                            wav = paths[("answer", 0 if meant == "yes" else 1)]
                        elif meant is not None:  # "Did you say: nope?": yes when it means what was said
                            heard = turns[-1].text.split(":", 1)[-1].strip(" ?")
                            wav = paths[("answer", 0 if interpret_answer(heard).kind == meant else 1)]
                        else:
                            break
                        log = TurnLog("answer")
                        talk.say_pcm(load_pcm16k(wav), log)
                        row["answers"] += 1
                        turns = log.turns
                    result = app.performer.last
                    row["performed"] = any(t.act == Act.PERFORM_DONE for t in turns or [])
                    if result is not None and result.execution is not None:
                        ex = result.execution
                        a, b = ex.objects.index("red"), ex.objects.index("green")
                        row["checked"] = bool(checks.check_around(ex.pos, a, b, ex.block_size)
                                              and checks.landmark_still(ex.pos, a, b, ex.block_size))
                    elif not row["why"]:
                        row["why"] = f"no performance: {[t.text for t in turns or []][-1:]}"
                    talk.client.say("forget around")
                    app.performer.last = None
                rows.append(row)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, help="keep the synthesized WAVs here (default: a temp dir)")
    ap.add_argument("--quick", action="store_true", help="2 voices, no noise: a smoke run")
    ap.add_argument("--synthesize-only", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    voices = VOICE_SPECS[:2] if args.quick else VOICE_SPECS
    noises = [None] if args.quick else NOISE_LEVELS
    out = args.out or Path(tempfile.mkdtemp(prefix="showme-bench-asr-"))
    out.mkdir(parents=True, exist_ok=True)
    items = items_for(voices, noises, out)
    if args.synthesize_only:
        synthesize(items)
        return 0
    logging.basicConfig(level=logging.WARNING)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, __file__, "--out", str(out), "--synthesize-only"]
                   + (["--quick"] if args.quick else []), check=True)
    print(f"{len(items)} utterances synthesized in {time.perf_counter() - t0:.1f} s into {out}")

    rows, child_kib = recognition(items)
    req = [r for r in rows if r["kind"] == "request"]
    ans = [r for r in rows if r["kind"] == "answer"]
    print(f"\n{len(rows)} utterances ({len(req)} requests, {len(ans)} answers), "
          f"{len(voices)} voices x {len(noises)} noise levels, {sum(r['audio_s'] for r in rows):.0f} s of audio")
    print("\nWER                              all    piper  espeak  clean  noisy")
    lines = (("requests, as the agent decodes", req, "err"),
             ("  of them worded unlike the grammar", [r for r in req if r["heldout"]], "err"),
             ("requests, open model alone", req, "open_err"),
             ("answers, as the agent decodes", ans, "err"))
    for name, sub, key in lines:
        cells = [wer([r[key] for r in sub])]
        cells += [wer([r[key] for r in sub if r["engine"] == e]) for e in ("piper", "espeak")]
        cells += [wer([r[key] for r in sub if r["noise"] == n]) for n in (False, True)]
        print(f"{name:34} " + "  ".join(f"{100 * c:5.1f}%" for c in cells))
    print("\nper voice (requests as decoded / open model alone / answers):")
    for v in dict.fromkeys(r["voice"] for r in rows):
        rr = [r for r in req if r["voice"] == v]
        aa = [r for r in ans if r["voice"] == v]
        print(f"  {v:22} {100 * wer([r['err'] for r in rr]):5.1f}%  {100 * wer([r['open_err'] for r in rr]):5.1f}%"
              f"  {100 * wer([r['err'] for r in aa]):5.1f}%")

    def rtf(sub, key="proc_s"):
        return sum(r[key] for r in sub) / sum(r["audio_s"] for r in sub)

    n_fb = sum(r["fallback"] for r in rows)
    lat = sorted(r["latency_s"] for r in rows)
    print(f"\nreal-time factor as the agent decodes (streamed, 100 ms chunks): all {rtf(rows):.3f}, "
          f"requests {rtf(req):.3f}, answers {rtf(ans):.3f} ({n_fb}/{len(rows)} fell back to the open model); "
          f"requests with the open model alone {rtf(req, 'open_s'):.3f}")
    print(f"end of audio -> transcript: median {1000 * statistics.median(lat):.0f} ms, "
          f"p90 {1000 * p90(lat):.0f} ms, max {1000 * lat[-1]:.0f} ms")

    replies, parent_kib, agent_child_kib = dialogues(items)
    print(f"\nspoken dialogues with the embedded agent over zenoh: {len(replies)} utterances")
    for kind in ("request", "answer", None):
        v = sorted(s for k, s in replies if kind in (None, k))
        if v:
            print(f"  end of speech -> agent's reply, {kind or 'all'}: median {1000 * statistics.median(v):.0f} ms, "
                  f"p90 {1000 * p90(v):.0f} ms, max {1000 * v[-1]:.0f} ms")
    child_kib = max(child_kib, agent_child_kib)
    print(f"peak RSS: agent process {parent_kib / 1024:.0f} MiB (spaCy, zenoh, piper), Vosk child "
          f"{child_kib / 1024:.0f} MiB; together {(parent_kib + child_kib) / 1024:.0f} MiB")

    lessons = lessons_performed(items)
    n_ok = sum(r["checked"] for r in lessons)
    print(f"\nwhole lessons by voice (request, real demo SlideAround:Session1:0, every question answered "
          f"truthfully by voice, performed in pybullet, judged by bench/perform.py's around checker): "
          f"{n_ok}/{len(lessons)} accepted")
    for r in lessons:
        print(f"  {r['voice']:22} noise={int(r['noise'])} answers {r['answers']:2}  performed {int(r['performed'])}  "
              f"checker {'ok' if r['checked'] else 'FAILED'}  {r['why']}")

    median_reply = statistics.median(s for _, s in replies) if replies else float("inf")
    checks = [("request WER", wer([r["err"] for r in req]), TARGETS["wer"]),
              ("answer WER", wer([r["err"] for r in ans]), TARGETS["wer"]),
              ("real-time factor", rtf(rows), TARGETS["rtf"]),
              ("median reply s", median_reply, TARGETS["reply_s"]),
              ("memory MiB", (parent_kib + child_kib) / 1024, TARGETS["memory_mib"])]
    print("\ntargets: " + "; ".join(f"{n} {v:.3g} < {t:g} {'met' if v < t else 'NOT met'}" for n, v, t in checks))
    bad = [r for r in rows if r["err"][0]]
    print(f"\n{len(bad)} utterances with errors as the agent decodes:")
    for r in bad[:25]:
        print(f"  {r['voice']:22} noise={int(r['noise'])} {r['text']!r} -> {r['hyp']!r}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
