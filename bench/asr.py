"""Speech understanding on voices, accents and rooms the decoder was not tuned on (issue 10).

1. **Test audio**: tests/speechgen.py's wide corpus (every English espeak-ng voice with every
   variant at several speeds and pitches, piper at several settings; clean, noise at 10-20 dB
   SNR, telephone band, 8 kHz, two rooms, quiet, clipped, compressed, long silences), made in
   a child process and kept in ``--out`` (reused when it is there). Its ``tuning`` part may be
   used to fit (``--fit``); its ``heldout`` part never is, and the figures are reported on it.
2. **Decoded as the agent decodes**: ``nlu.listen.Listener`` (voice activity, the grammar of what
   the dialogue expects: requests with the domain grammar, answers with the yes/no grammar,
   demonstration moves with the demonstration grammar; Vosk's n-best; "[unk]" stretches
   decoded again by the open model; the hypothesis chosen for its meaning in the scene of
   ``showme talk``), streamed in 100 ms chunks. Per part, voice family and condition: word
   error rate, meaning accuracy (the parse of what was heard means what the parse of the
   reference text means, nlu.meaning.meaning), and the confirmation gate: how often "Did you
   say ...?" is asked although the meaning was right (false alarm), and how often a wrong
   meaning goes through unconfirmed. The real-time factor counts every decode, the open-model
   fallbacks and the parsing.
3. **Whole spoken lessons** by held-out voices in noise (``--lessons N``, one voice per family
   and then more): the spoken request, the real demonstration SlideAround:Session1:0, every
   question answered truthfully (agent.teacher) by that voice in its noise, "Did you say ...?"
   answered by what was meant; performed in pybullet and judged by bench/perform.py's
   independent around checker; the reply time after each spoken turn and the peak memory.

    .venv/bin/python bench/asr.py [--out DIR] [--quick] [--fit] [--lessons 10] [--no-lessons]
"""

from __future__ import annotations

import argparse
import collections
import json
import logging
import math
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

CHUNK = 3200  # 100 ms of 16 kHz s16, as on the bus
TARGETS = {"request_meaning": 0.95, "answer_meaning": 0.95, "move_meaning": 0.90, "request_wer": 0.08,
           "answer_false_alarm": 0.10, "rtf": 0.2}
KINDS = ("request", "answer", "move")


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


def wer(rows, key="err") -> float:
    errs = sum(r[key][0] for r in rows)
    n = sum(r[key][1] for r in rows)
    return errs / n if n else 0.0


def rate(rows, key) -> float:
    return sum(bool(r[key]) for r in rows) / len(rows) if rows else float("nan")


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


# --- 1 and 2: the corpus, decoded as the agent decodes ---------------------------------------------


def make_corpus(out: Path, quick: bool) -> list:
    import speechgen

    manifest = out / "manifest.jsonl"
    t0 = time.perf_counter()
    cmd = [sys.executable, str(ROOT / "tests" / "speechgen.py"), "--out", str(out)] + (["--quick"] if quick else [])
    subprocess.run(cmd, check=True)
    items = speechgen.read_manifest(manifest)
    print(f"{len(items)} utterances in {out} (made or checked in {time.perf_counter() - t0:.0f} s)")
    return items


def decode_all(items, out: Path, parse) -> tuple[list[dict], int]:
    """Every item streamed through a Listener as the voice adapter does; one row per item."""
    from agent.voice import scene_context
    from nlu.asr import Recognizer
    from nlu.audio import load_pcm16k
    from nlu.grammar import Grammars
    from nlu.listen import Heard, Listener
    from nlu.meaning import MeaningChooser, meaning

    chooser = MeaningChooser(parse)
    rows = []
    with Recognizer() as rec:
        grammars = Grammars(rec.missing_words)
        t0 = time.perf_counter()
        for e in ("utterance", "yes_no", "demonstration"):
            grammars.for_expects(e)
        print(f"model {rec.model_dir} loaded in {rec.load_s:.2f} s; grammars built in "
              f"{time.perf_counter() - t0:.2f} s")
        for n, it in enumerate(items):
            pcm = load_pcm16k(out / it.file)
            listener = Listener(rec, grammars, chooser=chooser, context=scene_context)
            listener.expect(it.expects)
            t1 = time.perf_counter()
            events = []
            for i in range(0, len(pcm), CHUNK):
                events += listener.push(pcm[i:i + CHUNK])
            events += listener.flush()
            proc = time.perf_counter() - t1
            heard = [e for e in events if isinstance(e, Heard)]
            hyp = " ".join(h.text for h in heard)
            ref_m = meaning(parse(it.text, it.expects))
            got_m = meaning(parse(hyp, it.expects)) if hyp else ("nothing",)
            top = " ".join(" ".join(w for w in (h.transcript.alternatives[0].text if h.transcript.alternatives
                                                 else h.transcript.text).split() if w != "[unk]") for h in heard)
            top_m = meaning(parse(top, it.expects)) if top else ("nothing",)
            choice = heard[0].choice if len(heard) == 1 else None
            rows.append(dict(
                item=it, kind=it.kind, part=it.part, family=it.family, condition=it.condition, text=it.text, hyp=hyp,
                err=word_errors(it.text, hyp), ok=got_m == ref_m, top_ok=top_m == ref_m,
                audio_s=len(pcm) / 2 / 16000, proc_s=proc, n_heard=len(heard),
                fell_back=any(h.fell_back for h in heard), p=(choice.p_correct if choice else 0.0),
                ref_meaning=ref_m,
                second=bool(choice and choice.signals.get("second_pass")),
                hyps=[(h.text, h.log_prob, dict(h.features), h.meaning,
                       h.alternative.posterior if h.alternative is not None else 1.0, h.parsed)
                      for h in choice.hypotheses] if choice else []))
            if n % 200 == 199:
                print(f"  decoded {n + 1}/{len(items)}", flush=True)
        return rows, vm_hwm_kib(rec.child_pid)


def confirms(rows, threshold: float):
    """(false alarms: confirmations of right meanings / right meanings, misses: wrong meanings passed / wrong)."""
    right = [r for r in rows if r["ok"]]
    wrong = [r for r in rows if not r["ok"]]
    fa = sum(r["p"] < threshold for r in right) / len(right) if right else float("nan")
    miss = sum(r["p"] >= threshold for r in wrong) / len(wrong) if wrong else float("nan")
    return fa, miss


def report(rows, part: str) -> dict:
    """Print the tables of one part; return the headline figures."""
    from nlu.meaning import CONFIRM_BELOW

    sub = [r for r in rows if r["part"] == part]
    if not sub:
        return {}
    print(f"\n=== {part} part: {len(sub)} utterances, {sum(r['audio_s'] for r in sub):.0f} s of audio ===")
    head = f"{'':24}" + "".join(f"{k + ' WER':>13}{k[:3] + ' meaning':>13}" for k in KINDS) + f"{'false alarm':>13}{'missed':>8}{'n':>5}"

    def line(name, rs):
        cells = ""
        for k in KINDS:
            kr = [r for r in rs if r["kind"] == k]
            cells += (f"{100 * wer(kr):12.1f}%{100 * rate(kr, 'ok'):12.1f}%" if kr else f"{'':13}{'':13}")
        fa, miss = confirms(rs, CONFIRM_BELOW)
        return f"{name:24}{cells}{100 * fa:12.1f}%{100 * miss:7.0f}%{len(rs):5}"

    print(head)
    print(line("all", sub))
    print("by voice family:")
    fams = sorted({r["family"] for r in sub})
    for fam in fams:
        print(line("  " + fam, [r for r in sub if r["family"] == fam]))
    print("by condition:")
    for cond in dict.fromkeys(r["condition"] for r in sorted(sub, key=lambda r: r["condition"])):
        print(line("  " + cond, [r for r in sub if r["condition"] == cond]))
    top = {k: rate([r for r in sub if r["kind"] == k], "top_ok") for k in KINDS}
    print("meaning accuracy of Vosk's best hypothesis alone (no choice by meaning): "
          + ", ".join(f"{k} {100 * v:.1f}%" for k, v in top.items()))
    fa, miss = confirms(sub, CONFIRM_BELOW)
    ans = [r for r in sub if r["kind"] == "answer"]
    fa_ans, _ = confirms(ans, CONFIRM_BELOW)
    figures = {f"{k}_meaning": rate([r for r in sub if r["kind"] == k], "ok") for k in KINDS}
    figures["request_wer"] = wer([r for r in sub if r["kind"] == "request"])
    figures["false_alarm"] = fa
    figures["answer_false_alarm"] = fa_ans
    figures["missed"] = miss
    per_fam = {fam: {k: rate([r for r in sub if r["family"] == fam and r["kind"] == k], "ok") for k in KINDS}
               for fam in fams}
    hardest = min(fams, key=lambda f: sum(per_fam[f].values()))
    short = [(f, k, v) for f in fams if f != hardest for k, v in per_fam[f].items()
             if v < TARGETS[f"{k}_meaning"]]
    print(f"hardest family: {hardest}; families other than it below a meaning target: "
          + (", ".join(f"{f} {k} {100 * v:.1f}%" for f, k, v in short) or "none"))
    print(f"confirmation on right answers: {100 * fa_ans:.1f}% (target <= 10%); utterances split in two by "
          f"voice activity: {sum(r['n_heard'] > 1 for r in sub)}; nothing heard: {sum(r['n_heard'] == 0 for r in sub)}")
    return figures


# --- fitting on the tuning part -----------------------------------------------------------------------


def _choose(hyps, weights):
    return max(hyps, key=lambda h: h[1] + sum(weights.get(k, 0.0) * v for k, v in h[2].items()))


def _accuracy(rows, weights) -> float:
    return sum(bool(r["hyps"]) and _choose(r["hyps"], weights)[3] == r["ref_meaning"] for r in rows) / len(rows)


def fit(rows) -> None:
    """Fit WEIGHTS (coordinate search for meaning accuracy), then CALIBRATION (logistic regression)
    and CONFIRM_BELOW on the tuning part; print them for nlu/meaning.py."""
    import numpy as np

    from nlu.meaning import FEATURES, WEIGHTS, MeaningChooser, Hypothesis, calibrate

    from agent.voice import scene_context
    from nlu.meaning import features

    tune = [r for r in rows if r["part"] == "tuning" and r["n_heard"] == 1 and r["hyps"]]
    for r in tune:  # the features as nlu.meaning computes them now (they may have changed since decoding)
        ctx = scene_context(r["item"].expects if hasattr(r["item"], "expects") else r["item"]["expects"])
        r["hyps"] = [(t, lp, features(parsed, t, ctx), m, share, parsed) for t, lp, _, m, share, parsed in r["hyps"]]
    weights = dict(WEIGHTS)
    best = _accuracy(tune, weights)
    print(f"\nfitting on {len(tune)} tuning utterances; start: meaning accuracy {100 * best:.1f}%")
    grid = (0.0, -0.25, -0.5, -1.0, -1.5, -2.0, -3.0, -4.0, -6.0, -8.0)
    for _ in range(3):
        for f in FEATURES:
            for v in (grid if f != "words" else (-0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3)):
                trial = {**weights, f: v}
                acc = _accuracy(tune, trial)
                if acc > best + 1e-9:
                    best, weights = acc, trial
    print(f"weights: {json.dumps({k: round(v, 3) for k, v in weights.items()})} -> {100 * best:.1f}%")
    chooser = MeaningChooser(lambda t, e: None, weights=weights)
    xs, ys = [], []
    for r in tune:
        hyps = [Hypothesis(t, lp, None, m, f, lp + sum(weights.get(k, 0.0) * v for k, v in f.items()))
                for t, lp, f, m, _, _ in r["hyps"]]
        hyps.sort(key=lambda h: -h.total)
        alt_share = {t: s for t, _, _, _, s, _ in r["hyps"]}
        ch = chooser.summarise(hyps, second_pass=r["second"])
        sig = dict(ch.signals, best_alt_share=alt_share.get(ch.best.text, 1.0))
        xs.append([sig[k] for k in sorted(sig)])
        ys.append(1.0 if ch.best.meaning == r["ref_meaning"] else 0.0)
    names = sorted(sig)
    x = np.array(xs)
    y = np.array(ys)
    w = np.zeros(x.shape[1])
    b = 0.0
    for _ in range(4000):  # plain gradient descent on the log loss, a little L2
        z = x @ w + b
        p = 1 / (1 + np.exp(-z))
        g = p - y
        w -= 0.05 * (x.T @ g / len(y) + 1e-3 * w)
        b -= 0.05 * g.mean()
    cal = {"bias": round(float(b), 3), **{n: round(float(v), 3) for n, v in zip(names, w)}}
    ps = np.array([calibrate(dict(zip(names, row)), cal) for row in xs])
    right = ps[y == 1]
    ans = np.array([r["kind"] == "answer" for r in tune])
    # the highest threshold that confirms at most 6% of right answers and of right meanings overall
    thr = 0.5
    for t in np.arange(0.95, 0.05, -0.01):
        fa = (right < t).mean() if right.size else 0
        fa_ans = (ps[(y == 1) & ans] < t).mean() if ((y == 1) & ans).any() else 0
        if fa <= 0.06 and fa_ans <= 0.06:
            thr = float(round(t, 2))
            break
    wrong = ps[y == 0]
    print(f"calibration: {json.dumps(cal)}")
    print(f"CONFIRM_BELOW = {thr}: on tuning, false alarms {100 * (right < thr).mean():.1f}%, wrong meanings "
          f"caught {100 * (wrong < thr).mean() if wrong.size else float('nan'):.0f}% of {wrong.size}")


# --- 3: whole lessons by voice ------------------------------------------------------------------------


LESSON_REQUEST = "move the red block around the green block"
YES_FORMS = ("yes", "yeah", "yes it does", "yep", "sure", "correct")
NO_FORMS = ("no", "nope", "no it doesn't", "not really", "no it isn't", "never")
LESSON_NOISE = ("pink15", "babble15", "brown15", "white20", "hall+pink15", "pink10")


def lesson_voices(n: int):
    """n held-out voices in noise: one per family first, then more variants."""
    import speechgen

    fams = speechgen.families()
    out = []
    k = 0
    while len(out) < n:
        fam = fams[k % len(fams)]
        vs = speechgen.voices("heldout", fam)
        out.append((vs[(k // len(fams)) % len(vs)], LESSON_NOISE[k % len(LESSON_NOISE)]))
        k += 1
    return out


def lesson_wavs(out: Path, voice, condition: str) -> dict:
    import speechgen

    d = out / "lessons" / f"{voice.label}-{condition.replace('+', '_')}"
    d.mkdir(parents=True, exist_ok=True)
    texts = {"request": LESSON_REQUEST, **{f"yes{i}": t for i, t in enumerate(YES_FORMS)},
             **{f"no{i}": t for i, t in enumerate(NO_FORMS)}}
    wavs = {}
    for key, text in texts.items():
        dst = d / f"{key}.wav"
        if not dst.exists():
            raw = dst.with_suffix(".speech.wav")
            speechgen.speak(text, raw, voice)
            speechgen.apply_condition(raw, dst, condition, seed=speechgen._stable(str(dst.name) + voice.label))
            raw.unlink()
        wavs[key] = dst
    return wavs


def lessons(out: Path, n: int) -> tuple[list[dict], list[float], int, int]:
    """The whole lessons; (rows, reply seconds of every spoken turn, agent KiB, Vosk child KiB)."""
    import importlib.util

    import zenoh

    from agent import realdata
    from agent.app import open_agent
    from agent.bus.config import free_port, loopback_config
    from agent.bus.messages import Act, Expects
    from agent.commands.talk import SpokenDialogue, TurnLog
    from agent.core.concepts import Pattern
    from agent.teacher import TruthfulTeacher
    from agent.voice import TALK_SCENE
    from nlu.answers import interpret_answer
    from nlu.audio import load_pcm16k

    spec = importlib.util.spec_from_file_location("bench_perform", ROOT / "bench" / "perform.py")
    checks = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(checks)
    demos = realdata.load()
    (shown,) = realdata.select(demos, "SlideAround:Session1:0")
    teacher = TruthfulTeacher.from_demos([d.demo for d in demos if d.action == shown.action and d is not shown],
                                         ("theme", "landmark"))
    voices = lesson_voices(n)
    wavs = {(v.label, c): lesson_wavs(out, v, c) for v, c in voices}
    rows, replies = [], []
    with tempfile.TemporaryDirectory() as tmp:
        ep = f"tcp/127.0.0.1:{free_port()}"
        with open_agent(loopback_config(listen=[ep]), store_path=Path(tmp) / "concepts.db", with_sim=False,
                        perform=True, instance="bench", voice=True, speak=False, scene=TALK_SCENE) as app, \
                zenoh.open(loopback_config(connect=[ep])) as session:
            for k, (voice, cond) in enumerate(voices):
                paths = wavs[(voice.label, cond)]
                row = dict(voice=voice.label, family=voice.family, condition=cond, answers=0, confirms=0,
                           performed=False, checked=False, why="")
                with SpokenDialogue(session, app.keys, timeout_s=120, speak=False, stream_id=f"lesson{k}") as talk:
                    log = TurnLog("request")
                    talk.say_pcm(load_pcm16k(paths["request"]), log, realtime=False)
                    replies.append(log.reply_s)
                    turns = log.turns
                    while turns and turns[-1].expects == Expects.YES_NO and "did you say" in turns[-1].text.lower():
                        heard = turns[-1].text.split(":", 1)[-1].strip(" ?")
                        ok = heard.split() == LESSON_REQUEST.split()
                        log = TurnLog("confirm")
                        talk.say_pcm(load_pcm16k(paths["yes0" if ok else "no0"]), log)
                        row["confirms"] += 1
                        turns = log.turns
                    if turns and "show me" in turns[-1].text.lower():
                        log = TurnLog("demo")
                        talk.show(shown.demo, log)
                        turns = log.turns
                    else:
                        row["why"] = f"request: {[t.text for t in turns][-1:]}"
                        turns = []
                    meant = None
                    n_yes = n_no = 0
                    while turns and turns[-1].expects == Expects.YES_NO:
                        if turns[-1].question:
                            meant = "yes" if teacher(Pattern.from_json(turns[-1].question)) else "no"
                            if meant == "yes":
                                key, n_yes = f"yes{n_yes % len(YES_FORMS)}", n_yes + 1
                            else:
                                key, n_no = f"no{n_no % len(NO_FORMS)}", n_no + 1
                            row["answers"] += 1
                        elif meant is not None:  # "Did you say: nope?": yes when it means what was meant
                            heard = turns[-1].text.split(":", 1)[-1].strip(" ?")
                            key = "yes0" if interpret_answer(heard).kind == meant else "no0"
                            row["confirms"] += 1
                        else:
                            break
                        log = TurnLog("answer")
                        talk.say_pcm(load_pcm16k(paths[key]), log)
                        replies.append(log.reply_s)
                        turns = log.turns
                        if row["answers"] + row["confirms"] > 60:
                            row["why"] = "more than 60 turns"
                            break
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
            child = app.voice.recognizer.child_pid if app.voice is not None else None
            child_kib = vm_hwm_kib(child)
    return rows, [r for r in replies if r is not None], resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, child_kib


# --- main ---------------------------------------------------------------------------------------------


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, help="the corpus folder (default: a temp dir); reused when it exists")
    ap.add_argument("--quick", action="store_true", help="a few texts per family: a smoke run")
    ap.add_argument("--fit", action="store_true", help="fit the choice's weights and calibration on the tuning part")
    ap.add_argument("--lessons", type=int, default=10, help="whole spoken lessons (default %(default)s)")
    ap.add_argument("--no-lessons", action="store_true")
    ap.add_argument("--dump", type=Path, help="pickle every decoded row (with its hypotheses) here, for analysis")
    ap.add_argument("--from-dump", type=Path, help="report (and --fit) on the rows of an earlier --dump, decoding nothing")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    out = args.out or Path(tempfile.mkdtemp(prefix="showme-bench-asr-"))
    out.mkdir(parents=True, exist_ok=True)
    if args.from_dump:
        import pickle

        rows = pickle.loads(args.from_dump.read_bytes())
        child_kib = 0
    else:
        items = make_corpus(out, args.quick)

        from nlu.parse import Parser

        with Parser() as parser:
            rows, child_kib = decode_all(items, out, parser.parse)
    if args.dump and not args.from_dump:
        import pickle

        with open(args.dump, "wb") as f:
            pickle.dump([{k: (v.to_json() if k == "item" else v) for k, v in r.items()} for r in rows], f)
    audio = sum(r["audio_s"] for r in rows)
    rtf = sum(r["proc_s"] for r in rows) / audio
    print(f"\nreal-time factor as the agent decodes (streamed, n-best, open-model fallbacks, parsing): {rtf:.3f} "
          f"over {audio:.0f} s; requests {sum(r['proc_s'] for r in rows if r['kind'] == 'request') / max(1e-9, sum(r['audio_s'] for r in rows if r['kind'] == 'request')):.3f}; "
          f"{sum(r['fell_back'] for r in rows)} utterances used the open model")
    if args.fit:
        fit(rows)
    report(rows, "tuning")
    figures = report(rows, "heldout")
    figures["rtf"] = rtf
    bad = [r for r in rows if r["part"] == "heldout" and not r["ok"]]
    print(f"\n{len(bad)} held-out utterances understood wrong (first 40):")
    for r in bad[:40]:
        print(f"  {r['family']:15} {r['condition']:12} {r['text']!r} -> {r['hyp']!r}  p={r['p']:.2f}")
    if not args.no_lessons:
        lrows, replies, parent_kib, agent_child_kib = lessons(out, args.lessons)
        n_ok = sum(r["checked"] for r in lrows)
        print(f"\nwhole spoken lessons by held-out voices in noise (request, real demo SlideAround:Session1:0, "
              f"truthful spoken answers, performed in pybullet, judged by bench/perform.py's around checker): "
              f"{n_ok}/{len(lrows)} accepted")
        for r in lrows:
            print(f"  {r['voice']:40} {r['condition']:12} answers {r['answers']:2} confirmations {r['confirms']:2} "
                  f"performed {int(r['performed'])} checker {'ok' if r['checked'] else 'FAILED'} {r['why']}")
        if replies:
            print(f"end of a spoken turn's audio -> the agent's reply: median {1000 * statistics.median(replies):.0f} ms, "
                  f"p90 {1000 * p90(replies):.0f} ms, max {1000 * max(replies):.0f} ms over {len(replies)} turns")
        print(f"peak RSS: agent process {parent_kib / 1024:.0f} MiB, Vosk child "
              f"{max(child_kib, agent_child_kib) / 1024:.0f} MiB")
    checks = [(k, figures.get(k, float("nan")), TARGETS[k]) for k in TARGETS]
    print("\nheld-out targets: " + "; ".join(
        f"{k} {v:.3f} {'>=' if 'meaning' in k else '<'} {t:g} "
        f"{'met' if (v >= t if 'meaning' in k else v < t) else 'NOT met'}" for k, v, t in checks))
    return 0


if __name__ == "__main__":
    sys.exit(main())
