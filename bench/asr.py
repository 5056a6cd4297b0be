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
                                  [--part tuning|heldout|all] [--kinds request,answer,move,which]

The kind ``which`` is the answers to "Which part is wrong? 1: ..., 2: ..." (the follow-up of a
grouped question answered no; the parts are lists the agent says for real demonstrations), heard
with the grammar of the parts; issue 10 sets no target for it, its figures are printed with the
others.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import json
import logging
import math
import os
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
KINDS = ("request", "answer", "move", "which", "slot")
"""'which': answers to "Which part is wrong? 1: ..., 2: ..." (no target in issue 10; reported);
'slot': one-word answers to "Did you say around, along or past?" (nlu.slot; meaning: the word
offered that was said is the one read, nlu.slot.read_answer; reported)."""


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


def cpu_s(pid: int | None) -> float:
    """CPU seconds (user + system) a live process has used so far; 0 when unknown."""
    if pid is None:
        return 0.0
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return 0.0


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


def decode_all(items, out: Path, parse, second_pass: float | None = None) -> tuple[list[dict], int]:
    """Every item streamed through a Listener as the voice adapter does; one row per item."""
    from nlu.asr import AsrError, Recognizer
    from nlu.audio import load_pcm16k
    from nlu.grammar import Grammars
    from nlu.meaning import MeaningChooser

    chooser = MeaningChooser(parse)
    rows = []
    print(f"load average before decoding (1, 5, 15 min): {', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    with Recognizer() as rec:
        grammars = Grammars(rec.missing_words)
        t0 = time.perf_counter()
        from agent.voice import scene_context

        for e in ("utterance", "yes_no", "demonstration"):
            grammars.for_expects(e, colours=scene_context(e).colours)
        print(f"model {rec.model_dir} loaded in {rec.load_s:.2f} s; grammars built in "
              f"{time.perf_counter() - t0:.2f} s")
        for n, it in enumerate(items):
            pcm = load_pcm16k(out / it.file)
            try:
                rows.append(decode_one(it, pcm, n, rec, grammars, chooser, parse, second_pass))
            except AsrError as err:
                # An utterance that crashed (or starved) the Vosk child is a row that failed, and the run
                # goes on: the Recognizer starts a new child for the next utterance.
                print(f"  {it.file}: the recognizer failed ({err}); counted as nothing heard", flush=True)
                rec.cancel()
                rows.append(crashed_row(it, pcm, parse, str(err)))
            if n % 200 == 199:
                print(f"  decoded {n + 1}/{len(items)}", flush=True)
        return rows, vm_hwm_kib(rec.child_pid)


def crashed_row(it, pcm: bytes, parse, why: str) -> dict:
    """The row of an utterance whose decoding failed: nothing heard, every word an error."""
    from nlu.meaning import Context, meaning, read_as

    return dict(
        item=it, kind=it.kind, part=it.part, family=it.family, condition=it.condition, text=it.text, hyp="",
        err=word_errors(it.text, ""), ok=False, top_ok=False, audio_s=len(pcm) / 2 / 16000, proc_s=0.0,
        cpu_s=0.0, plain_s=None, n_heard=0, fell_back=False, p=0.0,
        ref_meaning=("slot", it.text) if it.kind == "slot" else
        meaning(read_as(parse, it.text, Context(expects=it.expects, parts=it.parts))),
        before_ok=None, second=False, hyps1=None, hyps=[], crashed=why)


def demo_mover(parse, text: str, colours) -> str | None:
    """The block a demonstration move of the corpus is said of, as the agent knows it while the
    demonstration runs (the request's theme, or the block moved last): the colour of the block the
    reference text moves when it names one ("put the green block to the north of ..."), else the
    first colour of the scene (`colours`) it does not name, as the request "move the red block
    around the green block" would make it ("move it next to the red block": green)."""
    from nlu.meaning import Context, _colours_named, read_as

    parsed = read_as(parse, text, Context(expects="demonstration"))
    if type(parsed).__name__ != "Move":
        return None
    if parsed.theme is not None and parsed.theme.colours:
        return parsed.theme.colours[0]
    named = set(_colours_named(parsed))
    return next((c for c in colours if c not in named), None)


def item_context(it, parse):
    """The dialogue context an item is heard in: the talk scene's, and for a demonstration move the
    block the demonstration moves (demo_mover)."""
    from agent.voice import scene_context

    mover = demo_mover(parse, it.text, scene_context("demonstration").colours) if it.kind == "move" else None

    def context(expects: str):
        ctx = scene_context(expects)
        return dataclasses.replace(ctx, mover=mover) if mover and expects == "demonstration" else ctx

    return context


SAME_PLACE = {"to": "next_to", "against": "next_to"}
"""Relations a typed or spoken move puts the block in the same place for (agent.session: beside)."""


def acted(m: tuple, mover: str | None) -> tuple:
    """A move's meaning as the session acts on it while `mover` is the block the demonstration moves
    (agent.session.Session._one_move): a step with no theme, "it" and the moving block by its colour
    all move that block; a relation named by a direction is that direction ("to the left of" and
    "to the west of", "behind" and "to the north of": nlu.lexicon.RELATION_CARDIR), and "to" and
    "against" put it beside the landmark as "next to" does. Other meanings are unchanged."""
    from nlu.lexicon import RELATION_CARDIR

    if not m or m[0] != "move":
        return m
    theme, relation = m[1], m[2]
    if mover and (theme is None or (theme[1] == "it" and not theme[0]) or (
            tuple(theme[0]) == (mover,) and theme[1] is None and not theme[4] and theme[5] is None)):
        theme = ("the moving block",)
    relation = RELATION_CARDIR.get(relation, SAME_PLACE.get(relation, relation))
    return (m[0], theme, relation) + tuple(m[3:])


def decode_one(it, pcm: bytes, n: int, rec, grammars, chooser, parse, second_pass: float | None) -> dict:
    """One utterance streamed through a new Listener as the voice adapter does; its row.
    Raises AsrError when the Vosk child fails on it."""
    from agent.voice import scene_context
    from nlu.listen import Heard, Listener
    from nlu.meaning import Context, meaning, read_as

    listener = Listener(rec, grammars, chooser=chooser, context=item_context(it, parse))
    if second_pass is not None:
        listener.decoder.second_pass = second_pass
    listener.expect(it.expects, it.parts)
    t1, c1 = time.perf_counter(), time.process_time() + cpu_s(rec.child_pid)
    events = []
    for i in range(0, len(pcm), CHUNK):
        events += listener.push(pcm[i:i + CHUNK])
    events += listener.flush()
    proc = time.perf_counter() - t1
    cpu = time.process_time() + cpu_s(rec.child_pid) - c1
    plain_s = None
    if n % 5 == 0:  # the same audio as plain Vosk decodes it (one best string, no fallback), timed in this run
        plan = grammars.for_expects(it.expects, it.parts, scene_context(it.expects).colours)
        t2 = time.perf_counter()
        rec.start(plan.grammar)
        for i in range(0, len(pcm), CHUNK):
            rec.feed(pcm[i:i + CHUNK])
        rec.finish()
        plain_s = time.perf_counter() - t2
    before_ok = None
    if it.kind == "which":  # as it was heard before the grammar of the parts: as a request
        before = Listener(rec, grammars, chooser=chooser, context=scene_context)
        before.expect("utterance")
        evs = [e for i in range(0, len(pcm), CHUNK) for e in before.push(pcm[i:i + CHUNK])] + before.flush()
        said = " ".join(e.text for e in evs if isinstance(e, Heard))
        before_ok = meaning(read_as(parse, said, ctx0 := Context(expects="which", parts=it.parts))) == \
            meaning(read_as(parse, it.text, ctx0))
    heard = [e for e in events if isinstance(e, Heard)]
    hyp = " ".join(h.text for h in heard)
    if it.kind == "slot":  # the word offered that the answer is read as (what the gate goes on with)
        from nlu.slot import SlotQuestion, read_answer

        q = SlotQuestion("path", it.text, (0, 1), tuple(it.parts), tuple(1.0 for _ in it.parts))
        alts = [(a.text, a.posterior) for h in heard for a in h.transcript.alternatives]
        word, share = read_answer(alts, q)
        top_word = read_answer(alts[:1], q)[0]
        return dict(
            item=it, kind=it.kind, part=it.part, family=it.family, condition=it.condition, text=it.text, hyp=hyp,
            err=word_errors(it.text, hyp), ok=word == it.text, top_ok=top_word == it.text,
            audio_s=len(pcm) / 2 / 16000, proc_s=proc, cpu_s=cpu, plain_s=plain_s, n_heard=len(heard),
            fell_back=False, p=share, ref_meaning=("slot", it.text), before_ok=None, second=False, hyps1=None,
            hyps=[])
    ctx = Context(expects=it.expects, parts=it.parts)
    ref_m = meaning(read_as(parse, it.text, ctx))
    got_m = meaning(read_as(parse, hyp, ctx)) if hyp else ("nothing",)
    top = " ".join(" ".join(w for w in (h.transcript.alternatives[0].text if h.transcript.alternatives
                                         else h.transcript.text).split() if w != "[unk]") for h in heard)
    top_m = meaning(read_as(parse, top, ctx)) if top else ("nothing",)
    choice = heard[0].choice if len(heard) == 1 else None
    mover = listener.context("demonstration").mover if it.kind == "move" else None
    return dict(
        item=it, kind=it.kind, part=it.part, family=it.family, condition=it.condition, text=it.text, hyp=hyp,
        err=word_errors(it.text, hyp), ok=got_m == ref_m, top_ok=top_m == ref_m,
        acted_ok=acted(got_m, mover) == acted(ref_m, mover),
        audio_s=len(pcm) / 2 / 16000, proc_s=proc, cpu_s=cpu, plain_s=plain_s, n_heard=len(heard),
        fell_back=any(h.fell_back for h in heard), p=(choice.p_correct if choice else 0.0),
        ref_meaning=ref_m, before_ok=before_ok,
        second=bool(choice and choice.signals.get("second_pass")),
        hyps1=[(h.text, h.log_prob, dict(h.features), h.meaning,
                h.alternative.posterior if h.alternative is not None else 1.0, h.parsed)
               for h in heard[0].first.hypotheses] if len(heard) == 1 and heard[0].first else None,
        hyps=[(h.text, h.log_prob, dict(h.features), h.meaning,
               h.alternative.posterior if h.alternative is not None else 1.0, h.parsed)
              for h in choice.hypotheses] if choice else [])



def confirms(rows, threshold: float | None = None):
    """(false alarms: confirmations of right meanings / right meanings, misses: wrong meanings passed / wrong).
    Without a threshold, each row's as the gate has it (nlu.listen.ConfidencePolicy.least_meaning of the
    chosen meaning)."""
    from nlu.listen import ConfidencePolicy

    policy = ConfidencePolicy()

    def least(r) -> float:
        return threshold if threshold is not None else policy.least_meaning(r["hyps"][0][3] if r["hyps"] else None)

    rows = [r for r in rows if r["kind"] != "slot"]  # the gate asks about every request put right by one
    right = [r for r in rows if r["ok"]]
    wrong = [r for r in rows if not r["ok"]]
    fa = sum(r["p"] < least(r) for r in right) / len(right) if right else float("nan")
    miss = sum(r["p"] >= least(r) for r in wrong) / len(wrong) if wrong else float("nan")
    return fa, miss


def report(rows, part: str) -> dict:
    """Print the tables of one part; return the headline figures."""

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
        fa, miss = confirms(rs)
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
    moves = [r for r in sub if r["kind"] == "move" and "acted_ok" in r]
    if moves:
        print(f"moves as the session acts on them (no theme, 'it' and the moving block by its colour all move the "
              f"block the demonstration moves, acted()): {100 * rate(moves, 'acted_ok'):.1f}% (n={len(moves)})")
    which = [r for r in sub if r["kind"] == "which" and r.get("before_ok") is not None]
    if which:
        print(f"which-part answers heard as before the grammar of the parts (the request grammar, then parse_parts): "
              f"{100 * rate(which, 'before_ok'):.1f}% understood, now {100 * rate(which, 'ok'):.1f}% (n={len(which)})")
    fa, miss = confirms(sub)
    ans = [r for r in sub if r["kind"] == "answer"]
    fa_ans, _ = confirms(ans)
    figures = {f"{k}_meaning": rate([r for r in sub if r["kind"] == k], "ok") for k in KINDS}
    figures["request_wer"] = wer([r for r in sub if r["kind"] == "request"])
    figures["false_alarm"] = fa
    figures["answer_false_alarm"] = fa_ans
    figures["missed"] = miss
    per_fam = {fam: {k: rate([r for r in sub if r["family"] == fam and r["kind"] == k], "ok") for k in KINDS
                     if k != "slot"}
               for fam in fams}
    hardest = min(fams, key=lambda f: sum(v for v in per_fam[f].values() if v == v))
    short = [(f, k, v) for f in fams if f != hardest for k, v in per_fam[f].items()
             if f"{k}_meaning" in TARGETS and v < TARGETS[f"{k}_meaning"]]
    print(f"hardest family: {hardest}; families other than it below a meaning target: "
          + (", ".join(f"{f} {k} {100 * v:.1f}%" for f, k, v in short) or "none"))
    print(f"confirmation on right answers: {100 * fa_ans:.1f}% (target <= 10%); utterances split in two by "
          f"voice activity: {sum(r['n_heard'] > 1 for r in sub)}; nothing heard: {sum(r['n_heard'] == 0 for r in sub)}; "
          f"the recognizer crashed: {sum(bool(r.get('crashed')) for r in sub)}")
    return figures


def rtf_table(rows) -> str:
    """Real-time factor per kind: wall clock (inflated by the machine's load) and CPU (the agent's
    process and the Vosk child, user + system: what the decoding itself costs), in all and the
    90th percentile of single utterances."""
    lines = [f"{'real-time factor':24}{'wall':>8}{'wall p90':>10}{'CPU':>8}{'CPU p90':>9}{'n':>6}"]
    for kind in ("all",) + KINDS:
        rs = [r for r in rows if kind == "all" or r["kind"] == kind]
        if not rs or any(r.get("cpu_s") is None for r in rs):
            continue
        audio = sum(r["audio_s"] for r in rs)
        lines.append(f"{'  ' + kind:24}{sum(r['proc_s'] for r in rs) / audio:8.3f}"
                     f"{p90([r['proc_s'] / r['audio_s'] for r in rs]):10.3f}{sum(r['cpu_s'] for r in rs) / audio:8.3f}"
                     f"{p90([r['cpu_s'] / r['audio_s'] for r in rs]):9.3f}{len(rs):6}")
    return "\n".join(lines)


# --- fitting on the tuning part -----------------------------------------------------------------------


def _choose(hyps, weights):
    return max(hyps, key=lambda h: h[1] + sum(weights.get(k, 0.0) * v for k, v in h[2].items()))


def _accuracy(lists, weights) -> float:
    return sum(_choose(hyps, weights)[3] == ref for hyps, ref in lists) / len(lists)


def _choice_of(hyps, weights, second: bool):
    from nlu.meaning import Hypothesis, MeaningChooser

    chooser = MeaningChooser(lambda t, e: None, weights=weights)
    hs = [Hypothesis(t, lp, None, m, f, lp + sum(weights.get(k, 0.0) * v for k, v in f.items()))
          for t, lp, f, m, _, _ in hyps]
    hs.sort(key=lambda h: -h.total)
    share = {t: s for t, _, _, _, s, _ in hyps}
    ch = chooser.summarise(hs, second_pass=second)
    return ch, dict(ch.signals, best_alt_share=share.get(ch.best.text, 1.0))


def aligned_stretches(ref: str, hyp: str) -> list[tuple[tuple[str, ...], tuple[str, ...]]]:
    """The stretches where `hyp` differs from `ref` (a word-level Levenshtein alignment): (said, heard) pairs."""
    r, h = ref.split(), hyp.split()
    d = [[i + j if not (i and j) else 0 for j in range(len(h) + 1)] for i in range(len(r) + 1)]
    for i in range(1, len(r) + 1):
        for j in range(1, len(h) + 1):
            d[i][j] = min(d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + (r[i - 1] != h[j - 1]))
    i, j, ops = len(r), len(h), []
    while i or j:
        if i and j and d[i][j] == d[i - 1][j - 1] + (r[i - 1] != h[j - 1]):
            ops.append((r[i - 1], h[j - 1]))
            i, j = i - 1, j - 1
        elif i and d[i][j] == d[i - 1][j] + 1:
            ops.append((r[i - 1], None))
            i -= 1
        else:
            ops.append((None, h[j - 1]))
            j -= 1
    out, said, heard = [], [], []
    for a, b in ops[::-1] + [("", "")]:
        if a == b:
            if said or heard:
                out.append((tuple(said), tuple(heard)))
            said, heard = [], []
            continue
        said += [a] if a else []
        heard += [b] if b else []
    return out


HEARD_AS_MIN = (2, 2)
"""A stretch is learned when heard so at least this often, from at least this many voice families."""


def learn_heard_as(rows) -> dict[tuple[str, ...], tuple[tuple[str, ...], ...]]:
    """nlu.meaning.HEARD_AS from the tuning part's rows: where Vosk's best hypothesis differs from the
    reference, the stretch it heard (up to three words) for what was said (up to two words, at least
    one a word of the domain's tables that is no verb: verbs are verb_readings' job), kept when heard
    so often enough by enough voice families (HEARD_AS_MIN)."""
    from nlu import lexicon as lx

    content: set[str] = set()
    for table in (lx.PATHS, lx.MANNERS, lx.SHAPES, lx.COLOURS, lx.NOUNS, lx.DIRECTIONS):
        for e in table:
            for phrase in e.phrases:
                content.update(phrase.replace("-", " ").split())
    content.update(w for w in lx.NUMBERS if " " not in w)
    content -= set(lx.VERB_FORMS)
    seen: collections.Counter = collections.Counter()
    families: dict = collections.defaultdict(set)
    for r in rows:
        if r["part"] != "tuning" or not r["hyps"]:
            continue
        top = next((h for h in r["hyps"] if h[1] == 0.0 and not any(
            h[2].get(k) for k in ("verb_repaired", "count_repaired", "heard_as"))), None)
        if top is None:
            continue
        for said, heard in aligned_stretches(r["text"], " ".join(w for w in top[0].split() if w != "[unk]")):
            if said and heard and len(said) <= 2 and len(heard) <= 3 and any(w in content for w in said):
                seen[heard, said] += 1
                families[heard, said].add(r["family"])
    out: dict = collections.defaultdict(list)
    for (heard, said), n in sorted(seen.items()):
        if n >= HEARD_AS_MIN[0] and len(families[heard, said]) >= HEARD_AS_MIN[1]:
            out[heard].append(said)
    return {k: tuple(v) for k, v in sorted(out.items())}


def write_heard_as(table, path: Path) -> None:
    """Write nlu/heard_as.py (the table learn_heard_as learned)."""
    lines = ['"""What the recognizer hears for the domain\'s words (heard -> said), learned by',
             '`bench/asr.py --part tuning --dump DUMP` then `bench/asr.py --from-dump DUMP --learn-heard-as`',
             f'from the tuning part only (bench.asr.learn_heard_as, at least {HEARD_AS_MIN[0]} times by '
             f'{HEARD_AS_MIN[1]} voice families).',
             'Generated: do not edit by hand."""', "", "HEARD_AS = {"]
    lines += [f"    {heard!r}: {said!r}," for heard, said in table.items()]
    lines += ["}", ""]
    path.write_text("\n".join(lines))


def fit(rows) -> None:
    """Fit, on the tuning part only, WEIGHTS (coordinate search for meaning accuracy over the
    first-pass and the two-pass n-best lists), CALIBRATION (logistic regression of 'the chosen
    meaning is right' on the choice's signals), SECOND_PASS_BELOW and CONFIRM_BELOW; print them
    for nlu/meaning.py and nlu/listen.py. Decode the tuning part with --second-pass 1 first, so
    that every utterance has both lists."""
    import numpy as np

    from agent.voice import scene_context
    from nlu.meaning import FEATURES, WEIGHTS, calibrate, features

    tune = [r for r in rows if r["part"] == "tuning" and r["n_heard"] == 1 and r["hyps"]]
    for r in tune:  # the features as nlu.meaning computes them now (they may have changed since decoding)
        item = r["item"] if isinstance(r["item"], dict) else r["item"].to_json()
        ctx = dataclasses.replace(scene_context(item["expects"]), parts=tuple(item.get("parts", ())))
        for key in ("hyps", "hyps1"):
            if r.get(key):
                r[key] = [(t, lp, features(parsed, t, ctx), m, share, parsed) for t, lp, _, m, share, parsed in r[key]]
    lists = [(r["hyps"], r["ref_meaning"]) for r in tune] + [(r["hyps1"], r["ref_meaning"]) for r in tune if r.get("hyps1")]
    weights = dict(WEIGHTS)
    best = _accuracy(lists, weights)
    print(f"\nfitting on {len(tune)} tuning utterances ({len(lists)} n-best lists); start: {100 * best:.1f}%")
    grid = (0.0, -0.25, -0.5, -1.0, -1.5, -2.0, -3.0, -4.0, -6.0, -8.0)
    for _ in range(3):
        for f in FEATURES:
            for v in (grid if f != "words" else (-0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3)):
                trial = {**weights, f: v}
                acc = _accuracy(lists, trial)
                if acc > best + 1e-9:
                    best, weights = acc, trial
    print(f"WEIGHTS = {json.dumps({k: round(v, 3) for k, v in weights.items()})}  -> {100 * best:.1f}%")
    xs, ys, names = [], [], None
    for r in tune:
        for key, second in (("hyps", bool(r["hyps1"])), ("hyps1", False)):
            if not r.get(key):
                continue
            ch, sig = _choice_of(r[key], weights, second)
            names = sorted(sig)
            xs.append([sig[k] for k in names])
            ys.append(1.0 if ch.best.meaning == r["ref_meaning"] else 0.0)
    x, y = np.array(xs), np.array(ys)
    w, b = np.zeros(x.shape[1]), 0.0
    for _ in range(5000):  # gradient descent on the log loss, a little L2
        p = 1 / (1 + np.exp(-(x @ w + b)))
        g = p - y
        w -= 0.05 * (x.T @ g / len(y) + 1e-3 * w)
        b -= 0.05 * g.mean()
    cal = {"bias": round(float(b), 3), **{n: round(float(v), 3) for n, v in zip(names, w)}}
    print(f"CALIBRATION = {json.dumps(cal)}")

    def final(t):
        """(right, p_correct, answer?) per tuning utterance when the second pass runs below t."""
        out = []
        for r in tune:
            first = r["hyps1"] or r["hyps"]
            ch, sig = _choice_of(first, weights, False)
            if r["hyps1"] and calibrate(sig, cal) < t:
                ch, sig = _choice_of(r["hyps"], weights, True)
            out.append((ch.best.meaning == r["ref_meaning"], calibrate(sig, cal), r["kind"] == "answer"))
        return out

    print("second pass below p | meaning accuracy | share of utterances decoded twice")
    for t in (0.0, 0.3, 0.5, 0.6, 0.7, 0.8, 0.9, 1.01):
        res = final(t)
        twice = sum(1 for r in tune if r["hyps1"] and calibrate(_choice_of(r["hyps1"], weights, False)[1], cal) < t)
        print(f"  {t:4.2f} | {100 * sum(o for o, _, _ in res) / len(res):5.1f}% | {100 * twice / len(tune):5.1f}%")
    res = final(0.7)
    right = np.array([p for ok, p, _ in res if ok])
    right_ans = np.array([p for ok, p, a in res if ok and a])
    wrong = np.array([p for ok, p, _ in res if not ok])
    thr = 0.5
    for t in np.arange(0.95, 0.05, -0.01):
        if (right < t).mean() <= 0.06 and (right_ans < t).mean() <= 0.06:
            thr = float(round(t, 2))
            break
    print(f"CONFIRM_BELOW = {thr} (second pass below 0.7): on tuning, right meanings confirmed "
          f"{100 * (right < thr).mean():.1f}% (answers {100 * (right_ans < thr).mean():.1f}%), wrong meanings caught "
          f"{100 * (wrong < thr).mean() if wrong.size else float('nan'):.0f}% of {wrong.size}")


# --- 3: whole lessons by voice ------------------------------------------------------------------------


def lessons(out: Path, n: int) -> tuple[list[dict], list[float], int, int]:
    """The whole lessons; (rows, reply seconds of every spoken turn, agent KiB, Vosk child KiB)."""
    import importlib.util

    import speechgen
    import zenoh

    from agent import realdata
    from agent.app import open_agent
    from agent.bus.config import free_port, loopback_config
    from agent.commands.talk import SpokenDialogue
    from agent.teacher import TruthfulTeacher
    from agent.voice import TALK_SCENE

    spec = importlib.util.spec_from_file_location("bench_perform", ROOT / "bench" / "perform.py")
    checks = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(checks)
    demos = realdata.load()
    (shown,) = realdata.select(demos, "SlideAround:Session1:0")
    teacher = TruthfulTeacher.from_demos([d.demo for d in demos if d.action == shown.action and d is not shown],
                                         ("theme", "landmark"))

    def around(ex) -> bool:
        a, b = ex.objects.index("red"), ex.objects.index("green")
        return bool(checks.check_around(ex.pos, a, b, ex.block_size) and checks.landmark_still(ex.pos, a, b, ex.block_size))

    voices = speechgen.lesson_voices(n)
    wavs = {(v.label, c): speechgen.lesson_wavs(out / "lessons", v, c) for v, c in voices}
    rows, replies = [], []
    with tempfile.TemporaryDirectory() as tmp:
        ep = f"tcp/127.0.0.1:{free_port()}"
        with open_agent(loopback_config(listen=[ep]), store_path=Path(tmp) / "concepts.db", with_sim=False,
                        perform=True, instance="bench", voice=True, speak=False, scene=TALK_SCENE) as app, \
                zenoh.open(loopback_config(connect=[ep])) as session:
            for k, (voice, cond) in enumerate(voices):
                with SpokenDialogue(session, app.keys, timeout_s=120, speak=False, stream_id=f"lesson{k}") as talk:
                    row = speechgen.spoken_lesson(
                        talk, app.performer, wavs[(voice.label, cond)], shown.demo, teacher, around,
                        say=lambda text, v=voice, c=cond: speechgen.lesson_wav(out / "lessons", v, c, text))
                    talk.client.say("forget around")
                row.update(voice=voice.label, family=voice.family, condition=cond)
                replies += row.pop("reply_s")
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
    ap.add_argument("--part", choices=("tuning", "heldout", "all"), default="all", help="decode only this part")
    ap.add_argument("--kinds", default=",".join(KINDS), help="decode only these kinds (default %(default)s; none: the lessons only)")
    ap.add_argument("--learn-heard-as", action="store_true",
                    help="learn nlu/heard_as.py (what the recognizer hears for the domain's words) from the tuning rows")
    ap.add_argument("--second-pass", type=float, help="override nlu.listen.SECOND_PASS_BELOW (1: always, for --fit)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    out = args.out or Path(tempfile.mkdtemp(prefix="showme-bench-asr-"))
    out.mkdir(parents=True, exist_ok=True)
    if args.from_dump:
        import pickle

        rows = pickle.loads(args.from_dump.read_bytes())
        child_kib = 0
    else:
        kinds = set(args.kinds.split(","))
        items = [i for i in make_corpus(out, args.quick) if args.part in ("all", i.part) and i.kind in kinds]

        from nlu.parse import Parser

        with Parser() as parser:
            rows, child_kib = decode_all(items, out, parser.parse, args.second_pass)
    if args.dump and not args.from_dump:
        import pickle

        with open(args.dump, "wb") as f:
            pickle.dump([{k: (v.to_json() if k == "item" else v) for k, v in r.items()} for r in rows], f)
    audio = sum(r["audio_s"] for r in rows)
    rtf = sum(r["proc_s"] for r in rows) / audio if audio else float("nan")  # --kinds none: the lessons only
    print(f"load average after decoding (1, 5, 15 min): {', '.join(f'{x:.1f}' for x in os.getloadavg())} "
          f"on {os.cpu_count()} cores")
    paired = [r for r in rows if r.get("plain_s") is not None]
    if paired:
        a = sum(r["audio_s"] for r in paired)
        ours, plain = sum(r["proc_s"] for r in paired) / a, sum(r["plain_s"] for r in paired) / a
        print(f"on {len(paired)} utterances decoded both ways in this run: as the agent decodes {ours:.3f}, plain Vosk "
              f"with the same grammar (one best string, no fallback, no parsing) {plain:.3f}: ratio {ours / plain:.2f}")
    print(f"\nreal-time factor as the agent decodes (streamed, n-best, open-model fallbacks, parsing): {rtf:.3f} "
          f"over {audio:.0f} s; {sum(r['fell_back'] for r in rows)} utterances used the open model")
    print(rtf_table(rows))
    if args.fit:
        fit(rows)
    if args.learn_heard_as:
        table = learn_heard_as(rows)
        write_heard_as(table, ROOT / "nlu" / "heard_as.py")
        print(f"nlu/heard_as.py: {len(table)} heard stretches: "
              + ", ".join(f"{' '.join(h)} -> {' / '.join(' '.join(x) for x in s)}" for h, s in table.items()))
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
            print(f"  {r['voice']:40} {r['condition']:12} answers {r['answers']:2} (which part {r['which']}) "
                  f"confirmations {r['confirms']:2} "
                  f"requests said again {r['repeats']} "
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
