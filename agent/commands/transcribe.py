"""`showme transcribe FILE... [--as request|answer|move|auto] [--json]`: what was said, decoded as the agent decodes.

``--as`` says what the dialogue expects when the file is heard: ``request`` (the domain
grammar), ``answer`` (the yes/no grammar, while the agent asks a question), ``move`` (the
demonstration grammar, while it waits for a typed demonstration) or ``auto`` (the default: the
way the agent hears the first utterance of a new session, a request). The decoding is the
voice adapter's (nlu.listen.SpeechDecoder): Vosk's n-best with the grammar, "[unk]" stretches
decoded again by the open model, the hypothesis chosen for its meaning in the scene of
`showme talk` (agent.voice.TALK_SCENE). It prints the transcript (after the file name when
there are several); with ``--json`` one object a line: the text, what the parser understood
(``meaning``), the calibrated confidence, whether the agent would ask "Did you say ...?"
(``confirm``), the alternatives and the words. ``--grammar PHRASES`` decodes with those
phrases only and Vosk's single best string instead (no meaning).

A file that cannot be read (not audio, a WAV whose data chunk is cut short, ...) is one
``showme transcribe: FILE: reason`` line on stderr and the other files are still transcribed;
the exit status is then 1. A bad model or grammar is a usage error (status 2).
"""

from __future__ import annotations

import itertools
import json
import sys
from collections.abc import Sequence
from typing import TextIO

HELP = "transcribe audio files as the agent hears them (WAV/FLAC/OGG, any rate): text, meaning, confidence"

AS_EXPECTS = {"request": "utterance", "answer": "yes_no", "move": "demonstration", "auto": "utterance"}
"""--as -> what the dialogue expects (auto: a new session expects a request)."""


def add_arguments(parser) -> None:
    parser.add_argument("files", nargs="+", metavar="FILE", help="audio files to transcribe")
    parser.add_argument("--as", dest="as_", choices=tuple(AS_EXPECTS), default="auto",
                        help="what the agent expects when it hears the file (default %(default)s: as at the start "
                             "of a session, a request)")
    parser.add_argument("--json", action="store_true",
                        help="one JSON object a line: text, meaning, confidence, confirm, alternatives, words")
    parser.add_argument("--vosk-model", metavar="DIR", help="Vosk model directory (default: $SHOWME_VOSK_MODEL or the fetched model)")
    parser.add_argument("--grammar", metavar="PHRASES",
                        help='decode with these comma-separated phrases only, e.g. "yes,no,[unk]" (no meaning)')


def parse_grammar(text: str | None) -> list[str] | None:
    """'yes, no ,[unk]' -> ['yes', 'no', '[unk]']; None -> None. A --grammar with no phrase in it
    ('', ' , ') is a usage error: decoding with no grammar at all would not be what was asked."""
    from agent.cli import UsageError

    if text is None:
        return None
    phrases = [p.strip() for p in text.split(",") if p.strip()]
    if not phrases:
        raise UsageError(f"--grammar needs at least one phrase (comma-separated, e.g. \"yes,no,[unk]\"), got {text!r}")
    return phrases


def transcribe(
    files: Sequence[str],
    *,
    as_: str = "auto",
    as_json: bool = False,
    vosk_model: str | None = None,
    grammar: Sequence[str] | None = None,
    out: TextIO = sys.stdout,
    err: TextIO = sys.stderr,
) -> int:
    """Transcribe each file with one recognizer; 0 when all could be read, 1 when some could not.
    UsageError for a bad grammar or model."""
    from agent.cli import UsageError
    from nlu.asr import AsrError, Recognizer
    from nlu.audio import AudioError, load_pcm16k
    from nlu.models import ModelError

    if as_ not in AS_EXPECTS:
        raise UsageError(f"--as must be one of {', '.join(AS_EXPECTS)}, got {as_!r}")
    expects = AS_EXPECTS[as_]
    failed = 0

    def readable():
        """(name, pcm) of each file that can be read; the others are reported and counted. Read
        before the recognizer is opened: a batch of missing files never waits for Vosk to load."""
        nonlocal failed
        for name in files:
            try:
                yield name, load_pcm16k(name)
            except AudioError as error:
                failed += 1
                print(f"showme transcribe: {error}", file=err, flush=True)

    audio = readable()
    first = next(audio, None)
    if first is None:
        return 1
    try:
        with Recognizer(vosk_model) as rec:
            phrases = rec.check_grammar(grammar) if grammar is not None else None
            decoder = plan = parser = None
            if phrases is None:
                from nlu.grammar import Grammars
                from nlu.listen import SpeechDecoder
                from nlu.meaning import MeaningChooser
                from nlu.parse import Parser

                parser = Parser().__enter__()
                decoder = SpeechDecoder(rec, MeaningChooser(parser.parse))
                from agent.voice import scene_context

                plan = Grammars(rec.missing_words).for_expects(expects, colours=scene_context(expects).colours)
            try:
                for name, pcm in itertools.chain((first,), audio):
                    if decoder is None:
                        t = rec.transcribe(pcm, phrases)
                        doc = {"file": name, **t.to_json()}
                        text = t.text
                    else:
                        doc = _as_agent(decoder, plan, pcm, expects, parser)
                        text = doc["text"]
                        doc = {"file": name, "as": as_, **doc}
                    if as_json:
                        out.write(json.dumps(doc) + "\n")
                    elif len(files) > 1:
                        out.write(f"{name}: {text}\n")
                    else:
                        out.write(text + "\n")
                    out.flush()
            finally:
                if parser is not None:
                    parser.__exit__(None, None, None)
    except ModelError as error:
        raise UsageError(str(error)) from error
    except AsrError as error:
        raise UsageError(f"{error.code}: {error.message}") from error
    return 1 if failed else 0


def _as_agent(decoder, plan, pcm: bytes, expects: str, parser) -> dict:
    """What the voice adapter makes of one utterance, as a JSON-able dict."""
    from agent.voice import scene_context
    from nlu.listen import ConfidencePolicy, assess
    from nlu.meaning import describe

    heard = decoder.decode(pcm, plan, scene_context(expects))
    choice = heard.choice
    doc = {"text": heard.text, "confidence": round(heard.confidence, 4), "plan": heard.plan,
           "fell_back": heard.fell_back}
    if choice is None:
        doc.update(meaning=None, confirm=False, alternatives=[], words=[])
        return doc
    doc["meaning"] = describe(choice.best.parsed)
    doc["confirm"] = not assess(heard.transcript, ConfidencePolicy(), choice).is_confident
    doc["meaning_posterior"] = round(choice.meaning_posterior, 4)
    doc["alternatives"] = [{"text": " ".join(w for w in h.text.split()), "log_prob": round(h.log_prob, 3),
                            "score": round(h.total, 3), "meaning": describe(h.parsed)["kind"]}
                           for h in choice.hypotheses[:10]]
    doc["words"] = heard.transcript.to_json()["words"]
    return doc


def run(args) -> int:
    return transcribe(args.files, as_=args.as_, as_json=args.json, vosk_model=args.vosk_model,
                      grammar=parse_grammar(args.grammar))
