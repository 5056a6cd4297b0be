"""Speech recognition with Vosk in a supervised child process (DESIGN.md section 6).

Vosk's library can call ``sys.exit`` or abort the whole process (a bad model path, audio
below the model's rate), so it never runs in the agent's process. ``Recognizer`` is the
adapter: it starts one child (``python -m nlu.asr --child MODEL_DIR``) that loads the
Model once and serves many utterances, one ``KaldiRecognizer`` per utterance with word
times and confidences on. Parent and child speak JSON lines over pipes (audio as
base64). A child that dies is restarted on the next call; the call it died in raises
``AsrCrashed``.

Grammar policy: ``grammar=None`` is the open model; otherwise a list of phrases whose
every word must be in the model's vocabulary ("[unk]" allowed). The words are checked
before a recognizer is built (``GrammarError`` names the missing words), because Vosk
only logs and drops an unknown grammar word. The check asks the loaded model itself
(``vosk_model_find_word``, which reads graph/words.txt for a full model and the word
symbols inside Gr.fst for the small lookahead model that ships without words.txt).
A grammar is fixed at ``start`` and never changed within an utterance.

Determinism: Kaldi dithers the waveform before computing features (Gaussian noise of one
sample step, drawn from one random generator for the whole process), so the same audio
decoded twice could give another transcript, depending on what the child decoded before
("none" heard as "none", "the none" or "one" in turn). The child loads the model with
Kaldi's dither off (a private copy of the model's conf/ pointing at the same files) and adds
the same noise itself from a generator seeded anew for every utterance (``Dither``): the
same audio always gives the same transcript, with the statistics the model was trained on.

    with Recognizer() as rec:
        t = rec.transcribe(load_pcm16k("yes.wav"), grammar=YES_NO_GRAMMAR)
        rec.start(None); rec.feed(chunk); ...; t = rec.finish()
"""

from __future__ import annotations

import base64
import collections
import json
import logging
import os
import queue
import re
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from nlu.models import ModelError, find_vosk_model

_LOGGER = logging.getLogger(__name__)

SAMPLE_RATE = 16000
"""Rate of the PCM the recognizer takes (Hz); resample first (nlu.audio)."""

UNK = "[unk]"
"""Vosk's out-of-grammar token, allowed in any grammar."""

YES_NO_GRAMMAR: tuple[str, ...] = (
    "yes", "yeah", "yep", "sure", "correct", "right",
    "no", "nope", "wrong", "not really",
    "i don't know", "i'm not sure", "maybe",
    "that's enough questions", "that's enough", "enough", "stop",
    UNK,
)
"""Phrases heard while the agent verifies a pattern (the dialogue's yes_no state)."""

CHUNK_BYTES = 8000
"""Bytes of s16 PCM per AcceptWaveform call inside ``transcribe`` (0.25 s)."""

_WORD_RE = re.compile(r"^[a-z0-9'\-]+$|^\[unk\]$")


class AsrError(RuntimeError):
    """A recognition request that failed, with a code and the reason."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code
        """Short machine-readable reason (bad_audio, bad_grammar, crashed, ...)."""
        self.message = message
        """Human-readable reason."""


class AsrCrashed(AsrError):
    """The recognizer process died (or hung) during this request; the next call restarts it."""

    def __init__(self, message: str) -> None:
        super().__init__("crashed", message)


class GrammarError(AsrError):
    """A grammar that is empty, malformed, or has words outside the model's vocabulary."""

    def __init__(self, message: str, missing: Sequence[str] = ()) -> None:
        super().__init__("bad_grammar", message)
        self.missing = tuple(missing)
        """The words not in the vocabulary."""


@dataclass(frozen=True, slots=True)
class Word:
    """One recognized word."""

    word: str
    """The word as Vosk spells it (lower case; "[unk]" for out-of-grammar speech)."""
    conf: float
    """Vosk's posterior confidence in [0, 1]."""
    start: float
    """Start time in seconds from the start of the utterance."""
    end: float
    """End time in seconds from the start of the utterance."""


@dataclass(frozen=True, slots=True)
class Alternative:
    """One hypothesis of Vosk's n-best list (``SetMaxAlternatives``)."""

    text: str
    """The words joined by spaces ("" for nothing)."""
    score: float
    """Vosk's total log-likelihood of the hypothesis (larger is likelier; only differences matter)."""
    posterior: float
    """Its share of the n-best list: softmax(NBEST_SCALE * score) over the list."""
    words: tuple[Word, ...] = ()
    """Its words; each word's ``conf`` is its n-best posterior (the summed posterior of the
    hypotheses that have the same word at about the same time)."""


NBEST_SCALE = 1.0
"""Scale of Vosk's n-best log-likelihoods in the posterior softmax. Vosk's scores are the
lattice's (already acoustically scaled) costs, so 1.0 reads them as natural log-probabilities;
bench/asr.py --fit checks the scale on its tuning part (docs/speech.md)."""


@dataclass(frozen=True, slots=True)
class Transcript:
    """What was said in one utterance."""

    text: str
    """The words joined by spaces ("" when nothing was recognized)."""
    words: tuple[Word, ...] = ()
    """Each word with confidence and times."""
    confidence: float = 0.0
    """Mean word confidence in [0, 1]; 0 when no word was recognized."""
    grammar: tuple[str, ...] | None = field(default=None, compare=False)
    """The grammar the utterance was decoded with (None: the open model)."""
    alternatives: tuple[Alternative, ...] = field(default=(), compare=False)
    """The n-best hypotheses, best first, when asked for (``alternatives=N``); else ()."""

    def to_json(self) -> dict:
        """A plain JSON-able dict (the shape of asr/transcript on the bus)."""
        doc = {
            "text": self.text,
            "confidence": round(self.confidence, 4),
            "words": [
                {"word": w.word, "conf": round(w.conf, 4), "start": round(w.start, 3), "end": round(w.end, 3)}
                for w in self.words
            ],
        }
        if self.alternatives:
            doc["alternatives"] = [{"text": a.text, "score": round(a.score, 3), "posterior": round(a.posterior, 4)}
                                   for a in self.alternatives]
        return doc


def _segment_text(result: dict) -> str:
    """The text of one Vosk result, plain or n-best (its best hypothesis)."""
    if "alternatives" in result:
        alts = result.get("alternatives") or []
        return str(alts[0].get("text", "")).strip() if alts else ""
    return str(result.get("text", "")).strip()


def normalize_grammar(grammar: Sequence[str] | None) -> tuple[str, ...] | None:
    """Lower-case, whitespace-normalised phrases; GrammarError for a malformed grammar.

    Checks shape only (not vocabulary): a str instead of a list, an empty list, empty
    phrases, and characters Vosk's word symbols cannot have.
    """
    if grammar is None:
        return None
    if isinstance(grammar, (str, bytes)):
        raise GrammarError(f"a grammar is a list of phrases, got a single string {grammar!r}")
    phrases: dict[str, None] = {}  # in first-seen order, each once
    for phrase in grammar:
        if not isinstance(phrase, str):
            raise GrammarError(f"grammar phrases must be strings, got {phrase!r}")
        norm = " ".join(phrase.lower().split())
        if not norm:
            raise GrammarError("grammar has an empty phrase")
        bad = [w for w in norm.split() if not _WORD_RE.match(w)]
        if bad:
            raise GrammarError(
                f"grammar phrase {phrase!r} has word(s) with characters outside a-z 0-9 ' -: "
                + ", ".join(repr(b) for b in bad)
            )
        phrases.setdefault(norm, None)
    if not phrases:
        raise GrammarError("grammar is empty: give at least one phrase, or None for the open model")
    return tuple(phrases)


def grammar_words(grammar: Sequence[str]) -> tuple[str, ...]:
    """The distinct words of a normalised grammar, in first-seen order."""
    seen: dict[str, None] = {}
    for phrase in grammar:
        for w in phrase.split():
            seen.setdefault(w, None)
    return tuple(seen)


def _words_of(result: Sequence[dict] | None) -> list[Word]:
    return [Word(word=str(w["word"]), conf=float(w.get("conf", 0.0)), start=float(w.get("start", 0.0)),
                 end=float(w.get("end", 0.0))) for w in (result or ())]


def nbest_posteriors(scores: Sequence[float], scale: float = NBEST_SCALE) -> list[float]:
    """softmax(scale * score) over an n-best list."""
    if not scores:
        return []
    top = max(scores)
    exps = [pow(2.718281828459045, scale * (s - top)) for s in scores]
    total = sum(exps)
    return [e / total for e in exps]


def _same_word(a: Word, b: Word) -> bool:
    """The same word at about the same time (overlapping for at least half the shorter one)."""
    if a.word != b.word:
        return False
    overlap = min(a.end, b.end) - max(a.start, b.start)
    return overlap >= 0.5 * max(0.01, min(a.end - a.start, b.end - b.start))


def with_nbest(hyps: Sequence[tuple[float, list[Word]]], scale: float = NBEST_SCALE,
               max_n: int | None = None) -> tuple[Alternative, ...]:
    """Alternatives from (score, words) hypotheses: posteriors, and word confidences from the n-best."""
    hyps = sorted(hyps, key=lambda h: -h[0])[:max_n]
    post = nbest_posteriors([h[0] for h in hyps], scale)
    out = []
    for (score, words), p in zip(hyps, post):
        confs = []
        for w in words:
            c = sum(pj for (_, wj), pj in zip(hyps, post) if any(_same_word(w, x) for x in wj))
            confs.append(Word(word=w.word, conf=min(1.0, c), start=w.start, end=w.end))
        out.append(Alternative(text=" ".join(w.word for w in words), score=score, posterior=p, words=tuple(confs)))
    return tuple(out)


def transcript_from_vosk(results: Sequence[dict], grammar: tuple[str, ...] | None = None,
                         scale: float = NBEST_SCALE) -> Transcript:
    """Vosk result dicts of one utterance (segments then the final one) -> a Transcript.

    With n-best results (``SetMaxAlternatives``) the segments' hypotheses are combined (best
    products, as many as the largest list), and the best one gives ``words`` and ``text``.
    """
    if any("alternatives" in r for r in results):
        combos: list[tuple[float, list[Word]]] = [(0.0, [])]
        width = 1
        for res in results:
            alts = res.get("alternatives")
            if alts is None:  # a plain segment among n-best ones: a single hypothesis
                alts = [{"confidence": 0.0, "result": res.get("result", [])}]
            alts = [a for a in alts if a.get("result") or a.get("text")] or alts[:1]
            if not alts or all(not a.get("result") for a in alts):
                continue  # a segment of silence
            width = max(width, len(alts))
            combos = sorted(((s + float(a.get("confidence", 0.0)), ws + _words_of(a.get("result")))
                             for s, ws in combos for a in alts), key=lambda h: -h[0])[:width]
        combos = [c for c in combos if c[1]]
        if not combos:
            return Transcript(text="", grammar=grammar)
        alts_ = with_nbest(combos, scale)
        best = alts_[0]
        conf = sum(w.conf for w in best.words) / len(best.words)
        return Transcript(text=best.text, words=best.words, confidence=conf, grammar=grammar, alternatives=alts_)
    words: list[Word] = []
    for res in results:
        words += _words_of(res.get("result"))
    if words:
        text = " ".join(w.word for w in words)
    else:
        # Without SetWords output (or for an [unk]-only result) fall back to the text.
        text = " ".join(t for t in (_segment_text(r) for r in results) if t)
    conf = sum(w.conf for w in words) / len(words) if words else 0.0
    return Transcript(text=text, words=tuple(words), confidence=conf, grammar=grammar)


# ----------------------------------------------------------------------------------
# The child process.


DITHER = 1.0
"""Standard deviation, in 16-bit sample steps, of the noise added before decoding (Kaldi's
default dither, which the model was trained with)."""


class Dither:
    """Kaldi's dither, made repeatable: Gaussian noise of DITHER steps added to 16-bit PCM, from
    a generator seeded the same way for every utterance (a new Dither per utterance)."""

    def __init__(self, scale: float = DITHER, seed: int = 0) -> None:
        import numpy as np

        self._np = np
        self.scale = scale
        self.rng = np.random.default_rng(seed)

    def __call__(self, pcm: bytes) -> bytes:
        np = self._np
        x = np.frombuffer(pcm[:len(pcm) // 2 * 2], dtype="<i2").astype(np.float64)
        x += self.rng.standard_normal(x.size) * self.scale
        return np.clip(np.rint(x), -32768, 32767).astype("<i2").tobytes()


def undithered_model_dir(model_dir: str | os.PathLike[str], dest: str | os.PathLike[str]) -> Path:
    """A view of the Vosk model at ``model_dir`` in ``dest`` with Kaldi's dither off: links to
    every entry but conf/, whose files are copied, with ``--dither=0`` after the model's own
    feature options (Kaldi reads a config file in order, the last setting wins)."""
    src, out = Path(model_dir), Path(dest)
    (out / "conf").mkdir(parents=True, exist_ok=True)
    for entry in src.iterdir():
        if entry.name != "conf":
            (out / entry.name).symlink_to(entry.resolve(), target_is_directory=entry.is_dir())
    for f in (src / "conf").iterdir():
        text = f.read_text(encoding="utf-8") if f.is_file() else None
        if text is None:
            (out / "conf" / f.name).symlink_to(f.resolve(), target_is_directory=True)
        elif f.name == "mfcc.conf":
            (out / "conf" / f.name).write_text(text.rstrip("\n") + "\n--dither=0.0\n", encoding="utf-8")
        else:
            (out / "conf" / f.name).write_text(text, encoding="utf-8")
    return out


def _child_main(model_dir: str) -> int:
    """Serve JSON-line requests on stdin; answers on the original stdout."""
    # The child runs in a process group of its own (Recognizer._spawn), so a Ctrl-C in the terminal
    # reaches the parent only; the parent ends this child (it asks "exit", or its end closes stdin).
    # A SIGINT sent to the child all the same is ignored: it neither dies on it nor prints a traceback.
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # Keep the protocol channel private: anything a C library prints to fd 1 goes to stderr.
    proto = os.fdopen(os.dup(1), "w", buffering=1, encoding="utf-8")
    os.dup2(2, 1)
    sys.stdout = sys.stderr

    def send(obj: dict) -> None:
        proto.write(json.dumps(obj, separators=(",", ":")) + "\n")
        proto.flush()

    t0 = time.perf_counter()
    import shutil
    import tempfile

    undithered = (Path(model_dir) / "conf" / "mfcc.conf").is_file()
    view = tempfile.mkdtemp(prefix="showme-vosk-") if undithered else None
    try:
        import vosk

        vosk.SetLogLevel(int(os.environ.get("SHOWME_VOSK_LOG_LEVEL", "-1")))
        model = vosk.Model(str(undithered_model_dir(model_dir, view)) if view else model_dir)
    except Exception as err:  # Vosk raises a bare Exception for a bad model
        send({"ok": False, "code": "model", "message": f"cannot load Vosk model {model_dir}: {err}"})
        return 3
    finally:
        if view:
            shutil.rmtree(view, ignore_errors=True)  # the model is in memory once loaded
    send({"ok": True, "ready": True, "pid": os.getpid(), "load_s": time.perf_counter() - t0})

    rec = None
    segments: list[dict] = []
    dither = Dither(scale=DITHER if undithered else 0.0)

    def new_recognizer(grammar, alternatives=0):
        r = vosk.KaldiRecognizer(model, SAMPLE_RATE, json.dumps(grammar)) if grammar else \
            vosk.KaldiRecognizer(model, SAMPLE_RATE)
        if alternatives:
            r.SetMaxAlternatives(int(alternatives))
        r.SetWords(True)
        return r

    def accept(r, pcm: bytes) -> None:
        pcm = dither(pcm)
        for i in range(0, len(pcm), CHUNK_BYTES):
            if r.AcceptWaveform(pcm[i:i + CHUNK_BYTES]):
                segments.append(json.loads(r.Result()))

    for line in sys.stdin:
        try:
            req = json.loads(line)
            op = req.get("op")
            if op == "vocab":
                missing = [w for w in req["words"] if w != UNK and model.vosk_model_find_word(w) < 0]
                send({"ok": True, "missing": missing})
            elif op == "start":
                segments = []
                rec = new_recognizer(req.get("grammar"), req.get("alternatives", 0))
                dither = Dither(scale=dither.scale)
                send({"ok": True})
            elif op == "feed":
                if rec is None:
                    send({"ok": False, "code": "not_started", "message": "feed before start"})
                    continue
                n_before = len(segments)
                accept(rec, base64.b64decode(req["audio"]))
                partial = json.loads(rec.PartialResult()).get("partial", "")
                done = " ".join(_segment_text(s) for s in segments if _segment_text(s))
                send({"ok": True, "partial": " ".join(x for x in (done, partial) if x),
                      "endpoint": len(segments) > n_before})
            elif op == "finish":
                if rec is None:
                    send({"ok": False, "code": "not_started", "message": "finish before start"})
                    continue
                results = segments + [json.loads(rec.FinalResult())]
                rec, segments = None, []
                send({"ok": True, "results": results})
            elif op == "transcribe":
                segments = []
                r = new_recognizer(req.get("grammar"), req.get("alternatives", 0))
                dither = Dither(scale=dither.scale)
                accept(r, base64.b64decode(req["audio"]))
                results = segments + [json.loads(r.FinalResult())]
                segments = []
                del r
                send({"ok": True, "results": results})
            elif op == "exit":
                send({"ok": True})
                return 0
            else:
                send({"ok": False, "code": "bad_request", "message": f"unknown op {op!r}"})
        except Exception as err:  # one bad request must not end the service
            send({"ok": False, "code": "internal", "message": f"{type(err).__name__}: {err}"})
    return 0


# ----------------------------------------------------------------------------------
# The parent adapter.


@dataclass(frozen=True, slots=True)
class _Stream:
    """The open streaming utterance."""

    grammar: tuple[str, ...] | None
    """Its grammar, fixed from start() to finish() (None: the open model)."""
    alternatives: int = 0
    """How many n-best hypotheses it was asked for (0: one, with Vosk's word confidences)."""


class Recognizer:
    """The Vosk child process: load once, then ``transcribe`` or ``start``/``feed``/``finish``.

    Not thread-safe across utterances: one caller drives one utterance at a time (calls
    are serialised by a lock). A dead child is restarted on the next ``transcribe``,
    ``start`` or vocabulary check; a streaming utterance whose child died raises
    ``AsrCrashed`` from ``feed``/``finish``.
    """

    def __init__(
        self,
        model_dir: str | os.PathLike[str] | None = None,
        *,
        timeout_s: float = 30.0,
        load_timeout_s: float = 60.0,
        python: str = sys.executable,
    ) -> None:
        self.model_dir = find_vosk_model(model_dir)
        """The resolved Vosk model directory (ModelError at construction when unusable)."""
        self.timeout_s = timeout_s
        """Longest wait for one answer from the child before it is taken as hung (s)."""
        self.load_timeout_s = load_timeout_s
        """Longest wait for the child to load the model (s)."""
        self.python = python
        """Interpreter that runs the child."""
        self.n_starts = 0
        """How many times a child was started (1 + restarts)."""
        self.load_s: float | None = None
        """Model load time reported by the current child (s)."""
        self._proc: subprocess.Popen | None = None
        self._lines: queue.Queue[str | None] = queue.Queue()
        self._stderr_tail: collections.deque[str] = collections.deque(maxlen=20)
        self._lock = threading.RLock()
        self._vocab: dict[str, bool] = {}
        self._checked: dict[tuple[str, ...], tuple[str, ...]] = {}
        """Grammars (as given, a tuple) already checked -> their normalised phrases: the dialogue
        uses a few large grammars again and again (the domain one has thousands of phrases)."""
        self._stream: _Stream | None = None

    # -- lifecycle ---------------------------------------------------------------

    def __enter__(self) -> Recognizer:
        self._ensure_child()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Stop the child (politely, then by force)."""
        with self._lock:
            proc, self._proc = self._proc, None
            self._stream = None
            if proc is None:
                return
            if proc.poll() is None:
                try:
                    proc.stdin.write('{"op":"exit"}\n')
                    proc.stdin.flush()
                    proc.wait(timeout=5)
                except (OSError, ValueError, subprocess.TimeoutExpired):
                    proc.kill()
                    proc.wait(timeout=5)
            for stream in (proc.stdin, proc.stdout, proc.stderr):
                try:
                    stream.close()
                except OSError:
                    pass

    @property
    def child_pid(self) -> int | None:
        """Process id of the current child, or None when none runs."""
        proc = self._proc
        return proc.pid if proc is not None else None

    def is_alive(self) -> bool:
        """Whether the current child process is running."""
        proc = self._proc
        return proc is not None and proc.poll() is None

    def _spawn(self) -> None:
        from agent.children import child_env, own_group

        proc = subprocess.Popen(
            [self.python, "-m", "nlu.asr", "--child", str(self.model_dir)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            text=True, encoding="utf-8", bufsize=1, env=child_env(),
            # a process group of its own: Ctrl-C (or a signal to the caller's group) reaches the caller,
            # which stops this child; the child also ends at the end of its stdin (the caller gone)
            **own_group(),
        )
        lines: queue.Queue[str | None] = queue.Queue()
        tail: collections.deque[str] = collections.deque(maxlen=20)

        def read_out() -> None:
            for line in proc.stdout:
                lines.put(line)
            lines.put(None)

        def read_err() -> None:
            for line in proc.stderr:
                tail.append(line.rstrip())
                _LOGGER.debug("vosk[%d]: %s", proc.pid, line.rstrip())

        threading.Thread(target=read_out, name=f"asr-out-{proc.pid}", daemon=True).start()
        threading.Thread(target=read_err, name=f"asr-err-{proc.pid}", daemon=True).start()
        self._proc, self._lines, self._stderr_tail = proc, lines, tail
        self.n_starts += 1
        ready = self._read(self.load_timeout_s, "loading the model")
        if not ready.get("ok"):
            self._kill()
            raise ModelError(f"{ready.get('message')}; the model directory may be broken")
        self.load_s = float(ready.get("load_s", 0.0))
        _LOGGER.info("Vosk child %d loaded %s in %.2f s", proc.pid, self.model_dir, self.load_s)

    def _ensure_child(self) -> None:
        if self.is_alive():
            return
        if self._proc is not None:
            _LOGGER.warning("Vosk child %d had died (%s); restarting it", self._proc.pid, self._death())
            self._kill()
        self._spawn()

    def _kill(self) -> None:
        proc, self._proc = self._proc, None
        self._stream = None
        if proc is None:
            return
        if proc.poll() is None:
            proc.kill()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            _LOGGER.error("Vosk child %d did not die after SIGKILL", proc.pid)

    def _death(self) -> str:
        proc = self._proc
        code = proc.poll() if proc is not None else None
        if code is None:
            how = "no answer"
        elif code < 0:
            how = f"killed by signal {-code}"
        else:
            how = f"exit status {code}"
        tail = " | ".join(list(self._stderr_tail)[-3:])
        return how + (f"; last output: {tail}" if tail else "")

    # -- protocol ------------------------------------------------------------------

    def _read(self, timeout_s: float, what: str) -> dict:
        try:
            line = self._lines.get(timeout=timeout_s)
        except queue.Empty:
            line = None
            reason = f"no answer within {timeout_s:.0f} s"
        else:
            reason = None
        if line is None:
            if self._proc is not None and reason is None:
                try:
                    self._proc.wait(timeout=2)
                except subprocess.TimeoutExpired:
                    pass
            msg = f"Vosk recognizer process died while {what} ({reason or self._death()})"
            self._kill()
            raise AsrCrashed(msg)
        return json.loads(line)

    def _request(self, req: dict, what: str) -> dict:
        proc = self._proc
        if proc is None:
            raise AsrCrashed(f"no Vosk recognizer process while {what}")
        try:
            proc.stdin.write(json.dumps(req, separators=(",", ":")) + "\n")
            proc.stdin.flush()
        except (BrokenPipeError, OSError, ValueError):
            msg = f"Vosk recognizer process died while {what} ({self._death()})"
            self._kill()
            raise AsrCrashed(msg) from None
        reply = self._read(self.timeout_s, what)
        if not reply.get("ok"):
            raise AsrError(reply.get("code", "internal"), str(reply.get("message")))
        return reply

    # -- vocabulary and grammar ------------------------------------------------------

    def missing_words(self, words: Sequence[str]) -> list[str]:
        """Those of ``words`` (lower-case) that the model's vocabulary lacks ("[unk]" never)."""
        with self._lock:
            unknown = [w for w in dict.fromkeys(words) if w not in self._vocab and w != UNK]
            if unknown:
                self._ensure_child()
                reply = self._request({"op": "vocab", "words": unknown}, "checking the vocabulary")
                missing = set(reply["missing"])
                for w in unknown:
                    self._vocab[w] = w not in missing
            return [w for w in dict.fromkeys(words) if w != UNK and not self._vocab[w]]

    def check_grammar(self, grammar: Sequence[str] | None) -> tuple[str, ...] | None:
        """The normalised grammar, or GrammarError naming words outside the vocabulary."""
        key = grammar if isinstance(grammar, tuple) else None
        if key is not None and key in self._checked:
            return self._checked[key]
        phrases = normalize_grammar(grammar)
        if phrases is None:
            return None
        missing = self.missing_words(grammar_words(phrases))
        if missing:
            where = {w: next(p for p in phrases if w in p.split()) for w in missing}
            raise GrammarError(
                "grammar word(s) not in the Vosk model's vocabulary: "
                + ", ".join(f"{w!r} (in {where[w]!r})" for w in missing)
                + f" [model {self.model_dir}]; use other words, or the open model (grammar=None)",
                missing,
            )
        if key is not None:
            if len(self._checked) >= 16:
                self._checked.pop(next(iter(self._checked)))
            self._checked[key] = phrases
        return phrases

    # -- recognition ---------------------------------------------------------------

    @staticmethod
    def _check_pcm(pcm: bytes) -> bytes:
        if not isinstance(pcm, (bytes, bytearray, memoryview)):
            raise AsrError("bad_audio", f"PCM must be bytes, got {type(pcm).__name__}")
        if len(pcm) % 2:
            raise AsrError("bad_audio", f"s16le PCM must have an even number of bytes, got {len(pcm)}")
        return bytes(pcm)

    def transcribe(self, pcm_s16_16k: bytes, grammar: Sequence[str] | None = None,
                   alternatives: int = 0) -> Transcript:
        """One whole utterance of 16 kHz mono s16le PCM -> Transcript.

        ``grammar``: None for the open model, else phrases (checked first: GrammarError).
        ``alternatives``: N > 0 asks Vosk for its N best hypotheses (``Transcript.alternatives``;
        word confidences are then n-best posteriors). Raises AsrCrashed when the child dies on
        this utterance (the next call restarts it).
        """
        pcm = self._check_pcm(pcm_s16_16k)
        with self._lock:
            if self._stream is not None:
                raise AsrError("busy", "a streaming utterance is open: finish() it first")
            phrases = self.check_grammar(grammar)
            self._ensure_child()
            reply = self._request(
                {"op": "transcribe", "grammar": list(phrases) if phrases else None,
                 "alternatives": int(alternatives), "audio": base64.b64encode(pcm).decode("ascii")},
                "transcribing",
            )
            return transcript_from_vosk(reply["results"], phrases)

    def start(self, grammar: Sequence[str] | None = None, alternatives: int = 0) -> None:
        """Open a streaming utterance with a grammar (and n-best size) fixed until ``finish``."""
        with self._lock:
            if self._stream is not None:
                raise AsrError("busy", "a streaming utterance is already open: finish() it first")
            phrases = self.check_grammar(grammar)
            self._ensure_child()
            self._request({"op": "start", "grammar": list(phrases) if phrases else None,
                           "alternatives": int(alternatives)}, "starting an utterance")
            self._stream = _Stream(phrases, int(alternatives))

    def feed(self, chunk: bytes) -> str | None:
        """Feed PCM of the open utterance; returns the partial text so far, or None if empty."""
        pcm = self._check_pcm(chunk)
        with self._lock:
            self._require_stream("feed")
            reply = self._request(
                {"op": "feed", "audio": base64.b64encode(pcm).decode("ascii")}, "decoding a chunk"
            )
            return reply.get("partial") or None

    def finish(self) -> Transcript:
        """Close the open utterance and return its Transcript."""
        with self._lock:
            phrases = self._require_stream("finish")
            try:
                reply = self._request({"op": "finish"}, "finishing an utterance")
            finally:
                self._stream = None
            return transcript_from_vosk(reply["results"], phrases)

    def cancel(self) -> None:
        """Drop the open utterance, if any (its audio is discarded)."""
        with self._lock:
            if self._stream is not None and self.is_alive():
                try:
                    self._request({"op": "finish"}, "cancelling an utterance")
                except AsrError:
                    pass
            self._stream = None

    def _require_stream(self, what: str) -> tuple[str, ...] | None:
        if self._stream is None:
            raise AsrError("not_started", f"{what}() without start()")
        if not self.is_alive():
            msg = f"Vosk recognizer process died during the open utterance ({self._death()})"
            self._kill()
            raise AsrCrashed(msg)
        return self._stream.grammar


def transcribe_file(
    path: str | os.PathLike[str],
    grammar: Sequence[str] | None = None,
    *,
    recognizer: Recognizer | None = None,
    model_dir: str | os.PathLike[str] | None = None,
) -> Transcript:
    """Decode, resample and transcribe one audio file (a new child unless one is given)."""
    from nlu.audio import load_pcm16k

    pcm = load_pcm16k(path)
    if recognizer is not None:
        return recognizer.transcribe(pcm, grammar)
    with Recognizer(model_dir) as rec:
        return rec.transcribe(pcm, grammar)


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--child":
        sys.exit(_child_main(sys.argv[2]))
    print("usage: python -m nlu.asr --child MODEL_DIR (started by nlu.asr.Recognizer)", file=sys.stderr)
    sys.exit(2)
