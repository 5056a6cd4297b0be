"""`showme transcribe FILE...`: print what was said in audio files (Vosk)."""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from typing import TextIO

HELP = "transcribe audio files (WAV/FLAC/OGG, any rate) with the Vosk model"


def add_arguments(parser) -> None:
    parser.add_argument("files", nargs="+", metavar="FILE", help="audio files to transcribe")
    parser.add_argument("--json", action="store_true", help="one JSON object a line, with word confidences and times")
    parser.add_argument("--vosk-model", metavar="DIR", help="Vosk model directory (default: $SHOWME_VOSK_MODEL or the fetched model)")
    parser.add_argument("--grammar", metavar="PHRASES", help='comma-separated phrases to restrict recognition to, e.g. "yes,no,[unk]"')


def parse_grammar(text: str | None) -> list[str] | None:
    """'yes, no ,[unk]' -> ['yes', 'no', '[unk]']; None or blank -> None (open model)."""
    if text is None:
        return None
    phrases = [p.strip() for p in text.split(",") if p.strip()]
    return phrases or None


def transcribe(
    files: Sequence[str],
    *,
    as_json: bool = False,
    vosk_model: str | None = None,
    grammar: Sequence[str] | None = None,
    out: TextIO = sys.stdout,
) -> int:
    """Transcribe each file with one recognizer; UsageError for a bad file, grammar or model."""
    from agent.cli import UsageError
    from nlu.asr import AsrError, Recognizer
    from nlu.audio import AudioError, load_pcm16k
    from nlu.models import ModelError

    try:
        pcms = [(f, load_pcm16k(f)) for f in files]
    except AudioError as err:
        raise UsageError(str(err)) from err
    try:
        with Recognizer(vosk_model) as rec:
            phrases = rec.check_grammar(grammar)
            for name, pcm in pcms:
                t = rec.transcribe(pcm, phrases)
                if as_json:
                    out.write(json.dumps({"file": name, **t.to_json()}) + "\n")
                elif len(pcms) > 1:
                    out.write(f"{name}: {t.text}\n")
                else:
                    out.write(t.text + "\n")
    except ModelError as err:
        raise UsageError(str(err)) from err
    except AsrError as err:
        raise UsageError(f"{err.code}: {err.message}") from err
    return 0


def run(args) -> int:
    return transcribe(args.files, as_json=args.json, vosk_model=args.vosk_model, grammar=parse_grammar(args.grammar))
