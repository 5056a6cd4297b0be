"""`showme models fetch|path`: get the Vosk English model, or print where it is."""

from __future__ import annotations

import sys
from typing import TextIO

HELP = "fetch the speech models (Vosk English) or print their location"


def add_arguments(parser) -> None:
    parser.add_argument("action", choices=("fetch", "path"), help="fetch: download/unpack the Vosk model; path: print the model directories")
    parser.add_argument("--dest", metavar="DIR", help="where to put the Vosk model (fetch; default $SHOWME_HOME/models/vosk-model-en-us)")
    parser.add_argument("--vosk-model", metavar="DIR", help="the Vosk model directory to check (path)")


def models(action: str, *, dest: str | None = None, vosk_model: str | None = None, out: TextIO = sys.stdout) -> int:
    """Fetch or locate the models; UsageError (exit 2) when that fails."""
    from agent.cli import UsageError
    from nlu.models import ModelError, fetch_vosk_model, find_vosk_model, piper_voice_path

    try:
        if action == "fetch":
            out.write(f"vosk\t{fetch_vosk_model(dest)}\n")
        else:
            out.write(f"vosk\t{find_vosk_model(vosk_model)}\n")
            try:
                out.write(f"piper\t{piper_voice_path().onnx}\n")
            except ModelError as err:
                out.write(f"piper\tmissing ({err})\n")
    except ModelError as err:
        raise UsageError(str(err)) from err
    return 0


def run(args) -> int:
    return models(args.action, dest=args.dest, vosk_model=args.vosk_model)
